"""Quality figures of an encoded texture: PSNR in the stored encoding, normal angular error.

Each figure is given for the base level and pooled over every level of the chain (squared
errors summed over all texels of all levels). PSNR is ``inf`` for an exact match.

The figures are computed a band of rows at a time (texture/rows.py), never from float64
copies of a whole level: squared errors of 8-bit values are summed as integers (exactly what
a float64 sum of them gives: every partial sum is an integer below 2^53), and the angles'
sum follows numpy's own pairwise summation (:func:`pairwise_sum`), so the figures are the
ones a whole-level ``np.mean`` gives, to the last bit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from iblkit.texture.rows import Rows, bands

#: numpy sums float arrays pairwise: a run of more than this many values is split at half
#: its length rounded down to a multiple of 8, and the halves' sums are added.
PAIRWISE_BLOCK = 128
#: Angles computed at a time (at least 32 rows of a level).
ANGLE_VALUES = 1 << 17


class _Pool:
    """Accumulates squared error and texel counts for one channel group."""

    def __init__(self) -> None:
        self.sse = 0
        self.count = 0

    def add(self, ref: np.ndarray, got: np.ndarray) -> float:
        """Add two uint8 arrays of the same shape (rows first); the level's PSNR."""
        sse = 0
        for a, b in bands(*ref.shape[:2]):
            diff = ref[a:b].astype(np.int32) - got[a:b]
            sse += int(np.sum(diff * diff, dtype=np.int64))
        return self.add_sse(sse, ref.size)

    def add_sse(self, sse: int, count: int) -> float:
        """Add a squared error summed over ``count`` values; their PSNR."""
        self.sse += sse
        self.count += count
        return psnr_from_mse(sse / max(count, 1))

    def psnr(self) -> float:
        return psnr_from_mse(self.sse / max(self.count, 1))


def _rgb_alpha_sse(ref: np.ndarray, got: np.ndarray) -> tuple[int, int]:
    """(RGB, alpha) squared errors of two (H, W, 4) uint8 levels: all four channels' sum over
    contiguous rows, less alpha's (exact integers; no strided view of three channels)."""
    total = alpha = 0
    for a, b in bands(*ref.shape[:2]):
        diff = ref[a:b].astype(np.int32) - got[a:b]
        np.multiply(diff, diff, out=diff)
        total += int(np.sum(diff, dtype=np.int64))
        alpha += int(np.sum(diff[..., 3], dtype=np.int64))
    return total - alpha, alpha


def psnr_from_mse(mse: float, peak: float = 255.0) -> float:
    """PSNR in dB; ``inf`` when the error is zero."""
    return math.inf if mse <= 0 else 10.0 * math.log10(peak * peak / mse)


def psnr(reference: np.ndarray, decoded: np.ndarray) -> float:
    """PSNR of two uint8 arrays of the same shape, peak 255."""
    diff = reference.astype(np.float64) - decoded.astype(np.float64)
    return psnr_from_mse(float(np.mean(diff * diff)))


def pairwise_sum(values: Callable[[int, int], np.ndarray], count: int,
                 leaf: int = ANGLE_VALUES) -> tuple[float, float]:
    """``(np.sum(v), np.max(v))`` of the ``count`` float64 values ``v`` without holding them:
    ``values(a, b)`` gives values ``a`` to ``b`` as a 1-D float64 array; runs of more than
    ``leaf`` (>= :data:`PAIRWISE_BLOCK`) values are split where numpy's pairwise summation
    splits them, so the sum is numpy's to the last bit."""
    if leaf < PAIRWISE_BLOCK:
        raise ValueError(f"leaf must be at least {PAIRWISE_BLOCK}")

    def run(start: int, n: int) -> tuple[float, float]:
        if n <= leaf:
            v = values(start, start + n)
            return np.sum(v), np.max(v)
        half = n // 2
        half -= half % 8
        s1, m1 = run(start, half)
        s2, m2 = run(start + half, n - half)
        return s1 + s2, max(m1, m2)

    return run(0, count)


def color_quality(
    references: Sequence[np.ndarray], decoded: Iterable[np.ndarray], *, alpha: bool
) -> dict[str, float]:
    """RGB (and alpha) PSNR of decoded RGBA levels against the uint8 levels fed to the encoder."""
    rgb, a = _Pool(), _Pool()
    out: dict[str, float] = {}
    for i, (ref, got) in enumerate(zip(references, decoded, strict=True)):
        texels = ref.shape[0] * ref.shape[1]
        sse_rgb, sse_a = _rgb_alpha_sse(ref, got)
        base_rgb = rgb.add_sse(sse_rgb, 3 * texels)
        base_a = a.add_sse(sse_a, texels) if alpha else None
        if i == 0:
            out["psnr_rgb"] = base_rgb
            if base_a is not None:
                out["psnr_alpha"] = base_a
    out["psnr_rgb_all"] = rgb.psnr()
    if alpha:
        out["psnr_alpha_all"] = a.psnr()
    return out


