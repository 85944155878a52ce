"""Shared host side of the GPU block encoders: levels packed into one buffer, bind ranges.

Each level of (H, W, 4) uint8 texels starts at a 256-byte-aligned offset of one input buffer
(WebGPU's default min storage buffer offset alignment), and its blocks at an aligned offset of
one output buffer, so every level binds as its own range and all share one submission.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from iblkit.codecs.encoder import block_count
from iblkit.errors import GpuError, UsageError

ALIGN = 256


def aligned(n: int) -> int:
    return -(-n // ALIGN) * ALIGN


@dataclass
class LevelLayout:
    """Byte offsets of each level's texels (input) and blocks (output), and the totals."""

    texel_offsets: list[int]
    block_offsets: list[int]
    texel_bytes: int
    block_bytes: int


def layout_levels(ctx: Any, levels: Sequence[np.ndarray], block_bytes: int) -> LevelLayout:
    """Check the levels and place them; a level too big for one storage binding is an error."""
    t_off, b_off, t_total, b_total = [], [], 0, 0
    for lv in levels:
        if lv.ndim != 3 or lv.shape[2] != 4 or lv.dtype != np.uint8:
            raise UsageError("gpu block level",
                             f"expected (H, W, 4) uint8, got {lv.shape} {lv.dtype}")
        h, w = lv.shape[:2]
        if h * w * 4 > ctx.max_storage_binding:
            raise GpuError(ctx.info.label, f"a {w}x{h} level does not fit a storage binding")
        t_off.append(t_total)
        b_off.append(b_total)
        t_total += aligned(h * w * 4)
        b_total += aligned(block_count(w, h) * block_bytes)
    return LevelLayout(t_off, b_off, t_total, b_total)


def pack_texels(levels: Sequence[np.ndarray], layout: LevelLayout) -> np.ndarray:
    """The input buffer's bytes: each level's RGBA8 texels row-major at its offset."""
    packed = np.zeros(max(16, layout.texel_bytes), np.uint8)
    for lv, off in zip(levels, layout.texel_offsets, strict=True):
        packed[off : off + lv.size] = np.ascontiguousarray(lv).reshape(-1)
    return packed


def whole(buf: Any, binding: int) -> dict[str, Any]:
    """A bind group entry for all of ``buf``."""
    return {"binding": binding, "resource": {"buffer": buf, "offset": 0, "size": buf.size}}


def byte_range(buf: Any, binding: int, offset: int, size: int) -> dict[str, Any]:
    """A bind group entry for ``size`` bytes (rounded up to 16) of ``buf`` from ``offset``."""
    return {"binding": binding,
            "resource": {"buffer": buf, "offset": offset, "size": -(-size // 16) * 16}}
