"""Material textures (PNG, JPEG, TGA; 8- and 16-bit) -> uint8/uint16 arrays, channels as stored.

Pillow decodes everything except 16-bit PNG, which it would reduce to 8 bits for RGB(A) and
grey+alpha; those go through imagecodecs (libpng) to keep full precision. Policies are in
docs/input.md.
"""

from __future__ import annotations

import contextlib
import io
import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import imagecodecs
import numpy as np
from PIL import Image, UnidentifiedImageError

from iblkit.errors import InputError
from iblkit.io.files import open_input, read_input
from iblkit.limits import DEFAULT_MAX_SOURCE_BYTES, check_image_bytes, max_image_bytes

MAX_SIDE = 32768
#: Bytes per pixel counted against the memory limit: the decoded pixels and the decoder's
#: copy of them, RGBA16 at most (a whole input path's peak is iblkit.io.memory's).
BYTES_PER_PIXEL = 16
_FORMATS = ("PNG", "JPEG", "TGA")

# Pillow modes -> the mode we hand out; anything absent is rejected.
_CONVERT = {"1": "L", "L": "L", "LA": "LA", "RGB": "RGB", "RGBA": "RGBA", "CMYK": "RGB"}
# Palette and colour-key (tRNS) transparency become an alpha channel, as libpng does for 16 bits.
_KEYED = {"P": "RGBA", "PA": "RGBA", "L": "LA", "RGB": "RGBA"}


@dataclass(frozen=True, eq=False)
class LdrImage:
    """A decoded texture: ``pixels`` is (H, W, C) uint8 or uint16, C = 1, 2, 3 or 4."""

    pixels: np.ndarray
    bit_depth: int
    path: Path
    has_alpha: bool
    srgb_hint: bool | None  # True: sRGB/gAMA 1/2.2 chunk; False: gAMA 1.0; None: no statement


def load_ldr(path: str | os.PathLike[str], *, max_bytes: int | None = None) -> LdrImage:
    """Decode a PNG, JPEG or TGA file fully (so truncation is caught), keeping its bit depth.

    The header's size is checked first: at most :data:`MAX_SIDE` per side, and
    :data:`BYTES_PER_PIXEL` per pixel within ``max_bytes`` (default: the limit for sources,
    :func:`iblkit.limits.max_image_bytes`).
    """
    p = Path(path)
    limit = max_image_bytes(max_bytes, default=DEFAULT_MAX_SOURCE_BYTES)
    # a compressed file larger than the pixels it may decode to is refused unread
    data = read_input(p, limit, "the image file")
    if not data:
        raise InputError(p, "empty file")
    with _own_size_limit():
        im = _open_image(io.BytesIO(data), p)
        width, height = im.size
        check_image_bytes(p, width * height * BYTES_PER_PIXEL, limit)
        pixels = _decode_png(data, p, im) if _plain_png(im, data) else _decode_pillow(im, p)
    channels = pixels.shape[2]
    return LdrImage(
        pixels=pixels,
        bit_depth=8 * pixels.itemsize,
        path=p,
        has_alpha=channels in (2, 4),
        srgb_hint=_srgb_hint(im.info),
    )


def probe_ldr(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) of a PNG, JPEG or TGA from its header, within :data:`MAX_SIDE` per
    side (Pillow's own decompression-bomb limit does not apply: this is the loader's)."""
    p = Path(path)
    with open_input(p) as fh, _own_size_limit():  # Pillow reads the header only
        if not fh.peek(1):
            raise InputError(p, "empty file")
        with _open_image(fh, p, probe=True) as im:
            return im.size


def _open_image(fh: BinaryIO, p: Path, probe: bool = False) -> Image.Image:
    """Pillow's image object (header parsed, no pixels yet), its size within the limits."""
    try:
        im = Image.open(fh, formats=_FORMATS)
    except UnidentifiedImageError as exc:
        raise InputError(p, "not a png, jpeg or tga image") from exc
    except Exception as exc:  # Pillow raises OSError, SyntaxError, ValueError ...
        what = "truncated or corrupt image header" if probe else "corrupt image header"
        raise InputError(p, f"{what}: {exc}") from exc
    width, height = im.size
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        im.close()
        raise InputError(p, f"size {width}x{height} outside 1..{MAX_SIDE} per side")
    return im