def channel_quality(references: Sequence[np.ndarray],
                    decoded: Iterable[np.ndarray]) -> dict[str, float]:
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
    return _normal_table()[rg_u8[..., 0].astype(np.intp) * 256 + rg_u8[..., 1]]


@functools.cache
def _normal_table() -> np.ndarray:
    """:func:`decoded_normals` of every (R, G) pair, R major: a lookup instead of a square
    root and a normalisation per texel (the same bits: each row is computed on its own)."""
    r, g = np.divmod(np.arange(65536), 256)
    xy = np.stack([r, g], axis=-1).astype(np.float64) / 255.0 * 2.0 - 1.0
    z = np.sqrt(np.clip(1.0 - np.sum(xy * xy, axis=-1, keepdims=True), 0.0, None))
    v = np.concatenate([xy, z], axis=-1)
    table = v / np.linalg.norm(v, axis=-1, keepdims=True)
    table.flags.writeable = False  # shared by every texture and thread
    return table


@functools.cache
def _normal_components() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_normal_table`'s x, y and z columns, each contiguous: a gather per component
    gives contiguous float64 arrays (no (N, 3) copy to slice and convert)."""
    cols = tuple(np.ascontiguousarray(_normal_table()[:, i]) for i in range(3))
    for c in cols:
        c.flags.writeable = False
    return cols  # type: ignore[return-value]


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors (..., 3) in degrees (atan2 form: accurate for tiny angles).
    Written per component, in the order of ``np.cross`` and ``np.linalg.norm`` (same bits,
    without their copies)."""
    return _angle_of([a[..., i].astype(np.float64, copy=False) for i in range(3)],
                     [b[..., i].astype(np.float64, copy=False) for i in range(3)])


def decoded_angle_deg(rg_u8: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``angle_deg(decoded_normals(rg_u8), b)``, the same bits, gathering each component of
    the decoded normals on its own (a third of the host time of a normal map's figures)."""
    idx = rg_u8[..., 0].astype(np.intp) * 256 + rg_u8[..., 1]
    # b's components as they are: each is multiplied by a float64 one, which numpy computes
    # in float64, as after a conversion (the same bits; a strided astype cost twice the rest)
    return _angle_of([c[idx] for c in _normal_components()], [b[..., i] for i in range(3)])


def _angle_of(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> np.ndarray:
    """degrees(atan2(|a x b|, a . b)) per component: the products and sums of the formula,
    in its order, into four buffers (a third less time than a temporary per operation)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    t = np.empty(np.broadcast_shapes(a0.shape, b0.shape), np.float64)
    c0 = np.multiply(a1, b2)
    c0 -= np.multiply(a2, b1, out=t)
    c1 = np.multiply(a2, b0)
    c1 -= np.multiply(a0, b2, out=t)
    c2 = np.multiply(a0, b1)
    c2 -= np.multiply(a1, b0, out=t)
    np.multiply(c0, c0, out=c0)  # |a x b|² = (c0² + c1²) + c2²
    c0 += np.multiply(c1, c1, out=c1)
    c0 += np.multiply(c2, c2, out=c2)
    np.sqrt(c0, out=c0)
    dot = np.multiply(a0, b0, out=c1)  # (a0 b0 + a1 b1) + a2 b2
    dot += np.multiply(a1, b1, out=c2)
    dot += np.multiply(a2, b2, out=t)
    np.arctan2(c0, dot, out=c0)
    return np.degrees(c0, out=c0)


def normal_quality(
    references: Sequence[np.ndarray], decoded_rg: Iterable[np.ndarray],
    true_normals: Sequence[Rows],
) -> dict[str, float]:
    """RG PSNR against the encoder input and angular error against each level's true normal
    (``true_normals``: each level's unit normals as a row source)."""
    rg = _Pool()
    out: dict[str, float] = {}
    total_angle, count, worst = 0.0, 0, 0.0
    for i, (ref, got, true) in enumerate(zip(references, decoded_rg, true_normals, strict=True)):
        level_psnr = rg.add(ref[..., :2], got[..., :2])
        h, w = got.shape[:2]

        def angles(a: int, b: int, got: np.ndarray = got, true: Rows = true,
                   w: int = w) -> np.ndarray:
            r0, r1 = a // w, (b - 1) // w + 1
            first = a - r0 * w
            t = true.get(r0, r1).reshape(-1, 3)[first : first + b - a]
            g = got[r0:r1].reshape(-1, got.shape[2])[first : first + b - a]
            return decoded_angle_deg(g, t)

        level_sum, level_max = pairwise_sum(angles, h * w, max(ANGLE_VALUES, 32 * w))
        if i == 0:
            out["psnr_rg"] = level_psnr
            out["angle_mean_deg"] = float(level_sum / (h * w))
            out["angle_max_deg"] = float(level_max)
        total_angle += float(level_sum)
        count += h * w
        worst = max(worst, float(level_max))
    out["psnr_rg_all"] = rg.psnr()
    out["angle_mean_deg_all"] = total_angle / count
    out["angle_max_deg_all"] = worst
    return out
