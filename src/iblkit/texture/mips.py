"""Colour-space-correct, alpha-aware mip chains for material textures (float32, vectorised).

Chain shape (same rule as the seed): the base is rounded up to a multiple of 4 in each
dimension (⌈w/4⌉·4 × ⌈h/4⌉·4) so that every base block is full; then levels halve with
``max(1, n >> 1)`` down to 1×1. Lower levels are *not* 4-aligned; the block encoders pad them
by edge replication.

Filters (separable, clamp-to-edge, weights normalised per output texel):

- down-sampling: Mitchell–Netravali with B = C = 1/3, stretched by the reduction factor.
  It is the usual compromise between blur (B-spline) and ringing (Catmull-Rom, Lanczos,
  Kaiser): its small negative lobes keep mips crisp while halos round bright texels stay
  below one 8-bit step in practice; it is also the seed's filter, so results stay comparable.
- up-sampling (only when the base is rounded up to ×4): Catmull-Rom (B = 0, C = 1/2), which
  interpolates the source texels, so a 1020→1024 stretch stays sharp.

Each level is made from the previous one (cost 4/3 of the base, like stb_image_resize2 in
the seed). Filtering from the base with ever wider kernels would be slightly sharper, but
normals must be renormalised at every level anyway, and the cascade does exactly that.

Value spaces: colour is filtered in linear light (exact piecewise sRGB curve), with the
colour weighted by alpha (premultiplied filtering, then divided by the filtered alpha);
linear data is filtered channel by channel, unweighted (channels of packed maps such as ORM
are independent data); normals are filtered as vectors and renormalised at every level.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from iblkit.texture import rows

Kernel = Callable[[np.ndarray], np.ndarray]

# Filtered alpha below half an 8-bit step: dividing premultiplied colour by it would only
# amplify noise, so such texels keep the unweighted colour (they are invisible anyway).
_MIN_ALPHA = 0.5 / 255.0


def _bc_cubic(b: float, c: float) -> Kernel:
    """Mitchell–Netravali cubic family, support [-2, 2]."""

    def kernel(x: np.ndarray) -> np.ndarray:
        ax = np.abs(x)
        ax2, ax3 = ax * ax, ax * ax * ax
        near = ((12 - 9 * b - 6 * c) * ax3 + (-18 + 12 * b + 6 * c) * ax2 + (6 - 2 * b)) / 6
        far = (
            (-b - 6 * c) * ax3 + (6 * b + 30 * c) * ax2 + (-12 * b - 48 * c) * ax + (8 * b + 24 * c)
        ) / 6
        return np.where(ax < 1, near, np.where(ax < 2, far, 0.0))

    return kernel


mitchell = _bc_cubic(1 / 3, 1 / 3)
catmull_rom = _bc_cubic(0.0, 0.5)
KERNEL_SUPPORT = 2.0
FILTER_NAME = "mitchell(b=c=1/3) down, catmull-rom up, clamp, from previous level"


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Exact piecewise sRGB decode (IEC 61966-2-1)."""
    c = np.asarray(c, dtype=np.float32)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    """Exact piecewise sRGB encode; input clipped to [0, 1]."""
    v = np.clip(np.asarray(v, dtype=np.float32), 0.0, 1.0)
    return np.where(
        v <= 0.0031308, v * 12.92, 1.055 * np.power(v, 1 / 2.4, dtype=np.float32) - 0.055
    ).astype(np.float32)


