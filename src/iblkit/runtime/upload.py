"""Uploading KTX2 products as sampled GPU textures, in their stored format where possible.

A stored format the device cannot sample is decoded on the CPU (iblkit.ibl.decode) and
uploaded in a sampleable float format instead; :class:`Uploaded` records both formats and the
reason, so callers can report every conversion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import wgpu

from iblkit.errors import FormatError
from iblkit.formats import VkFormat, format_info
from iblkit.io.ktx2 import Ktx2Texture

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

USAGE = wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST


@dataclass
class Uploaded:
    """One product on the GPU: the texture, its sampled view and what was uploaded."""

    texture: Any
    view: Any
    stored_format: str  # the KTX2 format name, e.g. "BC6H_UFLOAT"
    gpu_format: str  # the wgpu texture format
    width: int
    height: int
    levels: int
    conversion: str | None  # why the data was decoded instead of uploaded as stored


def choose_format(ctx: GpuContext, vk: int) -> tuple[str, str | None]:
    """(wgpu format, reason for decoding or None) for sampling a stored ``vk`` format."""
    info = format_info(vk)
    if vk in (VkFormat.BC6H_UFLOAT_BLOCK, VkFormat.BC6H_SFLOAT_BLOCK):
        if ctx.has("texture-compression-bc"):
            return info.wgpu_format, None
        return "rgba16float", "device lacks texture-compression-bc"
    if vk == VkFormat.R16G16_UNORM:
        if ctx.has("texture-format16bit-norm"):
            return info.wgpu_format, None
        # rg32float keeps every 16-bit code exactly; it filters only with float32-filterable
        fmt = "rg32float" if ctx.has("float32-filterable") else "rg16float"
        return fmt, "device lacks texture-format16bit-norm"
    if vk == VkFormat.R32G32B32A32_SFLOAT and not ctx.has("float32-filterable"):
        return "rgba16float", "device lacks float32-filterable"
    if vk in (VkFormat.R16G16B16A16_SFLOAT, VkFormat.B10G11R11_UFLOAT_PACK32,
              VkFormat.R32G32B32A32_SFLOAT, VkFormat.R16_SFLOAT):
        return info.wgpu_format, None
    raise FormatError(info.name, "not an IBL product format")


def upload_ktx2(ctx: GpuContext, tex: Ktx2Texture, *, cube: bool, label: str) -> Uploaded:
    """Create a texture for ``tex`` (6 layers when ``cube``) and upload every level."""
    want_faces = 6 if cube else 1
    if tex.face_count != want_faces:
        raise FormatError(label, f"expected {want_faces} face(s), file has {tex.face_count}")
    if cube and tex.width != tex.height:
        raise FormatError(label, f"cube faces must be square, got {tex.width}x{tex.height}")
    fmt, reason = choose_format(ctx, tex.vk_format)
    info = format_info(tex.vk_format)
    gpu = ctx.device.create_texture(
        label=label, size=(tex.width, tex.height, want_faces), dimension="2d", format=fmt,
        mip_level_count=tex.level_count, usage=USAGE,
    )
    for level in range(tex.level_count):
        if reason is None:
            _write_stored(ctx, gpu, tex, level, info)
        else:
            _write_decoded(ctx, gpu, tex, level, fmt)
    view = gpu.create_view(dimension="cube" if cube else "2d")
    return Uploaded(gpu, view, info.name, fmt, tex.width, tex.height, tex.level_count, reason)


def _write_stored(ctx: GpuContext, gpu: Any, tex: Ktx2Texture, level: int, info: Any) -> None:
    w, h = tex.level_extent(level)
    bw, bh = -(-w // info.block_width), -(-h // info.block_height)
    data = tex.levels[level]
    row = bw * info.block_bytes
    if len(data) != row * bh * tex.face_count:
        raise FormatError(info.name, f"level {level} holds {len(data)} bytes, "
                          f"expected {row * bh * tex.face_count}")
    # compressed copies cover whole blocks: the physical size of a small mip
    ctx.queue.write_texture(
        {"texture": gpu, "mip_level": level, "origin": (0, 0, 0)}, data,
        {"offset": 0, "bytes_per_row": row, "rows_per_image": bh},
        (bw * info.block_width, bh * info.block_height, tex.face_count),
    )


def _write_decoded(ctx: GpuContext, gpu: Any, tex: Ktx2Texture, level: int, fmt: str) -> None:
    from iblkit.ibl.decode import decode_level

    px = decode_level(tex, level).astype(np.float32)
    faces, h, w, ch = px.shape
    if fmt == "rgba16float":
        out = np.ones((faces, h, w, 4), np.float32)
        out[..., :ch] = px
        arr, bpt = out.astype(np.float16), 8
    elif fmt == "rg32float":
        arr, bpt = np.ascontiguousarray(px[..., :2]), 8
    else:  # rg16float
        arr, bpt = px[..., :2].astype(np.float16), 4
    ctx.queue.write_texture(
        {"texture": gpu, "mip_level": level, "origin": (0, 0, 0)}, np.ascontiguousarray(arr),
        {"offset": 0, "bytes_per_row": w * bpt, "rows_per_image": h}, (w, h, faces),
    )


def constant_texture(ctx: GpuContext, value: tuple[float, ...], *, cube: bool,
                     label: str) -> Uploaded:
    """A 1×1 rgba16float texture (6 faces when ``cube``) holding ``value`` (RGBA)."""
    faces = 6 if cube else 1
    gpu = ctx.device.create_texture(label=label, size=(1, 1, faces), dimension="2d",
                                    format="rgba16float", mip_level_count=1, usage=USAGE)
    arr = np.tile(np.asarray(value, np.float16), (faces, 1, 1, 1))
    ctx.queue.write_texture({"texture": gpu, "mip_level": 0, "origin": (0, 0, 0)}, arr,
                            {"offset": 0, "bytes_per_row": 8, "rows_per_image": 1}, (1, 1, faces))
    view = gpu.create_view(dimension="cube" if cube else "2d")
    return Uploaded(gpu, view, "R16G16B16A16_SFLOAT", "rgba16float", 1, 1, 1, None)
