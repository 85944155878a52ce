"""GPU BC7 encoder: host side of ``shaders/bc7_encode.wgsl``.

Input levels are (H, W, 4) uint8 RGBA arrays (the same the CPU encoders take); each goes to
the GPU as packed RGBA8 in one buffer, every level is one dispatch, and all levels of all
textures given to :func:`encode_bc7_levels` share one submission. Output per level:
⌈W/4⌉·⌈H/4⌉ 16-byte blocks, row-major (a KTX2 level). Search and settings: docs/textures.md.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np

from iblkit.codecs.bc7_tables import table_words
from iblkit.codecs.encoder import block_count
from iblkit.codecs.gpu_levels import aligned, byte_range, layout_levels, pack_texels, whole
from iblkit.errors import UsageError
from iblkit.gpu.kernels import PassTimer, begin, record_pass, submit_if_owned
from iblkit.gpu.resources import COPY_SRC, STORAGE, buffer_from, read_buffer, uniform_from

#: Search effort per quality setting (the kernel's Params; see its header).
GPU_QUALITY: dict[str, dict[str, int]] = {
    "fast": {"parts2": 2, "parts3": 1, "iters": 1, "rotations": 1, "refine": 0},
    "default": {"parts2": 6, "parts3": 3, "iters": 2, "rotations": 4, "refine": 1},
    "best": {"parts2": 16, "parts3": 8, "iters": 3, "rotations": 4, "refine": 3},
}
#: Mode groups, one pass each, in this order (mode 6 first: a cheap, good bound that prunes
#: the partitioned searches). See the kernel's note on ``errs``.
PASSES = (0x70, 0x8A, 0x05)
#: Bump when the kernel changes the bytes it writes.
KERNEL_VERSION = 1
BLOCK_BYTES = 16
_tables: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def _table_buffer(ctx: Any) -> Any:
    buf = _tables.get(ctx)
    if buf is None:
        buf = buffer_from(ctx, table_words())
        _tables[ctx] = buf
    return buf


def encode_bc7_levels(
    ctx: Any,
    levels: Sequence[np.ndarray],
    *,
    quality: str = "default",
    timer: PassTimer | None = None,
) -> list[bytes]:
    """BC7 blocks of each (H, W, 4) uint8 level, all levels in one submission."""
    return encode_bc7_detailed(ctx, levels, quality=quality, timer=timer)[0]


def encode_bc7_detailed(
    ctx: Any,
    levels: Sequence[np.ndarray],
    *,
    quality: str = "default",
    timer: PassTimer | None = None,
    passes: Sequence[int] = PASSES,
    group_side: int = 8,
) -> tuple[list[bytes], list[np.ndarray]]:
    """:func:`encode_bc7_levels` plus the kernel's squared RGBA error of every block (float32
    per level, row-major); ``passes`` (mode masks) and ``group_side`` (blocks per workgroup
    side) are for tests, which check that neither changes the bytes it should not."""
    if quality not in GPU_QUALITY:
        raise UsageError(f"quality {quality!r}", f"use one of {', '.join(GPU_QUALITY)}")
    if not levels:
        return [], []
    pipeline = ctx.pipeline("bc7_encode", WG=group_side)
    q = GPU_QUALITY[quality]
    tables = _table_buffer(ctx)
    layout = layout_levels(ctx, levels, BLOCK_BYTES)
    src = buffer_from(ctx, pack_texels(levels, layout))
    dst = ctx.device.create_buffer(size=max(16, layout.block_bytes), usage=STORAGE | COPY_SRC)
    err_offsets = [0]
    for lv in levels:
        err_offsets.append(err_offsets[-1] + aligned(block_count(lv.shape[1], lv.shape[0]) * 4))
    errs = ctx.device.create_buffer(size=max(16, err_offsets[-1]), usage=STORAGE | COPY_SRC)
    enc, owned = begin(ctx, None)
    offsets = zip(layout.texel_offsets, layout.block_offsets, err_offsets, strict=False)
    for lv, (ioff, ooff, eoff) in zip(levels, offsets, strict=False):
        h, w = lv.shape[:2]
        bw, bh = (w + 3) // 4, (h + 3) // 4
        for i, modes in enumerate(passes):
            params = uniform_from(ctx, bw, bh, w, h, q["parts2"], q["parts3"], q["iters"],
                                  q["rotations"], q["refine"], modes, int(i == 0), 0)
            group = ctx.device.create_bind_group(
                layout=pipeline.get_bind_group_layout(0),
                entries=[
                    whole(params, 0),
                    byte_range(src, 1, ioff, w * h * 4),
                    whole(tables, 2),
                    byte_range(dst, 3, ooff, bw * bh * BLOCK_BYTES),
                    byte_range(errs, 4, eoff, bw * bh * 4),
                ],
            )
            dims = (-(-bw // group_side), -(-bh // group_side), 1)
            record_pass(enc, pipeline, group, dims, timer=timer, name="bc7")
    submit_if_owned(ctx, enc, owned, timer)
    raw = read_buffer(ctx, dst, max(16, layout.block_bytes))
    err_raw = np.frombuffer(read_buffer(ctx, errs, max(16, err_offsets[-1])), np.float32)
    blocks, errors = [], []
    for lv, off, eoff in zip(levels, layout.block_offsets, err_offsets, strict=False):
        n = block_count(lv.shape[1], lv.shape[0])
        blocks.append(raw[off : off + n * BLOCK_BYTES])
        errors.append(err_raw[eoff // 4 : eoff // 4 + n].copy())
    return blocks, errors


class GpuBc7Encoder:
    """The :class:`~iblkit.codecs.encoder.BlockEncoder` face of the GPU kernel."""

    block_bytes = BLOCK_BYTES

    def __init__(self, quality: str = "default", ctx: Any = None) -> None:
        if quality not in GPU_QUALITY:
            raise UsageError(f"quality {quality!r}", f"use one of {', '.join(GPU_QUALITY)}")
        self.quality = quality
        self.name = f"iblkit-gpu-bc7-{quality}"
        self.version = str(KERNEL_VERSION)
        self._ctx = ctx

    @property
    def ctx(self) -> Any:
        if self._ctx is None:
            from iblkit.gpu import get_context

            self._ctx = get_context()
        return self._ctx

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode (H, W, 4) uint8 RGBA; edge blocks replicate edge texels."""
        return encode_bc7_levels(self.ctx, [np.asarray(rgba_u8)], quality=self.quality)[0]

    def encode_levels(self, levels: Sequence[np.ndarray]) -> list[bytes]:
        """Encode a whole mip chain in one submission."""
        return encode_bc7_levels(self.ctx, levels, quality=self.quality)
