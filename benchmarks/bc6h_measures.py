"""BC6H measures shared by the ``bc6h`` workload, the peers' runner and the bc6h-* workloads:
iblkit's GPU encode of a cube and ispc-texcomp's, an independent decoder (imagecodecs), and
the quality figures (RMSLE; PSNR of the Reinhard tonemap, sRGB, 8 bits)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import imagecodecs
import ispc_texcomp
import numpy as np

from iblkit.codecs.bc6h import encode_bc6h
from iblkit.gpu import PassTimer

OURS = ("fast", "default", "best")
ISPC = ("basic", "slow", "veryslow")


def rmsle(ref: np.ndarray, got: np.ndarray) -> float:
    d = np.log1p(np.maximum(got.astype(np.float64), 0)) - np.log1p(ref.astype(np.float64))
    return float(np.sqrt(np.mean(d * d)))


def _tonemap8(x: np.ndarray) -> np.ndarray:
    t = np.maximum(x.astype(np.float64), 0)
    t = t / (1 + t)
    s = np.where(t <= 0.0031308, 12.92 * t, 1.055 * np.power(t, 1 / 2.4) - 0.055)
    return np.round(np.clip(s, 0, 1) * 255)


def psnr(ref: np.ndarray, got: np.ndarray) -> float:
    mse = float(np.mean((_tonemap8(ref) - _tonemap8(got)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def decode_faces(blob: bytes, size: int) -> np.ndarray:
    """(6, size, size, 3) float16 from faces stored back to back (imagecodecs)."""
    per = len(blob) // 6
    return np.stack([imagecodecs.bcn_decode(blob[f * per:(f + 1) * per], 6,
                                            shape=(size, size, 3)) for f in range(6)])


def ispc_encode(faces: np.ndarray, profile: str) -> tuple[bytes, float]:
    settings = ispc_texcomp.BC6HEncSettings.from_profile(profile)
    out, t0 = [], time.perf_counter()
    for face in faces:
        h, w = face.shape[:2]
        raw = np.ascontiguousarray(face.astype(np.float16)).tobytes()
        surface = ispc_texcomp.RGBASurface(raw, w, h, w * 8)  # keep `raw` alive while used
        out.append(ispc_texcomp.compress_blocks_bc6h(surface, settings))
    return b"".join(out), time.perf_counter() - t0


def wait_encoded(ctx: Any, res: Any) -> None:
    """Block until the submitted encode finished (a 16-byte readback of its last level)."""
    ctx.queue.read_buffer(res.levels[-1].buffer, 0, 16)


def iblkit_encode(ctx: Any, texture: Any, quality: str) -> tuple[bytes, float, float]:
    """Blocks, wall seconds (record + submit + wait), GPU seconds (0 without timestamps)."""
    timer = PassTimer(ctx)
    t0 = time.perf_counter()
    enc = ctx.device.create_command_encoder()
    res = encode_bc6h(ctx, texture, quality=quality, command_encoder=enc, timer=timer, mips=[0])
    timer.resolve(enc)
    ctx.queue.submit([enc.finish()])
    wait_encoded(ctx, res)
    wall = time.perf_counter() - t0
    gpu = timer.results().get("bc6h", 0.0) / 1e3
    return res.read_levels(ctx)[0], wall, gpu


def make_cube(ctx: Any, path: Path, face: int) -> tuple[Any, np.ndarray]:
    from iblkit.ibl.cubemap import equirect_to_cube
    from iblkit.io.hdr import load_hdr

    img = load_hdr(path)
    cube = equirect_to_cube(ctx, img.pixels, face)
    from iblkit.gpu.textures import read_level

    return cube.texture, read_level(ctx, cube.texture, 0)[..., :3]
