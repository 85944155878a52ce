"""Quality figures of an encoded texture: PSNR in the stored encoding, normal angular error.

Each figure is given for the base level and pooled over every level of the chain (squared
errors summed over all texels of all levels). PSNR is ``inf`` for an exact match.
"""

from __future__ import annotations

import math

import numpy as np


class _Pool:
    """Accumulates squared error and texel counts for one channel group."""

    def __init__(self) -> None:
        self.sse = 0.0
        self.count = 0

    def add(self, ref: np.ndarray, got: np.ndarray) -> float:
        diff = ref.astype(np.float64) - got.astype(np.float64)
        sse = float(np.sum(diff * diff))
        self.sse += sse
        self.count += diff.size
        return psnr_from_mse(sse / diff.size)

    def psnr(self) -> float:
        return psnr_from_mse(self.sse / max(self.count, 1))


def psnr_from_mse(mse: float, peak: float = 255.0) -> float:
    """PSNR in dB; ``inf`` when the error is zero."""
    return math.inf if mse <= 0 else 10.0 * math.log10(peak * peak / mse)


def psnr(reference: np.ndarray, decoded: np.ndarray) -> float:
    """PSNR of two uint8 arrays of the same shape, peak 255."""
    diff = reference.astype(np.float64) - decoded.astype(np.float64)
    return psnr_from_mse(float(np.mean(diff * diff)))


def color_quality(
    references: list[np.ndarray], decoded: list[np.ndarray], *, alpha: bool
) -> dict[str, float]:
    """RGB (and alpha) PSNR of decoded RGBA levels against the uint8 levels fed to the encoder."""
    rgb, a = _Pool(), _Pool()
    out: dict[str, float] = {}
    for i, (ref, got) in enumerate(zip(references, decoded, strict=True)):
        base_rgb = rgb.add(ref[..., :3], got[..., :3])
        base_a = a.add(ref[..., 3], got[..., 3]) if alpha else None
        if i == 0:
            out["psnr_rgb"] = base_rgb
            if base_a is not None:
                out["psnr_alpha"] = base_a
    out["psnr_rgb_all"] = rgb.psnr()
    if alpha:
        out["psnr_alpha_all"] = a.psnr()
    return out


def channel_quality(references: list[np.ndarray], decoded: list[np.ndarray]) -> dict[str, float]:
    """PSNR of one decoded channel (BC4) against the uint8 levels fed to the encoder."""
    pool = _Pool()
    out: dict[str, float] = {}
    for i, (ref, got) in enumerate(zip(references, decoded, strict=True)):
        level = pool.add(ref, got)
        if i == 0:
            out["psnr_r"] = level
    out["psnr_r_all"] = pool.psnr()
    return out


def decoded_normals(rg_u8: np.ndarray) -> np.ndarray:
    """Unit normals as a shader rebuilds them from BC5 RG: xy = 2c − 1, z = √max(0, 1 − |xy|²)."""
    xy = rg_u8[..., :2].astype(np.float64) / 255.0 * 2.0 - 1.0
    z = np.sqrt(np.clip(1.0 - np.sum(xy * xy, axis=-1, keepdims=True), 0.0, None))
    v = np.concatenate([xy, z], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors in degrees (atan2 form: accurate for tiny angles)."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))


def normal_quality(
    references: list[np.ndarray], decoded_rg: list[np.ndarray], true_normals: list[np.ndarray]
) -> dict[str, float]:
    """RG PSNR against the encoder input and angular error against each level's true normal."""
    rg = _Pool()
    out: dict[str, float] = {}
    total_angle, count, worst = 0.0, 0, 0.0
    for i, (ref, got, true) in enumerate(zip(references, decoded_rg, true_normals, strict=True)):
        level_psnr = rg.add(ref[..., :2], got[..., :2])
        ang = angle_deg(decoded_normals(got), true)
        if i == 0:
            out["psnr_rg"] = level_psnr
            out["angle_mean_deg"] = float(np.mean(ang))
            out["angle_max_deg"] = float(np.max(ang))
        total_angle += float(np.sum(ang))
        count += ang.size
        worst = max(worst, float(np.max(ang)))
    out["psnr_rg_all"] = rg.psnr()
    out["angle_mean_deg_all"] = total_angle / count
    out["angle_max_deg_all"] = worst
    return out
