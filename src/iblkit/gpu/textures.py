"""Creating, uploading and reading back cube and 2-D textures."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import wgpu

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

CUBE_USAGE = (
    wgpu.TextureUsage.TEXTURE_BINDING
    | wgpu.TextureUsage.STORAGE_BINDING
    | wgpu.TextureUsage.COPY_SRC
    | wgpu.TextureUsage.COPY_DST
)

_BYTES_PER_TEXEL = {"rgba16float": 8, "rgba32float": 16, "rg16unorm": 4, "rgba8unorm": 4,
                    "rgba8unorm-srgb": 4, "rg11b10ufloat": 4, "r32float": 4, "rg32float": 8}
_NUMPY = {"rgba16float": (np.float16, 4), "rgba32float": (np.float32, 4),
          "rg16unorm": (np.uint16, 2), "rgba8unorm": (np.uint8, 4),
          "rgba8unorm-srgb": (np.uint8, 4), "rg11b10ufloat": (np.uint32, 1),
          "r32float": (np.float32, 1), "rg32float": (np.float32, 2)}


def mip_count(size: int) -> int:
    """Full chain length for a square of ``size``: floor(log2(size)) + 1."""
    return max(1, int(size).bit_length())


def create_cube(
    ctx: GpuContext, size: int, mips: int = 1, fmt: str = "rgba16float", usage: int = CUBE_USAGE,
    label: str = "cube",
) -> Any:
    """A 6-layer 2-D array texture usable as a cube view and as per-mip storage views."""
    return ctx.device.create_texture(
        label=label, size=(size, size, 6), mip_level_count=mips, dimension="2d",
        format=fmt, usage=usage,
    )


def create_2d(ctx: GpuContext, width: int, height: int, fmt: str, usage: int = CUBE_USAGE,
              mips: int = 1, label: str = "texture", layers: int = 1) -> Any:
    """A 2-D texture (an array of ``layers`` when more than one)."""
    return ctx.device.create_texture(
        label=label, size=(width, height, layers), mip_level_count=mips, dimension="2d",
        format=fmt, usage=usage,
    )


#: What an uploaded input texture is used for: sampled or loaded by kernels, written once.
INPUT_USAGE = wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST


def upload(ctx: GpuContext, data: np.ndarray, fmt: str, *, usage: int = INPUT_USAGE,
           label: str = "texture") -> Any:
    """A one-mip 2-D (array) texture holding (layers, h, w, channels) data of ``fmt``'s type."""
    layers, h, w = np.shape(data)[:3]
    tex = create_2d(ctx, w, h, fmt, usage=usage, label=label, layers=layers)
    write_level(ctx, tex, data)
    return tex


def cube_view(tex: Any, base_mip: int = 0, mips: int | None = None) -> Any:
    """A sampled ``cube`` view of a 6-layer texture."""
    count = mips if mips is not None else tex.mip_level_count - base_mip
    return tex.create_view(dimension="cube", base_mip_level=base_mip, mip_level_count=count)


def storage_view(tex: Any, mip: int) -> Any:
    """A ``2d-array`` view of one mip of a 6-layer texture, for storage writes."""
    return tex.create_view(dimension="2d-array", base_mip_level=mip, mip_level_count=1,
                           base_array_layer=0, array_layer_count=tex.depth_or_array_layers)


def _layout(tex: Any, mip: int) -> tuple[int, int, int, int]:
    w = max(1, tex.width >> mip)
    h = max(1, tex.height >> mip)
    bpt = _BYTES_PER_TEXEL[tex.format]
    return w, h, tex.depth_or_array_layers, bpt


def read_level(ctx: GpuContext, tex: Any, mip: int = 0) -> np.ndarray:
    """Read one mip of a texture back as (layers, h, w, channels) in its own numeric type."""
    w, h, layers, bpt = _layout(tex, mip)
    raw = ctx.queue.read_texture(
        {"texture": tex, "mip_level": mip, "origin": (0, 0, 0)},
        {"offset": 0, "bytes_per_row": w * bpt, "rows_per_image": h},
        (w, h, layers),
    )
    dtype, ch = _NUMPY[tex.format]
    out = np.frombuffer(raw, dtype=dtype).reshape(layers, h, w, ch)
    # wgpu returns the texels in a fresh bytearray of their own: already a writable array
    return out if out.flags.writeable else out.copy()


def write_level(ctx: GpuContext, tex: Any, data: np.ndarray, mip: int = 0) -> None:
    """Upload (layers, h, w, channels) data of the texture's numeric type into one mip."""
    w, h, layers, bpt = _layout(tex, mip)
    arr = np.ascontiguousarray(data)
    if arr.nbytes != w * h * layers * bpt:
        raise ValueError(f"expected {w}x{h}x{layers} texels of {bpt} bytes, got {arr.nbytes} bytes")
    ctx.queue.write_texture(
        {"texture": tex, "mip_level": mip, "origin": (0, 0, 0)},
        arr, {"offset": 0, "bytes_per_row": w * bpt, "rows_per_image": h}, (w, h, layers),
    )
