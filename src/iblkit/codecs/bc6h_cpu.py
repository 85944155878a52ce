"""BC6H (UF16) on the CPU with ispc-texcomp: the IBL products' encoder on CPU drivers.

On lavapipe the WGSL encoder (codecs/bc6h.py) costs one LLVM compile of 5–7 CPU seconds
on a machine's first bake, more than a small bake's whole warm time; ispc-texcomp needs no
compile. Input is what the GPU encoder reads: half-float levels of a cube or 2-D array,
(layers, h, w, 3|4). Values are clamped to [0, 65504] (NaN to 0) and texels outside a level
replicate its edge, as the GPU kernel's clamped loads do. Each level becomes 16-byte blocks,
row-major per layer with the layers back to back: exactly a KTX2 level. Profile choice per
quality and its measurements: docs/bc6h.md ("CPU encoder").
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import ispc_texcomp
import numpy as np

from iblkit.choices import Bc6hQuality
from iblkit.errors import UsageError

#: ispc-texcomp BC6H profile per iblkit quality: the fastest whose mean RMSLE on bake products
#: of the six shared maps is within 10 % of the same GPU quality's (default: basic, +7.7 %;
#: slow and veryslow gain 1-2 points at 4-10x the time), else the slowest (best: veryslow,
#: +10.8 %). Measurements: docs/bc6h.md, "CPU encoder".
PROFILES: dict[Bc6hQuality, str] = {"fast": "fast", "default": "basic", "best": "veryslow"}
VERSION = ispc_texcomp.__version__
BLOCK_BYTES = 16
#: Rows of blocks per native call: enough calls to keep every core busy on a 512² level.
_STRIP_BLOCK_ROWS = 8


def encoder_name(quality: Bc6hQuality) -> str:
    """What the manifest and the cache key call the encoder of ``quality``."""
    return f"ispc-texcomp {VERSION} bc6h {PROFILES[quality]}"


def _settings(quality: Bc6hQuality) -> ispc_texcomp.BC6HEncSettings:
    if quality not in PROFILES:
        raise UsageError(f"quality {quality!r}", f"use one of {', '.join(PROFILES)}")
    return ispc_texcomp.BC6HEncSettings.from_profile(PROFILES[quality])


def _prepared(layer: np.ndarray) -> np.ndarray:
    """One (h, w, 3|4) layer as (H, W, 4) float16, clamped, padded to whole blocks by edge
    replication. Stays in float16: a 4096² face in float32 would cost 200 MB more per face."""
    h, w = layer.shape[:2]
    out = np.ones((-(-h // 4) * 4, -(-w // 4) * 4, 4), np.float16)  # alpha is ignored by BC6H
    rgb = out[:h, :w, :3]
    rgb[...] = layer[..., :3]
    np.nan_to_num(rgb, copy=False, nan=0.0, posinf=65504.0, neginf=0.0)
    np.clip(rgb, 0.0, 65504.0, out=rgb)
    out[h:, :w] = out[h - 1:h, :w]
    out[:, w:] = out[:, w - 1:w]
    return out


def _encode_strip(strip: np.ndarray, settings: ispc_texcomp.BC6HEncSettings) -> bytes:
    h, w = strip.shape[:2]
    pixels = np.ascontiguousarray(strip).tobytes()  # the surface borrows it: keep it alive
    surface = ispc_texcomp.RGBASurface(pixels, w, h, w * 8)
    blocks = ispc_texcomp.compress_blocks_bc6h(surface, settings)
    del surface, pixels
    return blocks


def encode_levels(levels: Sequence[np.ndarray], quality: Bc6hQuality = "default",
                  threads: int | None = None) -> list[bytes]:
    """BC6H blocks of each half-float level (layers, h, w, 3|4), base first.

    Strips of every level share one thread pool (ispc-texcomp releases the GIL); row-major
    block order makes the strips' concatenation the bytes of one whole-layer call.
    """
    settings = _settings(quality)
    rows = _STRIP_BLOCK_ROWS * 4
    jobs: list[tuple[int, np.ndarray]] = []
    for i, level in enumerate(levels):
        arr = np.asarray(level)
        if arr.ndim != 4 or arr.shape[-1] not in (3, 4):
            raise UsageError("bc6h input", f"expected (layers, h, w, 3|4), got {arr.shape}")
        for layer in arr:
            padded = _prepared(layer)
            jobs += [(i, padded[y:y + rows]) for y in range(0, padded.shape[0], rows)]
    workers = max(1, min(threads or os.cpu_count() or 1, len(jobs)))
    if workers == 1:
        parts = [_encode_strip(s, settings) for _, s in jobs]
    else:
        with ThreadPoolExecutor(workers, thread_name_prefix="iblkit-bc6h") as pool:
            parts = list(pool.map(lambda job: _encode_strip(job[1], settings), jobs))
    out: list[list[bytes]] = [[] for _ in levels]
    for (i, _), part in zip(jobs, parts, strict=True):
        out[i].append(part)
    return [b"".join(p) for p in out]
