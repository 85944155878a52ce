"""Helpers shared by several test modules (import as ``from helpers import ...``)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import imagecodecs
import numpy as np
import OpenEXR
import texture2ddecoder
from PIL import Image

from iblkit.io.ktx2 import Ktx2Texture
from reference.ktx2_ref import ref_level_size

#: Text with terminal controls, an OSC title, a C1 CSI, a bidi override and a NUL.
HOSTILE = "\x1b[2J\x1b]0;pwned\x07\r\x9b31m\u202etxt.exe\x00"


# --- images on disk ----------------------------------------------------------------------------


def write_exr(path: str | Path, rgb: np.ndarray) -> str:
    """An (H, W, 3) float32 scanline EXR (ZIP) at ``path``; returns the path as a string."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}).write(str(path))
    return str(path)


def write_png(path: Path, pixels: np.ndarray) -> Path:
    if pixels.dtype == np.uint16:
        path.write_bytes(imagecodecs.png_encode(pixels))
    else:
        Image.fromarray(pixels).save(path)
    return path


def pattern(h: int, w: int, channels: int = 3, seed: int = 0) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    rng = np.random.default_rng(seed)
    chans = [128 + 90 * np.sin(x / 5 + 6 * p) * np.cos(y / 7 + 3 * p) for p in rng.random(channels)]
    return np.clip(np.round(np.stack(chans, axis=2)), 0, 255).astype(np.uint8)


def noise_png(path: Path, size: int = 16, seed: int = 0) -> Path:
    """A size² RGB PNG of uniform noise."""
    rng = np.random.default_rng(seed)
    Image.fromarray((rng.random((size, size, 3)) * 255).astype(np.uint8)).save(path)
    return path


def gradient_png(path: Path, h: int = 24, w: int = 20, seed: int = 0) -> Path:
    """An h×w RGB PNG of ramps with a little noise."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([x * 9, y * 7, 255 - x * y % 256], -1) + rng.integers(0, 8, (h, w, 3))
    Image.fromarray(np.clip(img, 0, 255).astype(np.uint8)).save(path)
    return path


def png_bytes(value: int, size: int = 4) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((size, size, 3), value, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def t2d(data: bytes, w: int, h: int, kind: str) -> np.ndarray:
    """Decode one level with texture2ddecoder (BGRA out) and crop to the level size."""
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    fn = texture2ddecoder.decode_bc7 if kind == "bc7" else texture2ddecoder.decode_bc5
    out = np.frombuffer(fn(data, pw, ph), np.uint8).reshape(ph, pw, 4)[:h, :w]
    return out[..., [2, 1, 0, 3]]


# --- ORM packing inputs --------------------------------------------------------------------------


def orm_maps(tmp_path: Path, h: int = 24, w: int = 32) -> dict[str, Path]:
    """rock_ao/roughness/metallic PNGs (one grey channel each) in ``tmp_path``."""
    grey = {k: np.ascontiguousarray(pattern(h, w, 1, seed=s)[..., 0])
            for k, s in (("ao", 1), ("roughness", 2), ("metallic", 3))}
    return {k: write_png(tmp_path / f"rock_{k}.png", v) for k, v in grey.items()}


def gltf_with_separate_maps(tmp_path: Path) -> Path:
    write_png(tmp_path / "base.png", pattern(16, 16))
    write_png(tmp_path / "occ.png", pattern(16, 16, 1)[..., 0].copy())
    write_png(tmp_path / "mr.png", pattern(16, 16, 3, seed=8))
    doc = {
        "asset": {"version": "2.0"},
        "images": [{"uri": "base.png"}, {"uri": "occ.png"}, {"uri": "mr.png"}],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}],
        "materials": [{
            "name": "Rock Mat",
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                     "metallicRoughnessTexture": {"index": 2}},
            "occlusionTexture": {"index": 1},
        }],
    }
    path = tmp_path / "model.gltf"
    path.write_text(json.dumps(doc))
    return path


# --- KTX2 and bake folders -----------------------------------------------------------------------


def make_texture(vk, w, h, faces=1, levels=1, seed=0, kv=None) -> Ktx2Texture:
    rng = np.random.default_rng(seed)
    data = [
        rng.integers(0, 256, faces * ref_level_size(vk, w, h, i), dtype=np.uint8).tobytes()
        for i in range(levels)
    ]
    return Ktx2Texture(vk, w, h, faces, data, dict(kv or {}))


def bake_folder(env, tmp_path: Path) -> Path:
    """A folder shaped like bake_environment(output_dir=...) output, over the test products
    (``env`` as tests/reference/shading_ref.py's ``write_products`` returns it)."""
    paths, src, _ = env
    folder = tmp_path / "bake"
    folder.mkdir()
    products = {}
    for name, p in paths.items():
        (folder / p.name).write_bytes(p.read_bytes())
        products[name] = {"file": p.name}
    (folder / "manifest.json").write_text(json.dumps({
        "fallback": False, "source": {"path": str(src)}, "products": products,
        "recipe": {"lut_geometry": "smith-schlick"}}))
    return folder
