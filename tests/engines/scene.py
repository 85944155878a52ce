"""The shared browser test scene (scene.json) and what the tests measure in its renders.

Everything here is engine-independent: the camera's rays, which pixels see which sphere and
what direction the mirror ball reflects there are computed analytically from scene.json, so an
engine's render is measured against the scene, never against the engine itself.

Conventions are iblkit's (docs/architecture.md): right-handed world, +Y up; the equirect's
row 0 is the zenith and ``u = φ/2π + ½`` with ``φ = atan2(d.z, d.x)``.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import imagecodecs
import numpy as np
import pytest

from testenv import SHARED_DATA

SCENE_FILE = Path(__file__).with_name("scene.json")
#: Rec. 709 luminance weights (linear RGB)
LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class Sphere:
    name: str
    centre: np.ndarray
    radius: float
    metallic: float
    roughness: float


@dataclass(frozen=True, eq=False)  # hashed by identity: the geometry caches key on it
class Scene:
    data: dict  # scene.json as read (the pages get the same file)
    width: int
    height: int
    spheres: tuple[Sphere, ...]

    def sphere(self, name: str) -> Sphere:
        return next(s for s in self.spheres if s.name == name)

    @property
    def grid(self) -> tuple[Sphere, ...]:
        """The 12 grid spheres (without the mirror ball)."""
        return tuple(s for s in self.spheres if s.name != "mirror")

    def environment(self, name: str) -> dict:
        return self.data["environments"][name]


@cache
def load_scene() -> Scene:
    data = json.loads(SCENE_FILE.read_text())
    spheres = tuple(
        Sphere(s["name"], np.array(s["centre"], float), float(s["radius"]), float(s["metallic"]),
               float(s["roughness"]))
        for s in data["spheres"])
    return Scene(data, data["canvas"]["width"], data["canvas"]["height"], spheres)


# --- geometry ----------------------------------------------------------------------------------


def camera_rays(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), directions (H, W, 3)) through each pixel centre, row 0 at the top.

    A pinhole camera looking from ``position`` at ``target`` with ``up`` and a vertical field
    of view, as three.js' PerspectiveCamera + lookAt (and every engine's default) define it.
    """
    cam = scene.data["camera"]
    eye = np.array(cam["position"], float)
    forward = np.array(cam["target"], float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, cam["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_y = np.tan(np.radians(cam["fov_y_deg"]) / 2)
    tan_x = tan_y * scene.width / scene.height
    x = (2 * (np.arange(scene.width) + 0.5) / scene.width - 1) * tan_x
    y = (1 - 2 * (np.arange(scene.height) + 0.5) / scene.height) * tan_y
    d = forward + x[None, :, None] * right + y[:, None, None] * up
    return eye, d / np.linalg.norm(d, axis=-1, keepdims=True)


@cache
def sphere_hits(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel: the index of the nearest sphere hit (-1: none) and the ray's closest
    approach to that sphere's centre as a fraction of its radius."""
    eye, d = camera_rays(scene)
    index = np.full(d.shape[:2], -1)
    depth = np.full(d.shape[:2], np.inf)
    approach = np.full(d.shape[:2], np.inf)
    for i, s in enumerate(scene.spheres):
        oc = s.centre - eye
        t_mid = d @ oc
        miss2 = oc @ oc - t_mid**2
        inside = miss2 < s.radius**2
        t_hit = t_mid - np.sqrt(np.where(inside, s.radius**2 - miss2, 0))
        nearer = inside & (t_hit < depth)
        index[nearer], depth[nearer] = i, t_hit[nearer]
        approach[nearer] = np.sqrt(miss2[nearer]) / s.radius
    return index, approach


def sphere_mask(scene: Scene, name: str, inner: float = 0.85) -> np.ndarray:
    """(H, W) bool: pixels that see sphere ``name`` within ``inner`` of its radius from its
    centre (as seen), so silhouettes and the engines' tessellation stay out of the means."""
    index, approach = sphere_hits(scene)
    i = [s.name for s in scene.spheres].index(name)
    return (index == i) & (approach <= inner)


def mirror_directions(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(mask (H, W), reflected world directions (H, W, 3)) on the mirror ball."""
    eye, d = camera_rays(scene)
    ball = scene.sphere("mirror")
    mask = sphere_mask(scene, "mirror", inner=0.97)
    oc = ball.centre - eye
    t_mid = d @ oc
    miss2 = np.maximum(oc @ oc - t_mid**2, 0)
    t_hit = t_mid - np.sqrt(np.maximum(ball.radius**2 - miss2, 0))
    n = eye + d * t_hit[..., None] - ball.centre
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    r = d - 2 * np.sum(d * n, axis=-1, keepdims=True) * n
    return mask, r


def uv_sphere(segments_w: int, segments_h: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3) float32 on the unit sphere, triangle indices (M, 3) uint32),
    counter-clockwise seen from outside (glTF's front faces)."""
    theta = np.linspace(0, np.pi, segments_h + 1)  # from +Y down
    phi = np.linspace(0, 2 * np.pi, segments_w + 1)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    pos = np.stack([-np.cos(phi)[None, :] * st, np.broadcast_to(ct, (len(theta), len(phi))),
                    np.sin(phi)[None, :] * st], -1).reshape(-1, 3).astype(np.float32)
    w = segments_w + 1
    tris = []
    for i in range(segments_h):
        for j in range(segments_w):
            a, b, c, d = i * w + j, (i + 1) * w + j, (i + 1) * w + j + 1, i * w + j + 1
            if i > 0:
                tris.append((a, b, d))
            if i < segments_h - 1:
                tris.append((b, c, d))
    return pos, np.array(tris, np.uint32)


def _look_at_quaternion(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> list[float]:
    """The rotation (x, y, z, w) turning a glTF camera (looking down −Z, +Y up) to look from
    ``eye`` at ``target``."""
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.stack([r, u, -f], axis=1)  # columns: the camera's x, y, z axes in the world
    w = np.sqrt(max(0.0, 1 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    return [float(x), float(y), float(z), float(w)]


def scene_gltf(scene: Scene) -> dict:
    """The scene as a self-contained glTF 2.0 (JSON, buffer as a data URI): one unit-sphere
    mesh per material, scaled and placed per sphere, and the camera as camera 0."""
    seg = scene.data["sphere_segments"]
    pos, tris = uv_sphere(seg["width"], seg["height"])
    blob = pos.tobytes() + tris.tobytes()  # positions double as normals on the unit sphere
    gltf: dict = {
        "asset": {"version": "2.0", "generator": "iblkit tests (tests/engines/scene.py)"},
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(blob).decode()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": pos.nbytes, "target": 34962},
            {"buffer": 0, "byteOffset": pos.nbytes, "byteLength": tris.nbytes, "target": 34963}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3",
             "min": pos.min(0).tolist(), "max": pos.max(0).tolist()},
            {"bufferView": 1, "componentType": 5125, "count": tris.size, "type": "SCALAR"}],
        "materials": [], "meshes": [], "nodes": [],
    }
    for k, s in enumerate(scene.data["spheres"]):
        gltf["materials"].append({"name": s["name"], "pbrMetallicRoughness": {
            "baseColorFactor": [*s["base_colour"], 1.0], "metallicFactor": s["metallic"],
            "roughnessFactor": s["roughness"]}})
        gltf["meshes"].append({"name": s["name"], "primitives": [
            {"attributes": {"POSITION": 0, "NORMAL": 0}, "indices": 1, "material": k}]})
        gltf["nodes"].append({"name": s["name"], "mesh": k, "translation": s["centre"],
                              "scale": [s["radius"]] * 3})
    cam = scene.data["camera"]
    gltf["cameras"] = [{"type": "perspective", "perspective": {
        "yfov": float(np.radians(cam["fov_y_deg"])), "aspectRatio": scene.width / scene.height,
        "znear": cam["near"], "zfar": cam["far"]}}]
    gltf["nodes"].append({"name": "camera", "camera": 0, "translation": cam["position"],
                          "rotation": _look_at_quaternion(np.array(cam["position"], float),
                                                          np.array(cam["target"], float),
                                                          np.array(cam["up"], float))})
    gltf["scenes"] = [{"nodes": list(range(len(gltf["nodes"])))}]
    gltf["scene"] = 0
    return gltf


# --- environments ------------------------------------------------------------------------------


def equirect_directions(width: int) -> np.ndarray:
    """(W/2, W, 3) unit directions of an equirect's pixel centres in iblkit's convention."""
    h = width // 2
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(h) + 0.5) / h
    phi = (u - 0.5) * 2 * np.pi
    lat = (0.5 - v) * np.pi
    cl = np.cos(lat)[:, None]
    return np.stack([cl * np.cos(phi)[None, :], np.broadcast_to(np.sin(lat)[:, None], (h, width)),
                     cl * np.sin(phi)[None, :]], axis=-1)


def marker_equirect(scene: Scene) -> np.ndarray:
    """The axis-marker environment as an (H, W, 3) float32 equirect (iblkit's conventions)."""
    env = scene.environment("markers")
    d = equirect_directions(env["width"])
    img = np.empty(d.shape, np.float32)
    img[:] = env["background"]
    cos_r = np.cos(np.radians(env["disc_radius_deg"]))
    for m in env["markers"]:
        img[d @ np.array(m["axis"], float) >= cos_r] = m["colour"]
    return img


def hdri_equirect(scene: Scene, shared_data: Path) -> np.ndarray:
    """The scene's real HDRI, box-downscaled to the scene's width, as float32."""
    from iblkit.io.hdr import load_hdr

    env = scene.environment("hdri")
    src = load_hdr(shared_data / env["source"]).pixels
    f = src.shape[1] // env["width"]
    if f < 1 or src.shape[1] % env["width"] or src.shape[0] * 2 != src.shape[1]:
        raise ValueError(f"{env['source']}: {src.shape[1]}x{src.shape[0]} does not box-downscale "
                         f"to {env['width']}")
    h, w = src.shape[0] // f, src.shape[1] // f
    return src.reshape(h, f, w, f, 3).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)


def need(renders: dict, env: str):
    """``renders[env]``, or a skip naming the missing shared data."""
    if env not in renders:
        pytest.skip(f"shared test data not found at {SHARED_DATA} (set IBLKIT_SHARED_DIR)")
    return renders[env]


@pytest.fixture(scope="session")
def environment_pixels(environments) -> dict[str, object]:
    """The environments as the engines read them (RGBE-rounded float32 equirects)."""
    return {k: read_rgbe(p) for k, p in environments.items()}


def write_rgbe(path: Path, rgb: np.ndarray) -> Path:
    """A Radiance .hdr (RLE RGBE) every engine's loader reads."""
    path.write_bytes(imagecodecs.rgbe_encode(np.ascontiguousarray(rgb, np.float32)))
    return path


def read_rgbe(path: Path) -> np.ndarray:
    """The .hdr as the engines see it (RGBE-rounded float32)."""
    return imagecodecs.rgbe_decode(path.read_bytes()).astype(np.float32)


# --- measurements ------------------------------------------------------------------------------


def sphere_luminance(image: np.ndarray, scene: Scene) -> dict[str, float]:
    """Mean Rec. 709 luminance of each sphere's inner disc in a linear (H, W, 3+) render."""
    rgb = np.asarray(image, np.float64)[..., :3]
    return {s.name: float((rgb[sphere_mask(scene, s.name)] @ LUMA).mean())
            for s in scene.spheres}


def luminance_mismatches(ours: dict[str, float], theirs: dict[str, float], rel: float = 0.03,
                         names: tuple[str, ...] | None = None) -> list[str]:
    """One line per sphere whose mean luminance differs by more than ``rel`` (relative)."""
    bad = []
    for name in names or tuple(theirs):
        a, b = ours[name], theirs[name]
        if not abs(a - b) <= rel * abs(b):
            bad.append(f"{name}: {a:.4g} vs {b:.4g} ({(a - b) / b:+.1%})")
    return bad


def cell_luminance(image: np.ndarray, scene: Scene, name: str, cells: int = 4) -> np.ndarray:
    """Mean luminance of each cell of a ``cells``×``cells`` grid over sphere ``name``'s inner
    disc (cells with fewer than 20 pixels are left out): where on the sphere the light is.

    A sphere's mean alone hardly moves when a level is blurred to the wrong roughness (blur
    keeps energy); its cells do."""
    mask = sphere_mask(scene, name)
    ys, xs = np.nonzero(mask)
    lum = np.asarray(image, np.float64)[..., :3] @ LUMA
    yb = np.linspace(ys.min(), ys.max() + 1, cells + 1).round().astype(int)
    xb = np.linspace(xs.min(), xs.max() + 1, cells + 1).round().astype(int)
    out = []
    for i in range(cells):
        for j in range(cells):
            cell = mask[yb[i]:yb[i + 1], xb[j]:xb[j + 1]]
            if cell.sum() >= 20:
                out.append(lum[yb[i]:yb[i + 1], xb[j]:xb[j + 1]][cell].mean())
    return np.array(out)


def cell_mismatches(ours: np.ndarray, theirs: np.ndarray, scene: Scene, rel: float = 0.05,
                    names: tuple[str, ...] | None = None) -> list[str]:
    """One line per sphere with a cell (``cell_luminance``) off by more than ``rel`` of the
    sphere's mean luminance in ``theirs``."""
    bad = []
    for name in names or tuple(s.name for s in scene.spheres):
        a, b = cell_luminance(ours, scene, name), cell_luminance(theirs, scene, name)
        mean = (np.asarray(theirs, np.float64)[..., :3][sphere_mask(scene, name)] @ LUMA).mean()
        worst = float(np.max(np.abs(a - b))) / mean
        if not worst <= rel:
            bad.append(f"{name}: a cell differs by {worst:.1%} of the sphere's mean")
    return bad


def marker_colours(image: np.ndarray, scene: Scene, cone_deg: float = 12.0
                   ) -> dict[str, np.ndarray]:
    """Mean linear RGB the mirror ball shows within ``cone_deg`` of each marker's axis."""
    mask, r = mirror_directions(scene)
    rgb = np.asarray(image, np.float64)[..., :3]
    out = {}
    for m in scene.environment("markers")["markers"]:
        near = mask & (r @ np.array(m["axis"], float) >= np.cos(np.radians(cone_deg)))
        if near.sum() < 10:
            raise AssertionError(f"marker {m['label']}: only {near.sum()} mirror-ball pixels "
                                 "reflect it (scene/camera changed?)")
        out[m["label"]] = rgb[near].mean(axis=0)
    return out


def marker_mismatches(image: np.ndarray, scene: Scene) -> list[str]:
    """One line per axis whose mirror-ball region is not (closest in hue to) its own marker."""
    markers = scene.environment("markers")["markers"]
    palette = {m["label"]: np.array(m["colour"], float) for m in markers}
    bad = []
    for label, seen in marker_colours(image, scene).items():
        unit = seen / max(np.linalg.norm(seen), 1e-12)
        score = {k: unit @ (c / np.linalg.norm(c)) for k, c in palette.items()}
        best = max(score, key=score.get)
        if best != label or score[label] < 0.95:
            bad.append(f"{label}: the mirror ball shows {np.round(seen, 3).tolist()} there, "
                       f"closest to {best} (cosine to {label}: {score[label]:.3f})")
    return bad


def srgb_to_linear(srgb8: np.ndarray) -> np.ndarray:
    c = np.asarray(srgb8, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
