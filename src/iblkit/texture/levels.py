"""The uint8 RGBA mip levels each role gives the block encoders.

Colour is filtered in linear light and stored sRGB; linear data and masks are filtered as they
are; normals are decoded to unit vectors, filtered and renormalised (texture/mips.py). Each
function returns what the encoders take: (H, W, 4) uint8 levels, base level first. The
levels are streamed (texture/rows.py): the decoded pixels are converted to floats a band of
rows at a time and only the floats of the levels below the base are held whole.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable

import numpy as np

from iblkit.errors import InputError
from iblkit.io.ldr import LdrImage, rgba_of
from iblkit.texture import mips
from iblkit.texture.rows import PixelRows, Rows, bands, stream_chain

log = logging.getLogger(__name__)

Sizes = tuple[int | None, bool]  # (max_size, mips) as the mips chains take them


def unit_float(pixels: np.ndarray) -> np.ndarray:
    """uint8 or uint16 texels to float32 in [0, 1]; 16-bit precision is kept."""
    peak = 65535.0 if pixels.dtype == np.uint16 else 255.0
    return pixels.astype(np.float32) / np.float32(peak)


@functools.cache
def srgb_table(dtype: np.dtype) -> np.ndarray:
    """The linear value of every code of an 8- or 16-bit sRGB channel, as
    ``srgb_to_linear(unit_float(code))`` gives it: a lookup instead of a power per texel
    (the same bits; tests compare)."""
    codes = np.arange(np.iinfo(dtype).max + 1, dtype=dtype)
    return _frozen(mips.srgb_to_linear(unit_float(codes)))


@functools.cache
def code_table(dtype: np.dtype, curve: str) -> np.ndarray:
    """The uint8 value a base level that is its source stores for every code of an 8- or
    16-bit channel: the code to a float and back (``curve`` ``srgb``: decoded and encoded
    again; ``linear``: as it is), with the ops of the float path (the same bits; tests
    compare)."""
    if curve == "srgb":
        return _frozen(mips.quantize_u8(mips.linear_to_srgb(srgb_table(dtype))))
    codes = np.arange(np.iinfo(dtype).max + 1, dtype=dtype)
    return _frozen(mips.quantize_u8(unit_float(codes)))


def _frozen(table: np.ndarray) -> np.ndarray:
    """A cached table, read-only: every later texture and thread reads the same array."""
    table.flags.writeable = False
    return table


def _direct(rgb: Callable[[np.ndarray], np.ndarray], curve: str,
            alpha: Callable[[np.ndarray], np.ndarray] | None) -> Callable[[np.ndarray], np.ndarray]:
    """Pixel rows to the encoder's RGBA uint8 rows by lookup: ``rgb`` and ``alpha`` pick a
    band's colour (1 or 3 channels) and alpha codes; no alpha: 255."""

    def direct(band: np.ndarray) -> np.ndarray:
        out = np.empty((*band.shape[:2], 4), np.uint8)
        out[..., :3] = code_table(band.dtype, curve)[rgb(band)]
        out[..., 3] = 255 if alpha is None else code_table(band.dtype, "linear")[alpha(band)]
        return out

    return direct


def _any_band(px: np.ndarray, test: Callable[[np.ndarray], np.ndarray]) -> bool:
    """Whether ``test`` (elementwise on rows of ``px``) holds anywhere, a band at a time."""
    return any(bool(np.any(test(px[a:b]))) for a, b in bands(*px.shape[:2]))


def has_alpha(img: LdrImage) -> bool:
    """Alpha is kept only when the file has it and some texel is not fully opaque."""
    px = img.pixels
    opaque = np.iinfo(px.dtype).max
    return bool(img.has_alpha) and _any_band(px, lambda band: band[..., -1] != opaque)


def rgba_u8(rgb: np.ndarray, alpha: np.ndarray | None) -> np.ndarray:
    """Quantised (H, W, 3) floats (or (H, W, 1) grey, replicated) plus alpha (opaque when
    None) as (H, W, 4) uint8, written in place."""
    out = np.empty((*rgb.shape[:2], 4), np.uint8)
    out[..., :3] = mips.quantize_u8(rgb)
    out[..., 3:] = 255 if alpha is None else mips.quantize_u8(alpha)
    return out


def stream_levels(source: Rows, kind: str, size: Sizes,
                  emit: Callable[[np.ndarray], np.ndarray]) -> tuple[list[np.ndarray], list[Rows]]:
    """The uint8 levels (``emit`` of each band of float rows) of the ``kind`` chain
    (mips.STEPS) of ``source``, and each level's float rows (the base's computed again on
    request, the others held)."""
    sizes = mips.level_sizes(source.width, source.height, *size)
    base = mips.chain_base(source, kind, sizes[0])
    levels, floats = [], []
    for u8, level in stream_chain(base, sizes, mips.STEPS[kind][0], emit):
        levels.append(u8)
        floats.append(level)
    return levels, floats


