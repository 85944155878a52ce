"""An offline float64 render of the shared scene as three.js r188 shades it (MeshStandardMaterial
under a PMREM ``scene.environment``, no lights), from the three target's KTX2 files: what the
viewer page must show, computed without a browser, three or a GPU.

three's IBL path (src/renderers/shaders/ShaderChunk, r188), reproduced term by term:

- roughness = min(max(r, 0.045) + geometryRoughness, 1), geometryRoughness the largest screen
  derivative of the normal (lights_physical_fragment);
- dfg = three's 16×16 DFG LUT (DFGLUTData.js, read here from the vendored three.module.js) at
  (roughness, n·v), bilinear (lights_fragment_begin);
- specular radiance: the cube at lod = maxLod·r(2 − r) along normalize(mix(reflect(−v, n), n,
  r⁴)), trilinear (envmap_physical_pars_fragment, envmap_common_pars_fragment);
- irradiance: π × the last level along n;
- multiple scattering (computeMultiscattering, Fdez-Agüera): FssEss = F0·A + B, Ess = A + B,
  Favg = F0 + (1 − F0)/21, Fms = FssEss·Favg / (1 − (1 − Ess)·Favg); specular =
  radiance·(FssEss + Fms·(1 − Ess)) with F0 = 0.04 (dielectric) or the base colour (metal);
  diffuse = irradiance/π · base·(1 − metalness) · (1 − FssEss − Fms·(1 − Ess)) at F0 = 0.04.

Cube texels are sampled bilinearly within a face (clamped at its edges, where WebGL2 filters
across the seam: a sub-texel difference on a handful of pixels of a sphere's mean).
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import numpy as np

from iblkit.formats import half_to_float
from iblkit.io.ktx2 import read_ktx2
from iblkit.targets.three import to_three_faces
from scene import Scene, camera_rays, sphere_hits

WEB = Path(__file__).resolve().parents[2] / "src" / "iblkit" / "web"


@cache
def dfg_lut() -> np.ndarray:
    """three's DFG LUT as (16 rows: n·v, 16 columns: roughness, 2) float64 (scale, bias)."""
    js = (WEB / "three" / "build" / "three.module.js").read_text("utf-8")
    start = js.index("Precomputed DFG LUT")
    block = re.search(r"new Uint16Array\(\s*\[(.*?)\]\s*\)", js[start:], re.S)
    words = [int(w, 16) for w in re.findall(r"0x[0-9a-fA-F]+", block.group(1))]
    if len(words) != 16 * 16 * 2:
        raise AssertionError(f"three's DFG LUT: {len(words)} values, expected 512")
    return half_to_float(np.array(words, np.uint16)).astype(np.float64).reshape(16, 16, 2)


def cube_levels(path: Path) -> list[np.ndarray]:
    """A three target cube (RGBA16F KTX2) as float64 levels (6, n, n, 3) in iblkit's face
    orientation (to_three_faces undone: it is its own inverse)."""
    tex = read_ktx2(path)
    out = []
    for level in range(tex.level_count):
        n = tex.level_extent(level)[0]
        faces = np.stack([half_to_float(np.frombuffer(tex.face_bytes(level, f), "<u2"))
                          .reshape(n, n, 4) for f in range(6)])
        out.append(to_three_faces(faces[..., :3].astype(np.float64)))
    return out


