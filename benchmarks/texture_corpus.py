"""The BC7 / BC5 texture corpus: the shared PBR set plus cases generated at run time.

Every generated case is deterministic (fixed seeds) and targets one thing BC7 encoders get
wrong: alpha gradients and cut-outs (mode choice, alpha precision), smooth gradients (endpoint
precision, p-bits), high-frequency noise (no good partition), sharp two-colour edges
(partition choice), saturated hues (channel correlation), near-flat blocks (±1 LSB detail)
and 16-bit sources (rounded once to 8 bits by the same rounding as the pipeline).
Images are (H, W, 4) uint8 RGBA, what the block encoders receive.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import imagecodecs
import numpy as np

from iblkit.texture.mips import quantize_u8


@dataclass
class CorpusImage:
    name: str
    rgba: np.ndarray
    alpha: bool  # whether the alpha channel carries data (else all 255)
    kind: str = "color"  # "color" for BC7, "normal" for BC5


def _opaque(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.full((*rgb.shape[:2], 1), 255, np.uint8)], axis=2)


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    y, x = np.mgrid[0:n, 0:n].astype(np.float64) / (n - 1)
    return x, y


def _smooth_noise(n: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Bilinear value noise in [0, 1]: smooth blobs about n / cells texels wide."""
    coarse = rng.random((cells + 1, cells + 1))
    t = np.linspace(0, cells, n, endpoint=False)
    i = t.astype(int)
    f = t - i
    rows = coarse[i] * (1 - f)[:, None] + coarse[i + 1] * f[:, None]
    return rows[:, i] * (1 - f)[None, :] + rows[:, i + 1] * f[None, :]


def _hsv_to_rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    k = (np.stack([5.0, 3.0, 1.0])[:, None, None] + h * 6) % 6
    rgb = v - v * s * np.clip(np.minimum(k, 4 - k), 0, 1)
    return np.moveaxis(rgb, 0, -1)


