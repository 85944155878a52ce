"""Small helpers for buffers and bind groups, so kernel modules read as the algorithm."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import wgpu

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

STORAGE = wgpu.BufferUsage.STORAGE
COPY_SRC = wgpu.BufferUsage.COPY_SRC
COPY_DST = wgpu.BufferUsage.COPY_DST
UNIFORM = wgpu.BufferUsage.UNIFORM


def buffer_from(ctx: GpuContext, data: np.ndarray | bytes, usage: int = STORAGE | COPY_DST) -> Any:
    """A GPU buffer holding ``data`` (padded to a multiple of 16 bytes)."""
    raw = data.tobytes() if isinstance(data, np.ndarray) else bytes(data)
    size = max(16, -(-len(raw) // 16) * 16)
    # mapped at creation and filled there: no staging copy through the queue
    return ctx.device.create_buffer_with_data(data=raw.ljust(size, b"\0"), usage=usage | COPY_DST)


def uniform_from(ctx: GpuContext, *values: float | int, dtype: str = "u4") -> Any:
    """A uniform buffer of scalars (one dtype), padded to 16 bytes."""
    arr = np.array(values, dtype=dtype)
    return buffer_from(ctx, arr, UNIFORM | COPY_DST)


def empty_buffer(ctx: GpuContext, size: int, usage: int = STORAGE | COPY_SRC) -> Any:
    return ctx.device.create_buffer(size=max(16, -(-size // 16) * 16), usage=usage)


def read_buffer(ctx: GpuContext, buf: Any, size: int | None = None, offset: int = 0) -> bytes:
    """Copy ``size`` bytes of a COPY_SRC buffer back to the host."""
    return bytes(ctx.queue.read_buffer(buf, offset, size))


def bind(ctx: GpuContext, pipeline: Any, entries: Mapping[int, Any], group: int = 0) -> Any:
    """A bind group for ``pipeline``'s auto layout by slot number; buffers are bound whole,
    ``(buffer, offset, size)`` as that range, views and samplers as given."""
    out = []
    for binding, res in sorted(entries.items()):
        if isinstance(res, wgpu.GPUBuffer):
            res = {"buffer": res, "offset": 0, "size": res.size}
        elif isinstance(res, tuple):
            buf, offset, size = res
            res = {"buffer": buf, "offset": offset, "size": size}
        out.append({"binding": binding, "resource": res})
    return ctx.device.create_bind_group(
        layout=pipeline.get_bind_group_layout(group), entries=out
    )


def wait_idle(ctx: GpuContext) -> None:
    """Block until all submitted work is done.

    A read-back of a tiny buffer waits for the queue; wgpu-py's on_submitted_work_done
    fails on some wgpu-native builds, so it is not used.
    """
    probe = getattr(ctx, "_idle_probe", None)
    if probe is None:
        probe = ctx.device.create_buffer(size=16, usage=COPY_SRC | COPY_DST)
        ctx._idle_probe = probe
    ctx.queue.read_buffer(probe, 0, 16)
