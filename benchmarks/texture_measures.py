"""BC7/BC5 measures shared by the ``textures`` and ``texture-encoders`` workloads: the 8-bit
loader, iblkit's presets and the raw encoders side by side (ispc-texcomp, etcpak,
quicktex), an independent decoder (texture2ddecoder) and PSNR."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import etcpak
import imagecodecs
import ispc_texcomp
import numpy as np
import quicktex
import texture2ddecoder

from benchmarks.stats import median_time
from iblkit.codecs.bc5 import IspcBc5Encoder, QuicktexBc5Encoder
from iblkit.codecs.bc7 import BC7_PRESETS, ETCPAK_PASSES, EtcpakBc7Encoder, bc7_encoder


def load_u8(path: Path) -> np.ndarray:
    px = imagecodecs.imread(path)
    if px.ndim == 2:
        px = px[..., None]
    if px.dtype == np.uint16:
        px = np.round(px / 257.0).astype(np.uint8)
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    if px.shape[2] == 3:
        px = np.concatenate([px, np.full((*px.shape[:2], 1), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(px)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255**2 / mse)


def t2d(data: bytes, w: int, h: int, kind: str) -> np.ndarray:
    fn = texture2ddecoder.decode_bc7 if kind == "bc7" else texture2ddecoder.decode_bc5
    return np.frombuffer(fn(data, w, h), np.uint8).reshape(h, w, 4)[..., [2, 1, 0, 3]]


def timed(fn: Callable[[], bytes], runs: int) -> tuple[bytes, float]:
    """``fn``'s result and its median wall time over ``runs`` calls."""
    return median_time(fn, runs)


def ispc_raw(profile: str) -> Callable[[np.ndarray], bytes]:
    settings = ispc_texcomp.BC7EncSettings.from_profile(profile)

    def enc(img: np.ndarray) -> bytes:
        surf = ispc_texcomp.RGBASurface(img.tobytes(), img.shape[1], img.shape[0])
        return ispc_texcomp.compress_blocks_bc7(surf, settings)

    return enc


def etcpak_bc7(uber: int, perceptual: bool) -> Callable[[np.ndarray], bytes]:
    params = etcpak.BC7CompressBlockParams()
    if perceptual:
        params.init_perceptual_weights()
    else:
        params.init_linear_weights()
    params.m_uber_level = uber

    def enc(img: np.ndarray) -> bytes:
        return etcpak.compress_bc7(img.tobytes(), img.shape[1], img.shape[0], params)

    return enc


def bc7_methods(quick: bool) -> list[tuple[str, str, Callable[[np.ndarray], bytes]]]:
    cores = str(os.cpu_count())
    rows = [(f"iblkit {p} ({bc7_encoder(p, alpha=False).name})", cores,
             bc7_encoder(p, alpha=False).encode) for p in BC7_PRESETS]
    profiles = ["veryfast", "basic"] if quick else ["veryfast", "fast", "basic", "slow"]
    rows += [(f"ispc-texcomp {p}", "1", ispc_raw(p)) for p in profiles]
    ubers = (0, 2) if quick else (0, 1, 2, 3, 4)
    for u in ubers:
        for perceptual in (False, True):
            label = "perceptual" if perceptual else "linear"
            rows.append((f"etcpak raw uber {u} {label}", "1", etcpak_bc7(u, perceptual)))
    pass_sets = [(), ETCPAK_PASSES[:1]] if quick else [(), ETCPAK_PASSES[:1], ETCPAK_PASSES]
    for u in ubers:
        for passes in pass_sets:
            enc = EtcpakBc7Encoder(u, passes=passes)
            rows.append((f"iblkit {enc.name}", cores, enc.encode))
    return rows


def bc5_methods() -> list[tuple[str, str, Callable[[np.ndarray], bytes]]]:
    cores = str(os.cpu_count())
    qt = quicktex.s3tc.bc5.BC5Encoder(0, 1)

    def quicktex_raw(img: np.ndarray) -> bytes:
        raw = quicktex.RawTexture.frombytes(img.tobytes(), img.shape[1], img.shape[0])
        return qt.encode(raw).tobytes()

    def ispc_bc5(img: np.ndarray) -> bytes:
        rg = np.ascontiguousarray(img[..., :2])
        surf = ispc_texcomp.RGBASurface(rg.tobytes(), img.shape[1], img.shape[0], 2 * img.shape[1])
        return ispc_texcomp.compress_blocks_bc5(surf)

    return [
        ("iblkit default (quicktex, strips)", cores, QuicktexBc5Encoder().encode),
        ("iblkit ispc (strips)", cores, IspcBc5Encoder().encode),
        ("quicktex bc5", "1", quicktex_raw),
        ("ispc-texcomp bc5", "1", ispc_bc5),
        ("etcpak bc5", "1", lambda img: etcpak.compress_bc5(img.tobytes(), *img.shape[1::-1])),
    ]
