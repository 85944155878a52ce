"""Float64 numpy references for the IBL kernels, written from the conventions in
docs/architecture.md (seed spec section 2), independent of iblkit's own code."""

from __future__ import annotations

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])

#: Fraction bits of the texel position that hardware filtering keeps (Vulkan's
#: subTexelPrecisionBits and mipmapPrecisionBits: NVIDIA reports 8; lavapipe keeps more). A
#: bilinear weight off by up to 2^-bits moves the result by at most 2^-bits × (the largest step
#: between neighbouring taps along x + along y): the tests allow that on top of their float
#: tolerance. On an H100 the resample tests missed a flat 4e-3 by up to 1e-3 without it.
FILTER_BITS = 8


def face_dirs(size: int) -> np.ndarray:
    """(6, size, size, 3) unit directions of texel centres, faces +X,-X,+Y,-Y,+Z,-Z."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    t, s = np.meshgrid(c, c, indexing="ij")  # t: row (down), s: column
    one = np.ones_like(s)
    d = np.stack(
        [
            np.stack([one, -t, -s], -1),
            np.stack([-one, -t, s], -1),
            np.stack([s, one, t], -1),
            np.stack([s, -one, -t], -1),
            np.stack([s, -t, one], -1),
            np.stack([-s, -t, -one], -1),
        ]
    )
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def dir_to_face_texel(d: np.ndarray, size: int) -> tuple[int, int, int]:
    """(face, row, column) of the cube texel containing direction d (major axis rule)."""
    x, y, z = d
    a = np.abs(d)
    if a[0] >= a[1] and a[0] >= a[2]:
        face, sc, tc, ma = (0, -z, -y, a[0]) if x > 0 else (1, z, -y, a[0])
    elif a[1] >= a[2]:
        face, sc, tc, ma = (2, x, z, a[1]) if y > 0 else (3, x, -z, a[1])
    else:
        face, sc, tc, ma = (4, x, -y, a[2]) if z > 0 else (5, -x, -y, a[2])
    u, v = 0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0)
    return face, min(int(v * size), size - 1), min(int(u * size), size - 1)


def cube_texel_solid_angles(size: int) -> np.ndarray:
    """(size, size) exact solid angle of each texel of one face (area-element integral)."""
    e = np.linspace(-1.0, 1.0, size + 1)
    y, x = np.meshgrid(e, e, indexing="ij")
    a = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return a[1:, 1:] - a[1:, :-1] - a[:-1, 1:] + a[:-1, :-1]


def equirect_dirs(h: int, w: int) -> np.ndarray:
    """(h, w, 3) unit directions of equirect pixel centres (u=0.5 -> +X, u=0.75 -> +Z, v=0 up)."""
    phi = ((np.arange(w) + 0.5) / w - 0.5) * 2.0 * np.pi
    lat = (0.5 - (np.arange(h) + 0.5) / h) * np.pi
    lat, phi = np.meshgrid(lat, phi, indexing="ij")
    return np.stack([np.cos(lat) * np.cos(phi), np.sin(lat), np.cos(lat) * np.sin(phi)], -1)


def equirect_solid_angles(h: int, w: int) -> np.ndarray:
    """(h,) exact solid angle of one pixel of each row: (2 pi / w)(cos th0 - cos th1)."""
    theta = np.arange(h + 1) * np.pi / h  # colatitude of the row edges
    return (2.0 * np.pi / w) * (np.cos(theta[:-1]) - np.cos(theta[1:]))


def dir_to_equirect_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.arctan2(d[..., 2], d[..., 0]) / (2.0 * np.pi) + 0.5
    v = 0.5 - np.arcsin(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    return u, v


def sample_bilinear_wrap(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear lookup of (h, w, c) at uv (texel centres at (i+0.5)/n), wrap in u, clamp in v."""
    h, w = img.shape[:2]
    x = u * w - 0.5
    y = v * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    xa = x0.astype(np.int64) % w
    xb = (xa + 1) % w
    ya = np.clip(y0.astype(np.int64), 0, h - 1)
    yb = np.clip(y0.astype(np.int64) + 1, 0, h - 1)
    top = img[ya, xa] * (1 - fx) + img[ya, xb] * fx
    bottom = img[yb, xa] * (1 - fx) + img[yb, xb] * fx
    return top * (1 - fy) + bottom * fy


def bilinear_weight_bound(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """How far hardware weight rounding (FILTER_BITS) can move ``sample_bilinear_wrap``."""
    h, w = img.shape[:2]
    xa = np.floor(u * w - 0.5).astype(np.int64) % w
    xb = (xa + 1) % w
    y0 = np.floor(v * h - 0.5).astype(np.int64)
    ya, yb = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    return weight_slack(img[ya, xa], img[ya, xb], img[yb, xa], img[yb, xb])


def weight_slack(t00: np.ndarray, t10: np.ndarray, t01: np.ndarray, t11: np.ndarray
                 ) -> np.ndarray:
    """The FILTER_BITS bound for a bilinear lookup of the taps (x, y) = (0|1, 0|1)."""
    step_x = np.maximum(np.abs(t10 - t00), np.abs(t11 - t01))
    step_y = np.maximum(np.abs(t01 - t00), np.abs(t11 - t10))
    return 2.0**-FILTER_BITS * (step_x + step_y)


def box_downsample(level: np.ndarray) -> np.ndarray:
    """(6, n, n, c) -> (6, n/2, n/2, c): the 2x2 mean of each face, in float64."""
    a = level.astype(np.float64)
    return 0.25 * (a[:, 0::2, 0::2] + a[:, 1::2, 0::2] + a[:, 0::2, 1::2] + a[:, 1::2, 1::2])


def equirect_energy(rgb: np.ndarray) -> np.ndarray:
    """Integral of the equirect's radiance over the sphere, per channel."""
    om = equirect_solid_angles(*rgb.shape[:2])
    return np.einsum("hwc,h->c", rgb.astype(np.float64), om)


def cube_energy(level: np.ndarray) -> np.ndarray:
    """Integral of a (6, n, n, c>=3) cube level's radiance over the sphere, per channel."""
    om = cube_texel_solid_angles(level.shape[1])
    return np.einsum("fyxc,yx->c", level[..., :3].astype(np.float64), om)


def irradiance_direct(
    rgb: np.ndarray, normals: np.ndarray, clamp: float | None = None
) -> np.ndarray:
    """E/pi for each normal (..., 3): sum over equirect pixels of L max(0, n.w) dw / pi.

    Each pixel is a patch of its exact band solid angle seen from its centre direction.
    ``clamp`` applies the original's per-channel radiance clamp (e.g. 1000) first.
    """
    h, w = rgb.shape[:2]
    flat_n = normals.reshape(-1, 3).astype(np.float64)
    lum = rgb.astype(np.float64)
    if clamp is not None:
        lum = np.minimum(lum, clamp)
    weighted = lum * equirect_solid_angles(h, w)[:, None, None]
    dirs = equirect_dirs(h, w)
    out = np.zeros((flat_n.shape[0], 3))
    for r0 in range(0, h, 32):
        cos = flat_n @ dirs[r0 : r0 + 32].reshape(-1, 3).T
        np.maximum(cos, 0.0, out=cos)
        out += cos @ weighted[r0 : r0 + 32].reshape(-1, 3)
    return (out / np.pi).reshape(*normals.shape[:-1], 3)


def irradiance_clamped_reference(rgb: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """What the original stores, in the limit of its 0.01 rad grid: radiance clamped at 1000."""
    return irradiance_direct(rgb, normals, clamp=1000.0)
