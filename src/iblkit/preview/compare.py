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
#: Reference samples per strategy for ``preview --compare``: the Monte Carlo noise this leaves
#: (about 1/√N relative on the dielectric spheres) is below the split-sum error on every
#: metal sphere of the shared maps; measured figures in docs/runtime.md.
COMPARE_SAMPLES = 2048
#: Noise (relative RMSE) above which ``preview --compare`` suggests more samples.
NOISE_NOTE = 0.05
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


def sphere_noise(half_a: np.ndarray, half_b: np.ndarray, n_a: int, n_b: int,
                 reference: np.ndarray) -> dict[int, float]:
    """Monte Carlo noise of the combined reference per sphere, in the units of
    :func:`sphere_errors`: from two independent estimates of n_a and n_b samples,
    Var(mean of all) = E|a − b|² · n_a n_b / (n_a + n_b)² per pixel."""
    tags = reference[..., 3].astype(np.int64)
    k = n_a * n_b / (n_a + n_b) ** 2
    out: dict[int, float] = {}
    for tag in np.unique(tags[tags > 0]):
        m = tags == tag
        d = half_a[m][:, :3].astype(np.float64) - half_b[m][:, :3].astype(np.float64)
        r = reference[m][:, :3].astype(np.float64)
        out[int(tag) - 1] = float(np.sqrt(k * np.mean(d * d) / max(np.mean(r * r), 1e-30)))
    return out


def reference_in_halves(lighting: Any, equirect: np.ndarray, width: int, height: int, *,
                        samples: int, **kw: Any) -> tuple[np.ndarray, dict[int, float]]:
    """The reference of ``samples`` samples, made of two independent halves (seeds 0, 1), and
    its per-sphere Monte Carlo noise (:func:`sphere_noise`; zeros for one sample)."""
    from iblkit.preview.reference import render_reference

    n_a = samples // 2
    if n_a == 0:
        ref = render_reference(lighting, equirect, width, height, samples=samples, **kw)
        return ref, dict.fromkeys(sphere_errors(ref, ref), float("nan"))
    n_b = samples - n_a
    a = render_reference(lighting, equirect, width, height, samples=n_a, seed=0, **kw)
    b = render_reference(lighting, equirect, width, height, samples=n_b, seed=1, **kw)
    ref = a.copy()
    ref[..., :3] = (n_a * a[..., :3] + n_b * b[..., :3]) / samples
    return ref, sphere_noise(a, b, n_a, n_b, ref)


def heat_map(split: np.ndarray, reference: np.ndarray, scale: float = HEAT_SCALE) -> np.ndarray:
    """(h, w, 3) uint8 of the per-pixel relative luminance error on the spheres, black → red →
    yellow → white at ``scale``; the background is black."""
    w = np.array([0.2126, 0.7152, 0.0722])
    ls = split[..., :3].astype(np.float64) @ w
    lr = reference[..., :3].astype(np.float64) @ w
    err = np.abs(ls - lr) / np.maximum(lr, 1e-6) / scale
    err = np.where(reference[..., 3] > 0, np.clip(err, 0.0, 1.0), 0.0)
    return heat_map_colours(err)


def with_background(reference: np.ndarray, split: np.ndarray) -> np.ndarray:
    """The reference with the split-sum render's skybox where no sphere was hit."""
    out = reference.copy()
    bg = reference[..., 3] <= 0
    out[bg, :3] = split[bg, :3]
    return out


def compare_panels(split: np.ndarray, reference: np.ndarray, *, exposure: float = 0.0,
                   curve: str = "aces") -> np.ndarray:
    """split-sum | reference | error heat map, side by side, (h, 3w, 3) uint8."""
    ref = with_background(reference, split)
    return np.concatenate([tonemap(split[..., :3], exposure, curve),
                           tonemap(ref[..., :3], exposure, curve),
                           heat_map(split, reference)], axis=1)


def compare_picture(split: np.ndarray, reference: np.ndarray, *, exposure: float = 0.0,
                    curve: str = "aces", samples: int | None = None) -> np.ndarray:
    """:func:`compare_panels` with a title over each panel and, under the heat map, its
    colour scale in percent of relative luminance error; (h + bands, 3w, 3) uint8."""
    from iblkit.preview.figure import label_panels

    w = split.shape[1]
    ref_title = "Monte Carlo reference" + (f", {samples} spp" if samples else "")
    return label_panels(
        compare_panels(split, reference, exposure=exposure, curve=curve), w,
        ["split-sum (baked products)", ref_title, "error |split - ref| / ref"],
        scale_max=HEAT_SCALE, scale_colours=heat_map_colours,
        scale_label="relative luminance error",
        footer="top: dielectric, bottom: metal; roughness 0 to 1, left to right",
    )


def heat_map_colours(t: np.ndarray) -> np.ndarray:
    """The heat map's colours for normalised errors t in [0, 1], (..., 3) uint8."""
    t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    rgb = np.stack([np.clip(3 * t, 0, 1), np.clip(3 * t - 1, 0, 1), np.clip(3 * t - 2, 0, 1)],
                   axis=-1)
    return np.round(rgb * 255).astype(np.uint8)


def error_report(errors: dict[int, float], scene: Scene,
                 noise: dict[int, float] | None = None) -> list[str]:
    """One line per sphere: its material, roughness, relative RMSE and, when known, the
    Monte Carlo noise of the reference that this RMSE includes."""
    lines = []
    for i, e in sorted(errors.items()):
        line = f"sphere {i:2d} {scene.sphere_label(i):18s} relative RMSE {e:.4f}"
        if noise is not None and i in noise:
            line += f" (Monte Carlo noise {noise[i]:.4f}"
            line += ", error within the noise)" if within_noise(e, noise[i]) else ")"
        lines.append(line)
    return lines


def within_noise(error: float, noise: float) -> bool:
    """Whether an RMSE is not clearly above the reference's own noise (noise ≥ RMSE/2):
    the split-sum error there is below what this many samples can resolve."""
    return noise >= 0.5 * error


def noisy_spheres(errors: dict[int, float], noise: dict[int, float]) -> list[int]:
    """Spheres whose RMSE is within the noise while the noise is above :data:`NOISE_NOTE`:
    there more samples would tell more."""
    return [i for i, e in sorted(errors.items())
            if within_noise(e, noise.get(i, 0.0)) and noise.get(i, 0.0) > NOISE_NOTE]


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
            written.append(write_png(out / "compare.png",
                                     compare_picture(split, ref, samples=samples)))
        else:
            log.warning("compare.png skipped: no source HDR or alias table for the reference")
    log.info("demo pictures in %.1f s", time.perf_counter() - t0)
    return written