def aligned_base(width: int, height: int) -> tuple[int, int]:
    """Base size rounded up to multiples of 4."""
    return -(-width // 4) * 4, -(-height // 4) * 4


def base_size(width: int, height: int, max_size: int | None = None) -> tuple[int, int]:
    """Base level size: the source rounded up to multiples of 4, or, when that exceeds
    ``max_size`` (>= 4), the source scaled so its largest side is ``max_size`` (aspect kept),
    each side rounded to the nearest multiple of 4 and capped at ``max_size`` floored to 4."""
    aligned = aligned_base(width, height)
    if max_size is None or max(aligned) <= max_size:
        return aligned
    scale = max_size / max(width, height)
    cap = max_size // 4 * 4
    w, h = (min(cap, max(4, round(d * scale / 4) * 4)) for d in (width, height))
    return w, h


def level_sizes(
    width: int, height: int, max_size: int | None = None, mips: bool = True
) -> list[tuple[int, int]]:
    """(width, height) of every level of the chain for a source of the given size; only the
    base when ``mips`` is False."""
    aw, ah = base_size(width, height, max_size)
    count = max(aw, ah).bit_length() if mips else 1  # ⌊log2(max)⌋ + 1
    return [(max(1, aw >> i), max(1, ah >> i)) for i in range(count)]


def _kernel(reducing: bool) -> Kernel:
    return mitchell if reducing else catmull_rom


def resample_axis(img: np.ndarray, axis: int, out_size: int, kernel: Kernel) -> np.ndarray:
    """Resample ``img`` along ``axis`` to ``out_size`` texels (clamp-to-edge, float32)."""
    in_size = img.shape[axis]
    if out_size == in_size:
        return img
    return rows.apply_axis(img, axis, *rows.axis_weights(in_size, out_size, kernel,
                                                         KERNEL_SUPPORT))


def resampled(src: rows.Rows, width: int, height: int, **kw: Any) -> rows.ResampledRows:
    """A row source resampled to ``width`` x ``height`` with this module's filters
    (``pre``/``post``/``channels`` as in :class:`~iblkit.texture.rows.ResampledRows`)."""
    return rows.ResampledRows(src, width, height, _kernel, KERNEL_SUPPORT, **kw)


def resample(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Separable resize of (H, W, C) float32 to (height, width, C)."""
    return rows.materialize(resampled(rows.ArrayRows(img), width, height))


def _clip01(x: np.ndarray) -> np.ndarray:
    return np.clip(x, 0.0, 1.0)


def _premultiplied(x: np.ndarray) -> np.ndarray:
    """RGBA → colour × alpha, alpha, plain colour (7 channels, filtered together)."""
    rgb, alpha = x[..., :3], x[..., 3:4]
    return np.concatenate([rgb * alpha, alpha, rgb], axis=2)


def _unpremultiplied(out: np.ndarray) -> np.ndarray:
    """Filtered premultiplied colour divided by the filtered alpha; near-zero alpha keeps
    the plain colour (RGBA again)."""
    a = np.clip(out[..., 3:4], 0.0, 1.0)
    safe = np.where(a > _MIN_ALPHA, a, 1.0)
    colour = np.where(a > _MIN_ALPHA, out[..., :3] / safe, out[..., 4:7])
    return np.concatenate([np.clip(colour, 0.0, 1.0), a], axis=2)


def color_step(src: rows.Rows, width: int, height: int) -> rows.ResampledRows:
    """The next colour level: linear-light RGB (3 channels) clipped to [0, 1], or RGBA
    (4 channels) alpha-weighted: premultiply, filter, divide."""
    if src.channels == 4:
        return resampled(src, width, height, pre=_premultiplied, post=_unpremultiplied,
                         channels=4)
    return resampled(src, width, height, post=_clip01)


def linear_step(src: rows.Rows, width: int, height: int) -> rows.ResampledRows:
    """The next level of linear data: each channel filtered on its own, clipped to [0, 1]."""
    return resampled(src, width, height, post=_clip01)


def normal_step(src: rows.Rows, width: int, height: int) -> rows.ResampledRows:
    """The next level of unit normals: filtered as vectors and renormalised."""
    return resampled(src, width, height, post=normalize)


#: How each kind of chain starts from its source: colour keeps a source of the base's size
#: as it is; linear data is clipped and normals renormalised there too.
STEPS: dict[str, tuple[rows.Step, bool]] = {
    "color": (color_step, True),
    "linear": (linear_step, False),
    "normal": (normal_step, False),
}


def chain_base(source: rows.Rows, kind: str, size: tuple[int, int]) -> rows.Rows:
    """The base level of a ``kind`` chain (a key of :data:`STEPS`) from its source."""
    step, as_is = STEPS[kind]
    w, h = size
    if as_is and (source.height, source.width) == (h, w):
        return source
    return step(source, w, h)


def float_chain(source: np.ndarray, kind: str, max_size: int | None = None,
                mips: bool = True) -> list[np.ndarray]:
    """Every level of a ``kind`` chain as float32 arrays (``max_size`` and ``mips`` as in
    :func:`level_sizes`); the texture pipeline streams the same levels (texture/levels.py)."""
    step = STEPS[kind][0]
    sizes = level_sizes(source.shape[1], source.shape[0], max_size, mips)
    cur = chain_base(rows.ArrayRows(source), kind, sizes[0])
    chain = []
    for i, (w, h) in enumerate(sizes):
        if i:
            cur = step(cur, w, h)
        level = rows.materialize(cur)
        chain.append(level)
        cur = rows.ArrayRows(level)
    return chain


def color_chain(
    rgb_linear: np.ndarray, alpha: np.ndarray | None, max_size: int | None = None,
    mips: bool = True,
) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Mip chain of linear-light colour (H, W, 3) with optional alpha (H, W, 1) in [0, 1]
    (``max_size`` and ``mips`` as in :func:`level_sizes`)."""
    src = rgb_linear if alpha is None else np.concatenate([rgb_linear, alpha], axis=2)
    chain = float_chain(src.astype(np.float32), "color", max_size, mips)
    return [(lv[..., :3], None if alpha is None else lv[..., 3:4]) for lv in chain]


def linear_chain(
    data: np.ndarray, max_size: int | None = None, mips: bool = True
) -> list[np.ndarray]:
    """Mip chain of linear data (H, W, C) in [0, 1], each channel filtered on its own."""
    return float_chain(data.astype(np.float32), "linear", max_size, mips)


def normalize(vectors: np.ndarray) -> np.ndarray:
    """Unit vectors (float32, ..., 3); zero-length ones become +Z (a flat normal)."""
    v = np.ascontiguousarray(vectors, dtype=np.float32)
    sq = np.multiply(v, v)  # one pass over contiguous texels, then the sums per component
    length = np.empty(v.shape[:-1], np.float32)
    np.add(sq[..., 0], sq[..., 1], out=length)  # x*x + y*y + z*z: np.linalg.norm's order
    np.add(length, sq[..., 2], out=length)
    np.sqrt(length, out=length)
    length = length[..., None]
    ok = length > 1e-12
    if ok.all():  # (dividing by 1 where not: the same quotients elsewhere)
        return np.divide(v, length, out=sq)
    out = np.divide(v, np.where(ok, length, np.float32(1.0)), out=sq)
    out[~ok[..., 0]] = (0.0, 0.0, 1.0)
    return out


def normal_chain(
    vectors: np.ndarray, max_size: int | None = None, mips: bool = True
) -> list[np.ndarray]:
    """Mip chain of tangent-space normals (H, W, 3), renormalised at every level."""
    return float_chain(normalize(vectors.astype(np.float32)), "normal", max_size, mips)


def decode_normals(rgb: np.ndarray, *, has_z: bool, flip_y: bool) -> np.ndarray:
    """Texel values in [0, 1] (H, W, ≥2) to unit vectors: xyz = 2c − 1, z rebuilt when absent."""
    if has_z:  # 2c - 1 on a contiguous copy of the three channels, in place (same values)
        v = rgb[..., :3].astype(np.float32)
        v *= 2.0
        v -= 1.0
        if flip_y:  # DirectX (green down) to glTF/OpenGL (green up)
            np.negative(v[..., 1], out=v[..., 1])
        return normalize(v)
    xy = rgb[..., :2].astype(np.float32) * 2.0 - 1.0
    if flip_y:
        xy[..., 1] = -xy[..., 1]
    v = np.empty((*rgb.shape[:-1], 3), np.float32)
    v[..., :2] = xy
    v[..., 2:] = np.sqrt(np.clip(1.0 - np.sum(xy * xy, axis=-1, keepdims=True), 0.0, 1.0))
    return normalize(v)


def quantize_u8(values: np.ndarray) -> np.ndarray:
    """[0, 1] floats to uint8 with rounding to nearest."""
    return np.round(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8)