def to_rgba(img: LdrImage) -> np.ndarray:
    """(H, W, 4) copy of the same dtype: grey replicated to RGB, missing alpha set to the max."""
    return rgba_of(img.pixels, img.has_alpha)


def rgba_of(px: np.ndarray, has_alpha: bool) -> np.ndarray:
    """:func:`to_rgba` of pixels (any band of an image's rows), their last channel alpha
    when ``has_alpha``."""
    channels = px.shape[2]
    out = np.empty((*px.shape[:2], 4), px.dtype)
    out[..., :3] = px[..., :1] if channels <= 2 else px[..., :3]
    out[..., 3] = px[..., channels - 1] if has_alpha else np.iinfo(px.dtype).max
    return out


_limit_lock = threading.Lock()
_limit_users = 0
_limit_saved: int | None = None


@contextlib.contextmanager
def _own_size_limit() -> Iterator[None]:
    """Replace Pillow's decompression-bomb pixel limit by our per-side limit (checked above).

    Pillow's limit (~179 Mpx) would refuse legitimate 16k textures. The switch is process-wide,
    so concurrent decodes (texture worker threads) count themselves in: the first one saves
    Pillow's value and the last one out restores it, whatever order they finish in.
    """
    global _limit_users, _limit_saved
    with _limit_lock:
        if _limit_users == 0:
            _limit_saved = Image.MAX_IMAGE_PIXELS
            Image.MAX_IMAGE_PIXELS = None
        _limit_users += 1
    try:
        yield
    finally:
        with _limit_lock:
            _limit_users -= 1
            if _limit_users == 0:
                Image.MAX_IMAGE_PIXELS = _limit_saved


def _plain_png(im: Image.Image, data: bytes) -> bool:
    """A PNG whose samples libpng (imagecodecs) gives as they are: 16 bits a sample (which
    Pillow would narrow), or 8 bits of grey, grey + alpha, RGB or RGBA, not interlaced and
    without a tRNS transparency (about 1.4x faster than Pillow's decoder, the same samples;
    palettes and keyed transparency go through Pillow's conversions, interlaced 8-bit files
    through Pillow, where libpng would warn on each)."""
    if im.format != "PNG" or data[12:16] != b"IHDR":
        return False
    depth, interlaced = data[24], data[28] != 0
    return depth == 16 or (depth == 8 and not interlaced and im.mode in ("L", "LA", "RGB", "RGBA")
                           and "transparency" not in im.info)


def _decode_png(data: bytes, p: Path, im: Image.Image) -> np.ndarray:
    """The samples of a :func:`_plain_png` (``im``: its header), as (height, width,
    channels), checked against the header."""
    width, height = im.size
    sixteen = data[24] == 16
    dtype = np.uint16 if sixteen else np.uint8
    channels = None if sixteen else len(im.mode)  # L, LA, RGB, RGBA (Pillow narrows 16 bits)
    try:
        pixels = imagecodecs.png_decode(data)
    except Exception as exc:  # imagecodecs.PngError and friends
        raise InputError(p, f"truncated or corrupt png data: {exc}") from exc
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if (pixels.shape[:2] != (height, width) or pixels.dtype != dtype
            or (channels is not None and pixels.shape[2] != channels)):
        raise InputError(
            p, f"png decoded to {pixels.shape} {pixels.dtype}, header {width}x{height}"
        )
    return np.ascontiguousarray(pixels)


def _decode_pillow(im: Image.Image, p: Path) -> np.ndarray:
    try:
        im.load()
    except Exception as exc:  # OSError "image file is truncated", SyntaxError, zlib errors ...
        raise InputError(p, f"truncated or corrupt image data: {exc}") from exc
    if im.mode == "PA" or (im.mode in _KEYED and "transparency" in im.info):
        im = im.convert(_KEYED[im.mode])
    elif im.mode == "P":
        im = im.convert("RGB")
    target = _CONVERT.get(im.mode)
    if target is None:
        raise InputError(p, f"unsupported pixel mode {im.mode}")
    if im.mode != target:
        im = im.convert(target)
    pixels = np.asarray(im)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    return np.ascontiguousarray(pixels, dtype=np.uint8)


def _srgb_hint(info: dict) -> bool | None:
    if "srgb" in info:
        return True
    gamma = info.get("gamma")
    if gamma is None:
        return None
    if abs(gamma - 1 / 2.2) < 0.005:
        return True
    if abs(gamma - 1.0) < 0.005:
        return False
    return None
