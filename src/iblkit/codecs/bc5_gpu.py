"""GPU BC5 and BC4 encoders: host side of ``shaders/bc5_encode.wgsl`` (BC5: channels R and
G; BC4: channel R, the same search on one channel).

Same input and output conventions as :mod:`iblkit.codecs.bc7_gpu`: (H, W, 4) uint8 levels,
row-major 16-byte (BC5) or 8-byte (BC4) blocks per level, every level of a call in one
dispatch over one flat block list (one thread per channel of a block, :data:`THREADS` a
workgroup).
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
from iblkit.gpu import kernels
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
THREADS = 256
#: Bytes a block: 8 per channel (BC4: 1 channel, BC5: 2).
BLOCK_BYTES = 16
BC4_BLOCK_BYTES = 8


def encode_bc5_levels(
    ctx: GpuContext, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None
) -> list[bytes]:
    """BC5 blocks (R, G) of each (H, W, 4) uint8 level: as few submissions as fit a storage
    binding (levels larger than one are cut into strips of block rows; same bytes)."""
    return _encode_levels(ctx, levels, timer, 2)


def encode_bc4_levels(
    ctx: GpuContext, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None
) -> list[bytes]:
    """BC4 blocks (R) of each (H, W, 4) uint8 level, as :func:`encode_bc5_levels`: each block
    is the R half of that level's BC5 block."""
    return _encode_levels(ctx, levels, timer, 1)


def _encode_levels(ctx: GpuContext, levels: Sequence[np.ndarray], timer: PassTimer | None,
                   channels: int) -> list[bytes]:
    return encode_in_batches(ctx, levels, lambda c, lv: _encode(c, lv, timer, channels))


def _encode(ctx: GpuContext, levels: Sequence[np.ndarray], timer: PassTimer | None,
            channels: int) -> list[bytes]:
    if not levels:
        return []
    enc = ctx.device.create_command_encoder()
    rec = record_bc5(ctx, enc, levels, timer=timer, channels=channels)
    (out,) = submit_recorded(ctx, enc, [rec], timer).wait()
    return out


