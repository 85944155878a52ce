"""GPU BC5 encoder: host side of ``shaders/bc5_encode.wgsl`` (channels R and G).

Same input and output conventions as :mod:`iblkit.codecs.bc7_gpu`: (H, W, 4) uint8 levels,
row-major 16-byte blocks per level, every level of a call in one submission.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from iblkit.codecs.encoder import GPU_NAME_PREFIX
from iblkit.codecs.gpu_levels import (
    GpuEncoderBase,
    Recorded,
    byte_range,
    encode_in_batches,
    layout_levels,
    split_levels,
    submit_recorded,
    upload_texels,
    whole,
)
from iblkit.gpu.kernels import PassTimer, record_pass
from iblkit.gpu.resources import COPY_SRC, STORAGE, uniform_from

#: Endpoint search radius around each channel's min and max (both BC4 modes).
RADIUS = 4
#: Bump when the kernel changes the bytes it writes.
KERNEL_VERSION = 1
BLOCK_BYTES = 16
_WORKGROUP = 8


def encode_bc5_levels(
    ctx: Any, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None
) -> list[bytes]:
    """BC5 blocks (R, G) of each (H, W, 4) uint8 level: as few submissions as fit a storage
    binding (levels larger than one are cut into strips of block rows; same bytes)."""
    return encode_in_batches(ctx, levels, lambda c, lv: _encode(c, lv, timer))


def _encode(ctx: Any, levels: Sequence[np.ndarray], timer: PassTimer | None) -> list[bytes]:
    if not levels:
        return []
    enc = ctx.device.create_command_encoder()
    (out,) = submit_recorded(ctx, enc, [record_bc5(ctx, enc, levels, timer=timer)], timer).wait()
    return out


def record_bc5(
    ctx: Any, enc: Any, levels: Sequence[np.ndarray], *, timer: PassTimer | None = None
) -> Recorded:
    """Record the BC5 pass of each level into ``enc`` (shared with other work of one
    submission); ``finish`` gives the blocks per level."""
    pipeline = ctx.pipeline("bc5_encode")
    layout = layout_levels(ctx, levels, BLOCK_BYTES)
    src = upload_texels(ctx, levels, layout)
    dst = ctx.device.create_buffer(size=max(16, layout.block_bytes), usage=STORAGE | COPY_SRC)
    for lv, ioff, ooff in zip(levels, layout.texel_offsets, layout.block_offsets, strict=True):
        h, w = lv.shape[:2]
        bw, bh = (w + 3) // 4, (h + 3) // 4
        params = uniform_from(ctx, bw, bh, w, h, RADIUS, 0, 0, 0)
        group = ctx.device.create_bind_group(
            layout=pipeline.get_bind_group_layout(0),
            entries=[whole(params, 0), byte_range(src, 1, ioff, w * h * 4),
                     byte_range(dst, 2, ooff, bw * bh * BLOCK_BYTES)],
        )
        dims = (-(-bw // _WORKGROUP), -(-bh // _WORKGROUP), 1)
        record_pass(enc, pipeline, group, dims, timer=timer, name="bc5")
    return Recorded([(dst, max(16, layout.block_bytes))],
                    lambda raw: split_levels(raw[0], levels, layout.block_offsets, BLOCK_BYTES))


class GpuBc5Encoder(GpuEncoderBase):
    """The :class:`~iblkit.codecs.encoder.BlockEncoder` face of the GPU BC5 kernel."""

    block_bytes = BLOCK_BYTES
    name = f"{GPU_NAME_PREFIX}bc5-r{RADIUS}"
    version = str(KERNEL_VERSION)

    def __init__(self, ctx: Any = None, batcher: Any = None) -> None:
        self._ctx = ctx
        self.batcher = batcher  # a codecs.gpu_batch.GpuBatcher: share its submissions

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode channels R and G of (H, W, 4) uint8; edge blocks replicate edge texels."""
        return encode_bc5_levels(self.ctx, [np.asarray(rgba_u8)])[0]

    def encode_levels(self, levels: Sequence[np.ndarray]) -> list[bytes]:
        """Encode a whole mip chain in one submission (or in the batcher's, shared)."""
        if self.batcher is not None:
            from iblkit.codecs.gpu_batch import Kernel

            kernel = Kernel(("bc5", RADIUS, KERNEL_VERSION),
                            lambda ctx, enc, lv, timer: record_bc5(ctx, enc, lv, timer=timer))
            return self.batcher.encode(kernel, levels)
        return encode_bc5_levels(self.ctx, levels)
