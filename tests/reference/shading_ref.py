"""Independent float64 numpy shading of the preview scene, written from docs/runtime.md.

Nothing here calls iblkit.runtime or iblkit.preview: its own camera rays and ray–sphere
intersection, its own seamless cube bilinear / trilinear sampling of decoded products, its own
LUT lookup, and a deterministic quadrature of the GGX directional albedo.
"""

from __future__ import annotations

import math

import numpy as np

from .ibl_ref import FILTER_BITS, weight_slack

# -- cube conventions: faces +X, -X, +Y, -Y, +Z, -Z; s = 2u - 1, t = 2v - 1 (row 0 on top) -----


def face_direction(face: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unnormalised direction through (u, v) of ``face`` (u, v may leave [0, 1])."""
    s, t = 2.0 * u - 1.0, 2.0 * v - 1.0
    one = np.ones_like(s)
    table = [(one, -t, -s), (-one, -t, s), (s, one, t), (s, -one, -t), (s, -t, one),
             (-s, -t, -one)]
    out = np.empty((*np.broadcast(face, s).shape, 3))
    for f, comps in enumerate(table):
        m = face == f
        for k in range(3):
            out[..., k] = np.where(m, comps[k], out[..., k]) if f else comps[k]
    return out


def direction_face(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(face, u, v) of directions (..., 3): the major axis picks the face."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    use_x = (ax >= ay) & (ax >= az)
    use_y = ~use_x & (ay >= az)
    face = np.where(use_x, np.where(x > 0, 0, 1),
                    np.where(use_y, np.where(y > 0, 2, 3), np.where(z > 0, 4, 5)))
    # s, t per face from the table in face_direction, divided by the major component
    major = np.where(use_x, ax, np.where(use_y, ay, az))
    x, y, z = x / major, y / major, z / major
    s = np.select([face == 0, face == 1, face < 4, face == 4], [-z, z, x, x], -x)
    t = np.select([face < 2, face == 2, face == 3], [-y, z, -z], -y)
    return face, 0.5 * (s + 1.0), 0.5 * (t + 1.0)


def _texel(faces: np.ndarray, face: np.ndarray, xi: np.ndarray, yi: np.ndarray) -> np.ndarray:
    """Texel (xi, yi) of ``face``. An index one past an edge is moved to the neighbouring face
    by projecting the texel centre on the extended face plane (seamless filtering); one past a
    corner, where no texel exists, is the mean of the three texels meeting there (what the
    Vulkan spec suggests for cube corners)."""
    n = faces.shape[1]
    x_out = (xi < 0) | (xi >= n)
    y_out = (yi < 0) | (yi >= n)
    corner = x_out & y_out
    xc, yc = np.clip(xi, 0, n - 1), np.clip(yi, 0, n - 1)
    value = _across(faces, face, np.where(corner, xc, xi), yi)
    if corner.any():
        value = value.copy()
        f, x, y = face[corner], xi[corner], yi[corner]
        value[corner] = (faces[f, yc[corner].astype(np.int64), xc[corner].astype(np.int64)]
                         + _across(faces, f, x, yc[corner])
                         + _across(faces, f, xc[corner], y)) / 3.0
    return value


def _across(faces: np.ndarray, face: np.ndarray, xi: np.ndarray, yi: np.ndarray) -> np.ndarray:
    n = faces.shape[1]
    out = (xi < 0) | (xi >= n) | (yi < 0) | (yi >= n)
    if out.any():
        d = face_direction(face[out], (xi[out] + 0.5) / n, (yi[out] + 0.5) / n)
        f2, u2, v2 = direction_face(d)
        face, xi, yi = face.copy(), xi.copy(), yi.copy()
        face[out] = f2
        xi[out] = np.clip(np.floor(u2 * n), 0, n - 1)
        yi[out] = np.clip(np.floor(v2 * n), 0, n - 1)
    return faces[face, yi.astype(np.int64), xi.astype(np.int64)]


def cube_bilinear(faces: np.ndarray, d: np.ndarray, *, bound: bool = False):
    """Bilinear lookup of (6, n, n, C) at directions (N, 3). With ``bound``, also how far
    hardware weight rounding (ibl_ref.FILTER_BITS) can move each result."""
    n = faces.shape[1]
    face, u, v = direction_face(np.asarray(d, np.float64))
    x, y = u * n - 0.5, v * n - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    t00, t10, t01, t11 = (_texel(faces, face, x0 + dx, y0 + dy)
                          for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)))
    acc = (1 - fx) * (1 - fy) * t00 + fx * (1 - fy) * t10 + (1 - fx) * fy * t01 + fx * fy * t11
    if not bound:
        return acc
    return acc, weight_slack(t00, t10, t01, t11)


def cube_trilinear(levels: list[np.ndarray], d: np.ndarray, lod: np.ndarray, *,
                   bound: bool = False):
    """Trilinear lookup in a mip chain of (6, n, n, C) levels at per-direction ``lod``; with
    ``bound`` also the weight-rounding slack (texel and mip fractions, FILTER_BITS each)."""
    lod = np.clip(np.asarray(lod, np.float64), 0.0, len(levels) - 1)
    lo = np.floor(lod).astype(np.int64)
    hi = np.minimum(lo + 1, len(levels) - 1)
    frac = (lod - lo)[:, None]
    channels = levels[0].shape[-1]
    out, low, high, slack = (np.zeros((d.shape[0], channels)) for _ in range(4))
    for m in np.unique(np.concatenate([lo, hi])):
        a, b = cube_bilinear(levels[m], d, bound=True)
        is_lo, is_hi = (lo == m)[:, None], (hi == m)[:, None]
        out += np.where(is_lo, (1 - frac) * a, 0.0) + np.where(is_hi, frac * a, 0.0)
        slack += np.where(is_lo, (1 - frac) * b, 0.0) + np.where(is_hi, frac * b, 0.0)
        low, high = np.where(is_lo, a, low), np.where(is_hi, a, high)
    if not bound:
        return out
    return out, slack + 2.0**-FILTER_BITS * np.abs(high - low)


def lut_bilinear(lut: np.ndarray, u: np.ndarray, v: np.ndarray, *, bound: bool = False):
    """Clamp-to-edge bilinear lookup of an (h, w, C) table at uv in [0, 1] (with ``bound``,
    also the weight-rounding slack)."""
    h, w = lut.shape[:2]
    x = np.clip(u * w - 0.5, 0, w - 1)
    y = np.clip(v * h - 0.5, 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 1)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 1)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    t00, t10, t01, t11 = lut[y0, x0], lut[y0, x1], lut[y1, x0], lut[y1, x1]
    acc = (1 - fx) * (1 - fy) * t00 + fx * (1 - fy) * t10 + (1 - fx) * fy * t01 + fx * fy * t11
    if not bound:
        return acc
    return acc, weight_slack(t00, t10, t01, t11)


# -- scene -----------------------------------------------------------------------------------


def camera(scene, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), unit directions (h*w, 3)) of the pinhole camera, row-major pixels."""
    t = math.tan(math.radians(scene.fov_y_deg) / 2)
    half_w = ((scene.columns - 1) / 2 * scene.spacing + scene.radius) * 1.08
    half_h = (scene.row_gap / 2 + scene.radius) * 1.08
    cam_z = max(half_w / (width / height * t), half_h / t) + scene.radius
    py, px = np.mgrid[0:height, 0:width].astype(np.float64)
    sx = (2 * (px + 0.5) / width - 1) * (width / height) * t
    sy = (1 - 2 * (py + 0.5) / height) * t
    d = np.stack([sx, sy, -np.ones_like(sx)], -1).reshape(-1, 3)
    return np.array([0.0, 0.0, cam_z]), d / np.linalg.norm(d, axis=1, keepdims=True)


def intersect(scene, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sphere id or -1, unit normal) of the nearest hit of each ray."""
    best = np.full(len(dirs), np.inf)
    ids = np.full(len(dirs), -1)
    normal = np.zeros_like(dirs)
    for sid in range(2 * scene.columns):
        row, col = divmod(sid, scene.columns)
        c = np.array([(col - (scene.columns - 1) / 2) * scene.spacing,
                      (0.5 - row) * scene.row_gap, 0.0])
        oc = origin - c
        b = dirs @ oc
        disc = b * b - (oc @ oc - scene.radius ** 2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        take = (disc >= 0) & (t > 0) & (t < best)
        best = np.where(take, t, best)
        ids = np.where(take, sid, ids)
        p = origin + t[:, None] * dirs - c
        normal = np.where(take[:, None], p / scene.radius, normal)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    return ids, normal


def rotate_to_env(d: np.ndarray, yaw_deg: float) -> np.ndarray:
    s, c = math.sin(math.radians(yaw_deg)), math.cos(math.radians(yaw_deg))
    return np.stack([c * d[:, 0] + s * d[:, 2], d[:, 1], -s * d[:, 0] + c * d[:, 2]], -1)


def materials(scene, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roughness, F0 (N, 3), albedo (N, 3)) of each sphere id."""
    row, col = np.divmod(ids, scene.columns)
    r = col / (scene.columns - 1)
    metal = (row == 1)[:, None]
    f0 = np.where(metal, np.asarray(scene.metal_f0, np.float64), scene.dielectric_f0)
    albedo = np.where(metal, 0.0, scene.albedo) * np.ones((len(ids), 3))
    return r, f0, albedo


def shade_split_sum(scene, products: dict, width: int, height: int, yaw_deg: float = 0.0,
                    *, bound: bool = False):
    """(h, w, 3) radiance and (h, w) sphere id (-1: background) of the split-sum preview.

    ``products``: "skybox" (6, n, n, 3), "irradiance" (6, n, n, 3), "prefiltered" (list of
    levels), "brdf_lut" (h, w, 2), all float arrays of the decoded products. With ``bound``,
    a third (h, w, 3) array: how far hardware weight rounding in the four lookups can move
    each pixel (first order, FILTER_BITS).
    """
    origin, dirs = camera(scene, width, height)
    ids, n = intersect(scene, origin, dirs)
    out = np.zeros((len(dirs), 3))
    slack = np.zeros((len(dirs), 3))
    bg = ids < 0
    sky, sky_b = cube_bilinear(products["skybox"], rotate_to_env(dirs[bg], yaw_deg), bound=True)
    out[bg], slack[bg] = sky[:, :3], sky_b[:, :3]
    hit = ~bg
    r, f0, albedo = materials(scene, ids[hit])
    nh, v = n[hit], -dirs[hit]
    n_dot_v = np.maximum(np.sum(nh * v, axis=1), 0.0)
    refl = dirs[hit] - 2 * np.sum(dirs[hit] * nh, axis=1, keepdims=True) * nh
    irr, irr_b = cube_bilinear(products["irradiance"], rotate_to_env(nh, yaw_deg), bound=True)
    levels = products["prefiltered"]
    pre, pre_b = cube_trilinear(levels, rotate_to_env(refl, yaw_deg), r * (len(levels) - 1),
                                bound=True)
    ab, ab_b = lut_bilinear(products["brdf_lut"], n_dot_v, r, bound=True)
    spec = f0 * ab[:, :1] + ab[:, 1:2]
    out[hit] = irr[:, :3] * albedo + pre[:, :3] * spec
    slack[hit] = (irr_b[:, :3] * albedo + pre_b[:, :3] * spec
                  + pre[:, :3] * (f0 * ab_b[:, :1] + ab_b[:, 1:2]))
    image, tags = out.reshape(height, width, 3), ids.reshape(height, width)
    return (image, tags, slack.reshape(height, width, 3)) if bound else (image, tags)


# -- GGX directional albedo under a constant environment -----------------------------------------


def specular_albedo(n_dot_v: np.ndarray, roughness: float, f0: np.ndarray, *,
                    alpha_min: float = 1e-3, geometry: str = "smith-schlick",
                    grid: int = 160) -> np.ndarray:
    """∫ f_spec(l) (N·L) dl for each N·V (N,), by a midpoint grid over the GGX half-vector
    distribution: with D(h)(N·H) dω_h a probability measure, the integral is
    E[G F (V·H) / ((N·V)(N·H))] over it, L = reflect(V, H), zero when N·L ≤ 0."""
    alpha = max(roughness * roughness, alpha_min)
    a2 = alpha * alpha
    xi = (np.arange(grid) + 0.5) / grid
    cos_h = np.sqrt((1 - xi) / (1 + (a2 - 1) * xi))
    phi = 2 * np.pi * xi
    ch, ph = np.meshgrid(cos_h, phi, indexing="ij")
    sh = np.sqrt(1 - ch ** 2)
    hx, hz = (sh * np.cos(ph)).ravel(), ch.ravel()
    out = np.zeros((len(n_dot_v), 3))
    for i, nv in enumerate(np.asarray(n_dot_v, np.float64)):
        vx, vz = math.sqrt(max(0.0, 1 - nv * nv)), nv
        vh = vx * hx + vz * hz
        lz = 2 * vh * hz - vz
        ok = (lz > 0) & (vh > 0)
        nl = np.where(ok, lz, 1.0)
        if geometry == "smith-schlick":
            k = alpha / 2
            g = (nv / (nv * (1 - k) + k)) * (nl / (nl * (1 - k) + k))
        else:
            g = 2 * nl * nv / (nl * np.sqrt(a2 + (1 - a2) * nv * nv)
                               + nv * np.sqrt(a2 + (1 - a2) * nl * nl))
        fc = (1 - np.clip(vh, 0, 1)) ** 5
        w = np.where(ok, g * vh / (nv * hz), 0.0)
        a, b = w.mean() * 1.0, (w * fc).mean()
        out[i] = np.asarray(f0) * (a - b) + b  # F = F0 (1 - Fc) + Fc
    return out


# -- synthetic products for the runtime and preview tests ----------------------------------------


def texel_directions(n: int) -> np.ndarray:
    """(6, n, n, 3) unit directions of the texel centres of a cube of face size n."""
    c = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(c, c)
    d = np.stack([face_direction(np.full(u.shape, f), u, v) for f in range(6)])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def equirect_directions(height: int, width: int) -> np.ndarray:
    """(h, w, 3) pixel-centre directions: u = 0.5 along +X, 0.75 along +Z, row 0 the zenith."""
    v, u = np.meshgrid((np.arange(height) + 0.5) / height, (np.arange(width) + 0.5) / width,
                       indexing="ij")
    phi, lat = (u - 0.5) * 2 * np.pi, (0.5 - v) * np.pi
    return np.stack([np.cos(lat) * np.cos(phi), np.sin(lat), np.cos(lat) * np.sin(phi)], -1)


def smooth_env(d: np.ndarray, blur: float = 0.0) -> np.ndarray:
    """A smooth, coloured, strictly positive radiance field; ``blur`` in [0, 1] flattens it."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    k = 1 - 0.5 * blur
    r = 0.6 + 0.5 * k * np.maximum(y, 0) + 0.8 * k * np.maximum(x, 0) ** 2
    g = 0.5 + 0.3 * k * z + 0.2 * y
    b = 0.4 + 0.6 * k * np.maximum(-y, 0) + 0.3 * (x * z)
    return np.stack([r, g, b], -1).astype(np.float32)


def write_products(folder, *, face: int = 16, mips: int = 5, irr: int = 8, lut: int = 32,
                   eq_size: tuple[int, int] = (32, 64), bc6h_skybox: bytes | None = None):
    """KTX2 products (+ alias table and source .exr) of ``smooth_env``; returns the path map.

    Skybox and prefiltered are RGBA16F (the skybox is BC6H when ``bc6h_skybox`` blocks are
    given), irradiance B10G11R11, the LUT RG16 holding a smooth (A, B) field.
    """
    from pathlib import Path

    import OpenEXR

    from iblkit.formats import VkFormat, float_to_half, pack_b10g11r11, pack_rg16_unorm
    from iblkit.ibl.alias import AliasTable
    from iblkit.io.ktx2 import Ktx2Texture, encode_ktx2

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    def half(rgb):
        rgba = np.concatenate([rgb, np.ones((*rgb.shape[:-1], 1), np.float32)], -1)
        return float_to_half(rgba).astype("<u2").tobytes()

    def tex(vk, n, levels, faces=6):
        return Ktx2Texture(vk_format=int(vk), width=n, height=n, face_count=faces,
                           levels=levels, key_values={})

    sky = (tex(VkFormat.BC6H_UFLOAT_BLOCK, face, [bc6h_skybox]) if bc6h_skybox
           else tex(VkFormat.R16G16B16A16_SFLOAT, face, [half(smooth_env(texel_directions(face)))]))
    u = (np.arange(lut) + 0.5) / lut
    uu, vv = np.meshgrid(u, u)
    ab = np.stack([1 - 0.6 * vv * (1 - uu), 0.05 + 0.2 * vv * uu], -1)
    textures = {
        "skybox": sky,
        "irradiance": tex(VkFormat.B10G11R11_UFLOAT_PACK32, irr, [
            pack_b10g11r11(smooth_env(texel_directions(irr), 1.0)).astype("<u4").tobytes()]),
        "prefiltered": tex(VkFormat.R16G16B16A16_SFLOAT, face, [
            half(smooth_env(texel_directions(max(1, face >> m)), m / max(mips - 1, 1)))
            for m in range(mips)]),
        "brdf_lut": tex(VkFormat.R16G16_UNORM, lut, [pack_rg16_unorm(ab).astype("<u2").tobytes()],
                        faces=1),
    }
    paths = {}
    for name, t in textures.items():
        paths[name] = folder / f"{name}.ktx2"
        paths[name].write_bytes(encode_ktx2(t))
    eq = smooth_env(equirect_directions(*eq_size))
    src = folder / "source.exr"
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {"RGB": np.ascontiguousarray(eq)}).write(str(src))
    paths["alias_table"] = folder / "alias_table.bin"
    AliasTable.from_equirect(eq).save(paths["alias_table"])
    return paths, src, eq
