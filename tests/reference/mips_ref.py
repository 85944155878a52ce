"""Independent float64 reference for texture mip chains (written for the tests, slow and plain).

Resizing is a dense matrix product per axis: row i of the matrix holds the explicit filter
weight of every source texel for output texel i, with texels beyond the edges folded onto the
edge texel (clamp-to-edge). Nothing here calls iblkit.
"""

from __future__ import annotations

import math

import numpy as np


def mitchell_netravali(x: float, b: float = 1 / 3, c: float = 1 / 3) -> float:
    """Mitchell & Netravali (1988), eq. 8: the cubic family k(x) with parameters B, C."""
    x = abs(x)
    if x < 1:
        return ((12 - 9 * b - 6 * c) * x**3 + (-18 + 12 * b + 6 * c) * x**2 + (6 - 2 * b)) / 6
    if x < 2:
        cubic = (-b - 6 * c) * x**3 + (6 * b + 30 * c) * x**2
        return (cubic + (-12 * b - 48 * c) * x + (8 * b + 24 * c)) / 6
    return 0.0


def catmull_rom(x: float) -> float:
    return mitchell_netravali(x, 0.0, 0.5)


def weight_matrix(n_in: int, n_out: int) -> np.ndarray:
    """(n_out, n_in) resampling weights: Mitchell when shrinking (stretched), Catmull-Rom when
    enlarging; texel j covers [j, j+1), output texel i is centred at (i + 0.5)·n_in/n_out."""
    m = np.zeros((n_out, n_in))
    if n_in == n_out:
        return np.eye(n_in)
    scale = n_in / n_out
    stretch = max(scale, 1.0)
    kernel = mitchell_netravali if n_out < n_in else catmull_rom
    for i in range(n_out):
        centre = (i + 0.5) * scale
        lo = math.floor(centre - 2 * stretch) - 1
        hi = math.ceil(centre + 2 * stretch) + 1
        for j in range(lo, hi + 1):
            w = kernel((j + 0.5 - centre) / stretch)
            m[i, min(max(j, 0), n_in - 1)] += w
        m[i] /= m[i].sum()
    return m


def resize(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W, C) float64 resized to (height, width, C), x first then y."""
    mx = weight_matrix(img.shape[1], width)
    my = weight_matrix(img.shape[0], height)
    tmp = np.einsum("xw,hwc->hxc", mx, img.astype(np.float64))
    return np.einsum("yh,hxc->yxc", my, tmp)


def chain_sizes(width: int, height: int) -> list[tuple[int, int]]:
    """Base rounded up to ×4, then halving (minimum 1) until both sides are 1."""
    w, h = 4 * math.ceil(width / 4), 4 * math.ceil(height / 4)
    sizes = [(w, h)]
    while (w, h) != (1, 1):
        w, h = max(1, w // 2), max(1, h // 2)
        sizes.append((w, h))
    return sizes


def srgb_decode(c: np.ndarray) -> np.ndarray:
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode(v: np.ndarray) -> np.ndarray:
    v = np.clip(np.asarray(v, dtype=np.float64), 0, 1)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)


def linear_chain(data: np.ndarray) -> list[np.ndarray]:
    """Each level from the previous one, channels independent, clipped to [0, 1]."""
    levels, cur = [], np.asarray(data, dtype=np.float64)
    for w, h in chain_sizes(cur.shape[1], cur.shape[0]):
        cur = np.clip(resize(cur, w, h), 0, 1)
        levels.append(cur)
    return levels


def color_chain(rgba: np.ndarray) -> list[np.ndarray]:
    """sRGB-encoded RGBA in [0, 1] -> list of sRGB-encoded RGBA levels (float64).

    Colour is filtered in linear light, premultiplied by alpha and divided by the filtered
    alpha (texels whose filtered alpha is below half an 8-bit step keep the plain average).
    """
    lin = srgb_decode(rgba[..., :3])
    a = np.asarray(rgba[..., 3:4], dtype=np.float64)
    levels = []
    for w, h in chain_sizes(rgba.shape[1], rgba.shape[0]):
        if (h, w) != lin.shape[:2]:
            pm = resize(lin * a, w, h)
            plain = resize(lin, w, h)
            a = np.clip(resize(a, w, h), 0, 1)
            ok = a > 0.5 / 255
            lin = np.clip(np.where(ok, pm / np.where(ok, a, 1), plain), 0, 1)
        levels.append(np.concatenate([srgb_encode(lin), a], axis=2))
    return levels


def unit(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.sum(v * v, axis=2, keepdims=True))
    return v / n


def normal_chain(vectors: np.ndarray) -> list[np.ndarray]:
    """Unit vectors filtered as vectors and renormalised at every level."""
    levels, cur = [], unit(np.asarray(vectors, dtype=np.float64))
    for w, h in chain_sizes(cur.shape[1], cur.shape[0]):
        cur = unit(resize(cur, w, h))
        levels.append(cur)
    return levels


def quantize(x: np.ndarray) -> np.ndarray:
    return np.floor(np.clip(x, 0, 1) * 255 + 0.5).astype(np.uint8)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return math.inf if mse == 0 else 10 * math.log10(255**2 / mse)
