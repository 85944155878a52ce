"""Split-sum against the Monte Carlo reference: per-sphere error, a heat map, demo pictures."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from iblkit.preview.render import Scene, render_split_sum, write_png
from iblkit.preview.tonemap import tonemap

log = logging.getLogger("iblkit.preview")

#: Relative error shown as full scale (white) in the heat map.
HEAT_SCALE = 0.25
#: Demo pictures: small enough for lavapipe (see docs/runtime.md for the measured times).
DEMO_SIZE = (480, 240)
DEMO_SAMPLES = 256


def sphere_errors(split: np.ndarray, reference: np.ndarray) -> dict[int, float]:
    """Relative RMSE per sphere id: sqrt(mean |s − r|²) / sqrt(mean |r|²) over its pixels."""
    tags = reference[..., 3].astype(np.int64)
    out: dict[int, float] = {}
    for tag in np.unique(tags[tags > 0]):
        m = tags == tag
        s = split[m][:, :3].astype(np.float64)
        r = reference[m][:, :3].astype(np.float64)
        out[int(tag) - 1] = float(np.sqrt(np.mean((s - r) ** 2) / max(np.mean(r * r), 1e-30)))
    return out


def heat_map(split: np.ndarray, reference: np.ndarray, scale: float = HEAT_SCALE) -> np.ndarray:
    """(h, w, 3) uint8 of the per-pixel relative luminance error on the spheres, black → red →
    yellow → white at ``scale``; the background is black."""
    w = np.array([0.2126, 0.7152, 0.0722])
    ls = split[..., :3].astype(np.float64) @ w
    lr = reference[..., :3].astype(np.float64) @ w
    err = np.abs(ls - lr) / np.maximum(lr, 1e-6) / scale
    err = np.where(reference[..., 3] > 0, np.clip(err, 0.0, 1.0), 0.0)
    rgb = np.stack([np.clip(3 * err, 0, 1), np.clip(3 * err - 1, 0, 1),
                    np.clip(3 * err - 2, 0, 1)], axis=-1)
    return np.round(rgb * 255).astype(np.uint8)


def with_background(reference: np.ndarray, split: np.ndarray) -> np.ndarray:
    """The reference with the split-sum render's skybox where no sphere was hit."""
    out = reference.copy()
    bg = reference[..., 3] <= 0
    out[bg, :3] = split[bg, :3]
    return out


def compare_picture(split: np.ndarray, reference: np.ndarray, *, exposure: float = 0.0,
                    curve: str = "aces") -> np.ndarray:
    """split-sum | reference | error heat map, side by side, (h, 3w, 3) uint8."""
    ref = with_background(reference, split)
    return np.concatenate([tonemap(split[..., :3], exposure, curve),
                           tonemap(ref[..., :3], exposure, curve),
                           heat_map(split, reference)], axis=1)


def error_report(errors: dict[int, float], scene: Scene) -> list[str]:
    """One line per sphere: its material, roughness and relative RMSE."""
    return [f"sphere {i:2d} {scene.sphere_label(i):18s} relative RMSE {e:.4f}"
            for i, e in sorted(errors.items())]


def write_demo_pictures(bake: Any, out_dir: str | Path, *, samples: int = DEMO_SAMPLES
                        ) -> list[Path]:
    """preview.png and (when the bake has its source HDR and alias table) compare.png."""
    from iblkit.gpu import get_context
    from iblkit.io.hdr import load_hdr
    from iblkit.preview.reference import render_reference
    from iblkit.runtime import EnvironmentLighting

    out = Path(out_dir)
    width, height = DEMO_SIZE
    t0 = time.perf_counter()
    written = []
    with EnvironmentLighting.load(get_context(), bake, fallback=True) as lighting:
        split = render_split_sum(lighting, width, height)
        written.append(write_png(out / "preview.png", tonemap(split[..., :3])))
        src = lighting.source_path
        if lighting.alias_table is not None and src is not None and src.is_file():
            ref = render_reference(lighting, load_hdr(src).pixels, width, height,
                                   samples=samples)
            written.append(write_png(out / "compare.png", compare_picture(split, ref)))
        else:
            log.warning("compare.png skipped: no source HDR or alias table for the reference")
    log.info("demo pictures in %.1f s", time.perf_counter() - t0)
    return written