def generated(n: int = 256) -> list[CorpusImage]:
    """The generated cases at n×n texels (n a multiple of 4)."""
    rng = np.random.default_rng(14)
    x, y = _grid(n)
    out: list[CorpusImage] = []

    rgb = np.stack([x, y, 1 - 0.5 * (x + y)], axis=-1)
    out.append(CorpusImage("smooth gradient", _opaque(quantize_u8(rgb)), False))

    alpha = quantize_u8(x[..., None])
    colour = quantize_u8(np.stack([0.2 + 0.6 * y, 0.5 + 0.3 * x * y, 0.8 - 0.6 * y], -1))
    out.append(CorpusImage("alpha gradient", np.concatenate([colour, alpha], 2), True))

    leaves = _smooth_noise(n, n // 16, rng)
    foliage = quantize_u8(np.stack([0.2 + 0.3 * leaves, 0.35 + 0.5 * leaves, 0.1 + 0.1 * x], -1))
    cut = np.where(_smooth_noise(n, n // 32, rng) > 0.5, 255, 0).astype(np.uint8)[..., None]
    out.append(CorpusImage("alpha cut-out", np.concatenate([foliage, cut], 2), True))

    noise = rng.integers(0, 256, (n, n, 4), dtype=np.uint8)
    out.append(CorpusImage("noise RGB", _opaque(noise[..., :3]), False))
    out.append(CorpusImage("noise RGBA", noise, True))

    # Two colours split by lines at odd angles: edges cross blocks at every offset.
    a, b = np.array([200, 40, 30], np.uint8), np.array([20, 60, 180], np.uint8)
    side = (np.sin(9.7 * x + 3.1 * y) + np.sin(2.3 * x - 11.3 * y)) > 0
    out.append(CorpusImage("two-colour edges", _opaque(np.where(side[..., None], a, b)), False))

    hue = (x + 0.37 * np.floor(y * 8)) % 1.0
    sat = _hsv_to_rgb(hue, np.ones_like(x), 0.6 + 0.4 * y)
    out.append(CorpusImage("saturated hues", _opaque(quantize_u8(sat)), False))

    base = np.array([118, 124, 131], np.int16)
    flat = base + rng.integers(-1, 2, (n, n, 3), dtype=np.int16)
    out.append(CorpusImage("near-flat", _opaque(flat.astype(np.uint8)), False))

    # A 16-bit source: a shallow ramp with detail below one 8-bit step, rounded once.
    fine = 0.4 + 0.1 * x + 0.002 * np.sin(40 * y)
    rgb16 = np.round(np.stack([fine, fine * 0.9, 1 - fine], -1) * 65535) / 65535
    out.append(CorpusImage("16-bit ramp", _opaque(quantize_u8(rgb16)), False))
    return out


def _load_u8(path: Path) -> np.ndarray:
    px = imagecodecs.imread(path)
    if px.ndim == 2:
        px = px[..., None]
    if px.dtype == np.uint16:
        px = quantize_u8(px / 65535.0)
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    if px.shape[2] == 3:
        px = _opaque(px)
    return np.ascontiguousarray(px[..., :4])


def shared_pbr(folder: Path, crop: int | None = None) -> list[CorpusImage]:
    """The shared PBR maps (16-bit ones rounded to 8 bits), optionally the central crop²."""
    out = []
    for stem, kind in (("basecolor", "color"), ("roughness", "color"),
                       ("ambient_occlusion", "color"), ("normal", "normal")):
        path = folder / f"{folder.name}_{stem}.png"
        if not path.is_file():
            continue
        img = _load_u8(path)
        if crop and img.shape[0] > crop:
            o = (img.shape[0] - crop) // 2
            img = np.ascontiguousarray(img[o : o + crop, o : o + crop])
        if kind == "normal":
            img[..., 2:] = 0  # BC5 reads R, G only
        out.append(CorpusImage(f"pbr {stem}", img, False, kind))
    return out


def normal_cases(n: int = 256) -> list[CorpusImage]:
    """Generated normal maps: a bumpy height field and sharp bevels (X, Y in R, G)."""
    rng = np.random.default_rng(15)
    x, y = _grid(n)
    cases = []
    h = _smooth_noise(n, n // 8, rng) + 0.3 * _smooth_noise(n, n // 2, rng)
    bevel = np.minimum(np.abs(((x * 6) % 1) - 0.5), np.abs(((y * 6) % 1) - 0.5))
    for name, height, scale in (("bumps", h, 6.0), ("bevels", np.minimum(bevel, 0.1), 8.0)):
        gy, gx = np.gradient(height * scale * n / 64)
        v = np.stack([-gx, -gy, np.ones_like(gx)], -1)
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        rg = quantize_u8(v[..., :2] * 0.5 + 0.5)
        img = np.zeros((n, n, 4), np.uint8)
        img[..., :2] = rg
        img[..., 3] = 255
        cases.append(CorpusImage(f"normal {name}", img, False, "normal"))
    return cases


@dataclass
class MaterialFile:
    """A corpus texture as an artist ships it: a file (or ORM inputs), its role and, for a
    MASK cut-out, the material's alpha cut-off."""

    name: str
    role: str
    path: Path | None = None
    pack: dict[str, Path] | None = None  # ORM inputs by channel, instead of ``path``
    cutoff: float | None = None


def _png(path: Path, pixels: np.ndarray) -> Path:
    path.write_bytes(imagecodecs.png_encode(np.ascontiguousarray(pixels)))
    return path


def material_files(folder: Path, pbr: Path | None, n: int = 256,
                   crop: int | None = 256) -> list[MaterialFile]:
    """The material corpus as files in ``folder``: the shared PBR set as it is stored (base
    colour re-saved as RGBA with alpha 255 everywhere, 16-bit roughness and AO), a 16² constant
    metallic alone and packed into an ORM beside them (only where ``pbr`` holds all three
    maps), a MASK cut-out (cut-off 0.5), a real 16-bit PNG ramp, and the generated cases of
    :func:`generated` (RGBA where they have alpha, else RGB)."""
    folder.mkdir(parents=True, exist_ok=True)
    out: list[MaterialFile] = []
    stems = ("basecolor", "roughness", "ambient_occlusion")
    # all of the set or none of it (a partial copy, e.g. a GPU host's carry, has only some)
    if pbr is not None and all((pbr / f"{pbr.name}_{s}.png").is_file() for s in stems):
        def central(px: np.ndarray) -> np.ndarray:
            if crop and px.shape[0] > crop:
                o = (px.shape[0] - crop) // 2
                px = px[o : o + crop, o : o + crop]
            return np.ascontiguousarray(px)

        base = central(imagecodecs.imread(pbr / f"{pbr.name}_basecolor.png"))[..., :3]
        rgba = np.concatenate([base, np.full((*base.shape[:2], 1), 255, np.uint8)], axis=2)
        out.append(MaterialFile("pbr basecolor (RGBA, α 255)", "color",
                                _png(folder / "pbr_basecolor.png", rgba)))
        maps = {}
        for stem in ("roughness", "ambient_occlusion"):
            px = central(imagecodecs.imread(pbr / f"{pbr.name}_{stem}.png"))
            maps[stem] = _png(folder / f"pbr_{stem}.png", px)
            out.append(MaterialFile(f"pbr {stem} ({px.dtype.itemsize * 8}-bit)", "linear",
                                    maps[stem]))
        metal = _png(folder / "metallic16.png", np.zeros((16, 16), np.uint8))
        out.append(MaterialFile("metallic 16² constant", "linear", metal))
        out.append(MaterialFile("ORM, metallic 16² resampled", "linear", pack={
            "occlusion": maps["ambient_occlusion"], "roughness": maps["roughness"],
            "metallic": metal}))
    x, y = _grid(n)
    fine = 0.4 + 0.1 * x + 0.002 * np.sin(40 * y)
    ramp16 = np.round(np.stack([fine, fine * 0.9, 1 - fine], -1) * 65535).astype(np.uint16)
    out.append(MaterialFile("16-bit PNG ramp", "color", _png(folder / "ramp16.png", ramp16)))
    for case in generated(n):
        stem = case.name.replace(" ", "_").replace("-", "_")
        pixels = case.rgba if case.alpha else case.rgba[..., :3]
        cutoff = 0.5 if case.name == "alpha cut-out" else None
        name = "MASK cut-out (cut-off 0.5)" if cutoff is not None else case.name
        out.append(MaterialFile(name, "color", _png(folder / f"{stem}.png", pixels), cutoff=cutoff))
    return out