def record_bc5(
    ctx: GpuContext, enc: Any, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None,
    threads: int = THREADS, channels: int = 2, f16: bool | None = None,
    fixed_loop: bool | None = None,
) -> Recorded:
    """Record the BC5 (``channels`` 2) or BC4 (1) dispatch of ``levels`` (one, for all of
    them) into ``enc`` (shared with other work of one submission); ``finish`` gives the
    blocks per level. ``threads``: block channels per workgroup, 16, 32, 64, 128 or 256
    (the kernel sorts a workgroup's channels by their work: more a workgroup, less waiting);
    ``f16``: the search in f16 (None: :func:`f16_search`); ``fixed_loop``: the kernel's
    ``FIXED_LOOP`` (None: :func:`cpu_driver`). None of them changes the bytes."""
    if threads not in (16, 32, 64, 128, 256):
        raise UsageError(f"bc5 threads {threads}", "use 16, 32, 64, 128 or 256")
    if channels not in (1, 2):
        raise UsageError(f"bc5 channels {channels}", "use 1 (BC4) or 2 (BC5)")
    flat = flat_blocks(ctx, levels)
    n, block_bytes = flat.blocks, 8 * channels
    out = ctx.device.create_buffer(size=max(16, n * block_bytes), usage=STORAGE | COPY_SRC)
    if f16 is None:
        f16 = f16_search(ctx)
    if fixed_loop is None:
        fixed_loop = cpu_driver(ctx)
    pipeline = _pipeline(ctx, f16, TPB=threads, CHANNELS=channels, FIXED_LOOP=int(fixed_loop))
    params = uniform(ctx, "bc5_encode", "params", PARAMS, blocks=n, levels=len(levels),
                     radius=RADIUS, pad0=0)
    group = bind(ctx, pipeline, "bc5_encode", params=params, src=flat.texels, levels=flat.table,
                 out=out)
    record_pass(enc, pipeline, group, split_workgroups(-(-channels * n // threads)),
                timer=timer, name="bc5" if channels == 2 else "bc4")
    return Recorded([(out, max(16, n * block_bytes))],
                    lambda raw: flat.split(raw[0], block_bytes))


def f16_search(ctx: GpuContext) -> bool:
    """Whether the search runs in f16 by default: on a GPU with shader-f16 (NVIDIA runs two
    f16 lanes an instruction), not on a CPU driver (lavapipe emulates f16: 80x slower)."""
    return ctx.has("shader-f16") and not cpu_driver(ctx)


def cpu_driver(ctx: GpuContext) -> bool:
    """Whether the device is a CPU driver (lavapipe): there the kernel's palette loop keeps
    a fixed count, which it unrolls (``FIXED_LOOP``)."""
    return ctx.info.adapter_type == "CPU"


def _pipeline(ctx: GpuContext, f16: bool, **constants: float) -> Any:
    """The kernel's pipeline with its search in f32, or in f16 (the same text with
    ``enable f16;`` and the search type alias ``SS`` set to f16)."""
    if not f16:
        return ctx.pipeline("bc5_encode", **constants)
    if not ctx.has("shader-f16"):
        raise UsageError("bc5 f16 search", "this device has no shader-f16; use f16=False")
    code = kernels.shader_source("bc5_encode")  # (tests swap the module's function)
    if "alias SS = f32;" not in code:
        raise RuntimeError("bc5_encode.wgsl: no `alias SS = f32;` to switch to f16")
    return ctx.pipeline("bc5_encode", code="enable f16;\n" + code.replace(
        "alias SS = f32;", "alias SS = f16;"), **constants)


def bc5_kernel(channels: int = 2) -> Kernel:
    """The BC5 (or, ``channels`` 1, BC4) kernel as :class:`~iblkit.codecs.gpu_batch.GpuBatcher`
    takes it."""
    from iblkit.codecs.gpu_batch import Kernel

    def record(ctx: GpuContext, enc: Any, levels: Sequence[np.ndarray],
               timer: PassTimer | None) -> Recorded:
        return record_bc5(ctx, enc, levels, timer=timer, channels=channels)

    return Kernel(("bc5" if channels == 2 else "bc4", RADIUS, KERNEL_VERSION), record)


class _ChannelSearchEncoder(GpuEncoderBase):
    """The :class:`~iblkit.codecs.encoder.BlockEncoder` face of the kernel for ``channels``
    channels a block (BC5: 2, BC4: 1)."""

    channels = 2
    version = str(KERNEL_VERSION)

    def __init__(self, ctx: GpuContext | None = None, batcher: Any = None) -> None:
        self._ctx = ctx
        self.batcher = batcher  # a codecs.gpu_batch.GpuBatcher: share its submissions

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode the channels (R, G or R) of (H, W, 4) uint8; edge blocks replicate edge
        texels."""
        return self.encode_levels([np.asarray(rgba_u8)])[0]

    def encode_levels(self, levels: Sequence[np.ndarray]) -> list[bytes]:
        """Encode a whole mip chain in one submission (or in the batcher's, shared)."""
        if self.batcher is not None:
            return self.batcher.encode(bc5_kernel(self.channels), levels)
        return _encode_levels(self.ctx, levels, None, self.channels)


class GpuBc5Encoder(_ChannelSearchEncoder):
    """BC5 (channels R and G) on the GPU."""

    block_bytes = BLOCK_BYTES
    name = f"{GPU_NAME_PREFIX}bc5-r{RADIUS}"


class GpuBc4Encoder(_ChannelSearchEncoder):
    """BC4 (channel R) on the GPU: the BC5 kernel's channel search on one channel."""

    channels = 1
    block_bytes = BC4_BLOCK_BYTES
    name = f"{GPU_NAME_PREFIX}bc4-r{RADIUS}"