def _face_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face index and (s, t) in [0, 1] of directions (docs/architecture.md's face table)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    xm = (ax >= ay) & (ax >= az)
    ym = ~xm & (ay >= az)
    ma = np.where(xm, ax, np.where(ym, ay, az))
    face = np.where(xm, np.where(x > 0, 0, 1),
                    np.where(ym, np.where(y > 0, 2, 3), np.where(z > 0, 4, 5)))
    sn = np.where(xm, np.where(x > 0, -z, z), np.where(ym | (z > 0), x, -x))
    tn = np.where(ym, np.where(y > 0, z, -z), -y)
    return face, 0.5 * (sn / ma + 1), 0.5 * (tn / ma + 1)


def sample_level(level: np.ndarray, d: np.ndarray) -> np.ndarray:
    n = level.shape[1]
    face, s, t = _face_uv(d)
    px, py = s * n - 0.5, t * n - 0.5
    x0, y0 = np.floor(px).astype(int), np.floor(py).astype(int)
    fx, fy = (px - x0)[..., None], (py - y0)[..., None]

    def tap(yy, xx):
        return level[face, np.clip(yy, 0, n - 1), np.clip(xx, 0, n - 1)]

    return ((tap(y0, x0) * (1 - fx) + tap(y0, x0 + 1) * fx) * (1 - fy)
            + (tap(y0 + 1, x0) * (1 - fx) + tap(y0 + 1, x0 + 1) * fx) * fy)


def sample_cube(levels: list[np.ndarray], d: np.ndarray, lod: np.ndarray) -> np.ndarray:
    """Trilinear lookup of directions ``d`` (..., 3) at fractional ``lod`` (...)."""
    lod = np.clip(lod, 0, len(levels) - 1)
    out = np.zeros((*d.shape[:-1], 3))
    lo = np.floor(lod).astype(int)
    for m in np.unique(lo):
        sel = lo == m
        f = (lod[sel] - m)[:, None]
        a = sample_level(levels[m], d[sel])
        b = sample_level(levels[min(m + 1, len(levels) - 1)], d[sel]) if m + 1 < len(levels) \
            else a
        out[sel] = a * (1 - f) + b * f
    return out


def _lut(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear, clamp-to-edge lookup of the DFG LUT at texture coordinates (u, v)."""
    lut = dfg_lut()
    px, py = np.clip(u, 0, 1) * 16 - 0.5, np.clip(v, 0, 1) * 16 - 0.5
    x0, y0 = np.floor(px).astype(int), np.floor(py).astype(int)
    fx, fy = (px - x0)[..., None], (py - y0)[..., None]

    def tap(yy, xx):
        return lut[np.clip(yy, 0, 15), np.clip(xx, 0, 15)]

    return ((tap(y0, x0) * (1 - fx) + tap(y0, x0 + 1) * fx) * (1 - fy)
            + (tap(y0 + 1, x0) * (1 - fx) + tap(y0 + 1, x0 + 1) * fx) * fy)


def _multiscatter(dfg: np.ndarray, f0: np.ndarray) -> np.ndarray:
    """FssEss + Fms·Ems of computeMultiscattering (F90 = 1), (..., 3)."""
    a, b = dfg[..., :1], dfg[..., 1:]
    fss_ess = f0 * a + b
    ems = 1 - (a + b)
    f_avg = f0 + (1 - f0) / 21
    return fss_ess + fss_ess * f_avg / (1 - ems * f_avg) * ems


def render(scene: Scene, levels: list[np.ndarray]) -> np.ndarray:
    """(H, W, 3) float64 linear radiance of the scene's spheres (0 elsewhere), as three shades
    them under the PMREM ``levels``; before tone mapping, exposure 1."""
    eye, d = camera_rays(scene)
    h, w = d.shape[:2]
    index, _ = sphere_hits(scene)
    # the camera's basis: three takes the derivatives of the view-space normal
    cam = scene.data["camera"]
    back = eye - np.array(cam["target"], float)
    back /= np.linalg.norm(back)
    right = np.cross(cam["up"], back)
    right /= np.linalg.norm(right)
    to_view = np.stack([right, np.cross(back, right), back], axis=1)
    out = np.zeros((h, w, 3))
    max_lod = len(levels) - 1
    spheres = scene.data["spheres"]
    for i, s in enumerate(scene.spheres):
        # normals on every pixel near the sphere (the ray's closest point where it misses), so
        # 2×2-quad derivatives exist at each of its pixels, as on the GPU
        oc = s.centre - eye
        t_mid = d @ oc
        miss2 = np.maximum(oc @ oc - t_mid**2, 0)
        t_hit = t_mid - np.sqrt(np.maximum(s.radius**2 - miss2, 0))
        n = eye + d * t_hit[..., None] - s.centre
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        # fine derivatives within each 2×2 quad (dFdx/dFdy), |·| per component, max over x/y
        nq = (n @ to_view)[: h // 2 * 2, : w // 2 * 2]
        dx = np.abs(nq[:, 1::2] - nq[:, 0::2]).repeat(2, axis=1)
        dy = np.abs(nq[1::2] - nq[0::2]).repeat(2, axis=0)
        geo = np.zeros((h, w))
        geo[: h // 2 * 2, : w // 2 * 2] = np.maximum(dx, dy).max(axis=-1)
        sel = index == i
        if not sel.any():
            continue
        nn, v, g = n[sel], -d[sel], geo[sel]
        rough = np.minimum(max(s.roughness, 0.045) + g, 1.0)
        n_dot_v = np.clip(np.sum(nn * v, -1), 0, 1)
        dfg = _lut(rough, n_dot_v)
        base = np.array(spheres[i]["base_colour"], float)
        f0 = base if s.metallic >= 0.5 else np.full(3, 0.04)
        spec_w = _multiscatter(dfg, f0) * s.metallic + _multiscatter(dfg, np.full(3, 0.04)) * (
            1 - s.metallic)
        r = -v - 2 * np.sum(-v * nn, -1, keepdims=True) * nn
        r = r + (nn - r) * (rough**4)[:, None]
        r /= np.linalg.norm(r, axis=-1, keepdims=True)
        radiance = sample_cube(levels, r, max_lod * rough * (2 - rough))
        irradiance = np.pi * sample_cube(levels, nn, np.full(len(nn), float(max_lod)))
        diffuse = irradiance / np.pi * base * (1 - s.metallic) * (
            1 - _multiscatter(dfg, np.full(3, 0.04)))
        out[sel] = diffuse + radiance * spec_w
    return out