def color_levels(img: LdrImage, size: Sizes,
                 keep_alpha: bool = True) -> tuple[list[np.ndarray], bool]:
    """sRGB colour levels and whether alpha carries data (never without ``keep_alpha``: the
    levels are opaque and the colour is filtered without alpha weights)."""
    alpha = keep_alpha and has_alpha(img)

    def linear(band: np.ndarray) -> np.ndarray:
        if not alpha:  # the colour codes as they are (grey replicated): no RGBA copy
            rgb = band[..., :3] if band.shape[2] >= 3 else np.repeat(band[..., :1], 3, axis=2)
            return srgb_table(band.dtype)[rgb]
        rgba = rgba_of(band, img.has_alpha)
        lin = srgb_table(rgba.dtype)[rgba[..., :3]]
        return np.concatenate([lin, unit_float(rgba[..., 3:4])], axis=2)

    def srgb(x: np.ndarray) -> np.ndarray:
        return rgba_u8(mips.linear_to_srgb(x[..., :3]), x[..., 3:4] if alpha else None)

    last = img.pixels.shape[2] - 1
    direct = _direct(lambda b: b[..., :1] if last < 2 else b[..., :3], "srgb",
                     (lambda b: b[..., last]) if alpha else None)
    source = PixelRows(img.pixels, linear, 4 if alpha else 3, direct)
    return stream_levels(source, "color", size, srgb)[0], alpha


def linear_levels(img: LdrImage, size: Sizes,
                  keep_alpha: bool = True) -> tuple[list[np.ndarray], bool]:
    """Linear-data levels (every channel on its own) and whether alpha carries data (never
    without ``keep_alpha``: the levels are opaque)."""
    px = img.pixels
    alpha = keep_alpha and has_alpha(img)
    if px.shape[2] > 2:
        n = 4 if alpha else 3  # an opaque alpha filters to 255 everywhere: not filtered

        def data(band: np.ndarray) -> np.ndarray:
            return unit_float(band[..., :n])  # RGB, plus alpha (the last of 4) when kept

        def quantized(x: np.ndarray) -> np.ndarray:
            return mips.quantize_u8(x) if alpha else rgba_u8(x, None)

        direct = _direct(lambda b: b[..., :3], "linear",
                         (lambda b: b[..., 3]) if alpha else None)
        return stream_levels(PixelRows(px, data, n, direct), "linear", size,
                             quantized)[0], alpha
    # Grey (+ alpha): filter the distinct channels only, replicate grey afterwards.
    n = 2 if alpha else 1

    def grey(band: np.ndarray) -> np.ndarray:
        return unit_float(band[..., :n])

    def replicated(x: np.ndarray) -> np.ndarray:
        return rgba_u8(x[..., :1], x[..., 1:2] if alpha else None)

    direct = _direct(lambda b: b[..., :1], "linear", (lambda b: b[..., 1]) if alpha else None)
    return stream_levels(PixelRows(px, grey, n, direct), "linear", size, replicated)[0], alpha


def mask_levels(img: LdrImage, size: Sizes) -> list[np.ndarray]:
    """One channel (grey, or red as glTF's occlusion reads it), filtered as linear data; the
    encoder input carries it in R, G and B."""
    px = img.pixels
    if px.shape[2] >= 3 and _any_band(px, lambda b: (b[..., 0] != b[..., 1])
                                      | (b[..., 0] != b[..., 2])):
        log.warning("%s: mask role keeps the red channel only (the others differ)", img.path)

    def red(band: np.ndarray) -> np.ndarray:
        return unit_float(band[..., :1])

    def replicated(x: np.ndarray) -> np.ndarray:
        return rgba_u8(x, None)

    direct = _direct(lambda b: b[..., :1], "linear", None)
    return stream_levels(PixelRows(px, red, 1, direct), "linear", size, replicated)[0]


def normal_levels(
    img: LdrImage, flip_y: bool, size: Sizes
) -> tuple[list[np.ndarray], list[Rows]]:
    """Encoded (X, Y as R, G) levels and the unit normals they came from (as row sources),
    for the quality."""
    px = img.pixels
    if px.shape[2] == 1:
        raise InputError(img.path, "a normal map needs two or three channels, this one is grey")
    # Two channels are X and Y; a third channel that is all zero means "RG only" as well.
    has_z = px.shape[2] >= 3 and _any_band(px, lambda band: band[..., 2] != 0)

    def vectors(band: np.ndarray) -> np.ndarray:
        return mips.normalize(mips.decode_normals(unit_float(band), has_z=has_z,
                                                  flip_y=flip_y))

    def encoded(v: np.ndarray) -> np.ndarray:
        return rgba_u8(v * 0.5 + 0.5, None)

    return stream_levels(PixelRows(px, vectors, 3), "normal", size, encoded)
