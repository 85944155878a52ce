"""GPU BC5 encoder: host side of ``shaders/bc5_encode.wgsl`` (channels R and G).

Same input and output conventions as :mod:`iblkit.codecs.bc7_gpu`: (H, W, 4) uint8 levels,
row-major 16-byte blocks per level, every level of a call in one dispatch over one flat block
list (one thread per channel of a block, :data:`THREADS` a workgroup).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.codecs.encoder import GPU_NAME_PREFIX
from iblkit.codecs.gpu_levels import (
    GpuEncoderBase,
    Recorded,
    encode_in_batches,
    flat_blocks,
    submit_recorded,
)
from iblkit.errors import UsageError
from iblkit.gpu.bindings import bind, uniform
from iblkit.gpu.kernels import PassTimer, record_pass, split_workgroups
from iblkit.gpu.resources import COPY_SRC, STORAGE

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import Kernel
    from iblkit.gpu.device import GpuContext

#: Endpoint search radius around each channel's min and max (both BC4 modes).
RADIUS = 4
#: The kernel's uniform (``struct Params`` in bc5_encode.wgsl; tests compare).
PARAMS = np.dtype([(n, "<u4") for n in ("blocks", "levels", "radius", "pad0")])
#: Bump when the kernel changes the bytes it writes (version 2 changed the work's layout,
#: one thread per block channel, not the bytes; the version stays).
KERNEL_VERSION = 1
#: Threads (block channels) per workgroup.
THREADS = 64
BLOCK_BYTES = 16


def encode_bc5_levels(
    ctx: GpuContext, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None
) -> list[bytes]:
    """BC5 blocks (R, G) of each (H, W, 4) uint8 level: as few submissions as fit a storage
    binding (levels larger than one are cut into strips of block rows; same bytes)."""
    return encode_in_batches(ctx, levels, lambda c, lv: _encode(c, lv, timer))


def _encode(ctx: GpuContext, levels: Sequence[np.ndarray],
            timer: PassTimer | None) -> list[bytes]:
    if not levels:
        return []
    enc = ctx.device.create_command_encoder()
    (out,) = submit_recorded(ctx, enc, [record_bc5(ctx, enc, levels, timer=timer)], timer).wait()
    return out


def record_bc5(
    ctx: GpuContext, enc: Any, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None,
    threads: int = THREADS,
) -> Recorded:
    """Record the BC5 dispatch of ``levels`` (one, for all of them) into ``enc`` (shared with
    other work of one submission); ``finish`` gives the blocks per level. ``threads``: block
    channels per workgroup, 16, 32, 64 or 128 (the bytes do not depend on it)."""
    if threads not in (16, 32, 64, 128):
        raise UsageError(f"bc5 threads {threads}", "use 16, 32, 64 or 128")
    flat = flat_blocks(ctx, levels)
    n = flat.blocks
    out = ctx.device.create_buffer(size=max(16, n * BLOCK_BYTES), usage=STORAGE | COPY_SRC)
    pipeline = ctx.pipeline("bc5_encode", TPB=threads)
    params = uniform(ctx, "bc5_encode", "params", PARAMS, blocks=n, levels=len(levels),
                     radius=RADIUS, pad0=0)
    group = bind(ctx, pipeline, "bc5_encode", params=params, src=flat.texels, levels=flat.table,
                 out=out)
    record_pass(enc, pipeline, group, split_workgroups(-(-2 * n // threads)), timer=timer,
                name="bc5")
    return Recorded([(out, max(16, n * BLOCK_BYTES))],
                    lambda raw: flat.split(raw[0], BLOCK_BYTES))


def bc5_kernel() -> Kernel:
    """The BC5 kernel as :class:`~iblkit.codecs.gpu_batch.GpuBatcher` takes it."""
    from iblkit.codecs.gpu_batch import Kernel

    def record(ctx: GpuContext, enc: Any, levels: Sequence[np.ndarray],
               timer: PassTimer | None) -> Recorded:
        return record_bc5(ctx, enc, levels, timer=timer)

    return Kernel(("bc5", RADIUS, KERNEL_VERSION), record)


class GpuBc5Encoder(GpuEncoderBase):
    """The :class:`~iblkit.codecs.encoder.BlockEncoder` face of the GPU BC5 kernel."""

    block_bytes = BLOCK_BYTES
    name = f"{GPU_NAME_PREFIX}bc5-r{RADIUS}"
    version = str(KERNEL_VERSION)

    def __init__(self, ctx: GpuContext | None = None, batcher: Any = None) -> None:
        self._ctx = ctx
        self.batcher = batcher  # a codecs.gpu_batch.GpuBatcher: share its submissions

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode channels R and G of (H, W, 4) uint8; edge blocks replicate edge texels."""
        return encode_bc5_levels(self.ctx, [np.asarray(rgba_u8)])[0]

    def encode_levels(self, levels: Sequence[np.ndarray]) -> list[bytes]:
        """Encode a whole mip chain in one submission (or in the batcher's, shared)."""
        if self.batcher is not None:
            return self.batcher.encode(bc5_kernel(), levels)
        return encode_bc5_levels(self.ctx, levels)
