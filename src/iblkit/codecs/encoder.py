"""The small interface every CPU block encoder implements, plus shared block helpers.

An encoder takes an (H, W, 4) uint8 RGBA level of any size and returns ⌈W/4⌉·⌈H/4⌉ 16-byte
or 8-byte blocks in row-major order. Texels outside the level are filled by replicating the
edge texels (not transparent black, which would bleed into the edge texels' endpoints).

Strips run on a thread pool for encoders that release the GIL (ispc-texcomp, quicktex) and
on worker processes for those that hold it (etcpak; see :mod:`iblkit.codecs.workers`).
"""

from __future__ import annotations

import itertools
import logging
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Protocol, runtime_checkable

import numpy as np

from iblkit.codecs.workers import WorkerError, discard_shared_pool, shared_pool

# Rows of blocks per work item: small enough to balance two to sixteen cores on a 1024² level,
# large enough that the per-call overhead of the native encoders stays negligible.
STRIP_BLOCK_ROWS = 16
#: How the GPU block encoders' names begin (codecs/bc7_gpu.py, codecs/bc5_gpu.py), so a
#: recorded ``name@version`` says whether a GPU ran it.
GPU_NAME_PREFIX = "iblkit-gpu-"

log = logging.getLogger(__name__)

_pool_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None


@runtime_checkable
class BlockEncoder(Protocol):
    """A CPU block encoder; ``name`` and ``version`` go into cache recipes."""

    name: str
    version: str
    block_bytes: int

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode an (H, W, 4) uint8 image into row-major 4×4 blocks."""
        ...


def is_gpu_encoder(encoder_id: str) -> bool:
    """Whether an encoder ``name@version`` (a recipe's ``encoder``) is a GPU block encoder."""
    return encoder_id.startswith(GPU_NAME_PREFIX)


def pad_to_blocks(rgba_u8: np.ndarray) -> np.ndarray:
    """Return a C-contiguous copy padded to multiples of 4 by edge replication."""
    img = np.asarray(rgba_u8)
    if img.ndim != 3 or img.dtype != np.uint8:
        raise ValueError(f"expected (H, W, C) uint8, got {img.shape} {img.dtype}")
    h, w = img.shape[:2]
    ph, pw = -h % 4, -w % 4
    if ph or pw:
        img = np.pad(img, ((0, ph), (0, pw), (0, 0)), mode="edge")
    return np.ascontiguousarray(img)


def block_count(width: int, height: int) -> int:
    """Number of 4×4 blocks covering a width×height level."""
    return ((width + 3) // 4) * ((height + 3) // 4)


def _strip_pool() -> ThreadPoolExecutor:
    # One pool for the whole process: textures processed in parallel share the cores
    # instead of each starting cpu_count() threads of its own.
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(
                max_workers=os.cpu_count() or 1, thread_name_prefix="iblkit-blocks"
            )
        return _pool


def encode_in_strips(padded: np.ndarray, encode_strip: Callable[[np.ndarray], bytes]) -> bytes:
    """Run ``encode_strip`` over horizontal strips of a block-aligned image and join the blocks.

    Row-major block order makes the concatenation of strips identical to one whole-image call.
    The native encoders release the GIL, so strips run truly in parallel.
    """
    return b"".join(strips_in_pool(padded, encode_strip))


def strips_in_pool(
    padded: np.ndarray, encode_strip: Callable[[np.ndarray], bytes], *, tail: bool = False
) -> Iterator[bytes]:
    """``encode_strip`` of each horizontal strip (``STRIP_BLOCK_ROWS`` block rows), in
    order, as the strip threads finish them: the caller can work on the first strips
    while the threads encode the others."""
    rows = STRIP_BLOCK_ROWS * 4
    h = padded.shape[0]
    if h <= rows:
        return iter([encode_strip(padded)])
    if tail:
        edges = tail_strip_edges(h // 4, os.cpu_count() or 1)
        strips = [padded[4 * a : 4 * b] for a, b in itertools.pairwise(edges)]
    else:
        strips = [padded[y : y + rows] for y in range(0, h, rows)]
    return _strip_pool().map(encode_strip, strips)


def tail_strip_edges(block_rows: int, threads: int) -> list[int]:
    """Strip boundaries (in block rows): ``STRIP_BLOCK_ROWS`` rows each, but the last three
    rounds of ``threads`` strips are 1/2, 1/4 and 1/8 of that (at least 2 rows), so that
    work done on the strips as they arrive (the BC7 repair) overlaps the last encodes and
    little is left after the last one."""
    tail = [max(2, STRIP_BLOCK_ROWS >> k) for k in (1, 2, 3) for _ in range(threads)]
    while tail and sum(tail) > block_rows // 2:
        tail.pop(0)  # small images: keep the tail within half of the rows
    rest = block_rows - sum(tail)
    head = [STRIP_BLOCK_ROWS] * (rest // STRIP_BLOCK_ROWS) + [rest % STRIP_BLOCK_ROWS]
    sizes = [n for n in head + tail if n]
    return [0, *np.cumsum(sizes).tolist()]


def encode_in_process_strips(
    padded: np.ndarray, encode_strip: Callable[..., bytes], *args: object
) -> bytes:
    """Like :func:`encode_in_strips`, for encoders that hold the GIL: strips go to worker
    processes as bytes. ``encode_strip(pixels, width, height, *args)`` must be a picklable
    module-level function; the strips concatenate to the bytes of one whole-image call.
    """
    rows = STRIP_BLOCK_ROWS * 4
    h, w = padded.shape[:2]
    jobs = [(padded[y : y + rows].tobytes(), w, min(rows, h - y)) for y in range(0, h, rows)]
    try:
        pool = shared_pool()
        futures = [pool.submit(encode_strip, *job, *args) for job in jobs]
        return b"".join(f.result() for f in futures)
    except (WorkerError, OSError) as exc:
        # A killed worker or a sandbox without process creation: encode here, slower.
        log.warning("block encoder processes unavailable, encoding in-process (%s)", exc)
        discard_shared_pool()
        return b"".join(encode_strip(*job, *args) for job in jobs)
