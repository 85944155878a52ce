"""RMSLE of BC6H levels against their GPU-resident source, decoded by the driver itself.

Decoding a 2048² × 6 skybox in numpy takes seconds; uploading the blocks as a BC6H texture
and letting the driver's decoder feed a reduction kernel takes milliseconds, and is a decoder
independent of ours. Without ``texture-compression-bc`` the numpy decoder is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.gpu.bindings import bind, uniform
from iblkit.gpu.kernels import record_pass
from iblkit.gpu.resources import STORAGE, empty_buffer, read_buffer

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

#: The kernels this stage dispatches (recipe digests and warm-up lists come from these).
SHADERS = ("bc6h_rmsle",)
#: ``Params`` of shaders/bc6h_rmsle.wgsl.
PARAMS = np.dtype([("width", "<u4"), ("height", "<u4"), ("groups_x", "<u4"),
                   ("groups_y", "<u4")])

BLOCK_BYTES = 16


def bc6h_rmsle(ctx: GpuContext, source: Any, levels: list[bytes], mips: list[int]) -> float:
    """RMSLE over all texels and RGB of ``levels`` (BC6H bytes of ``source``'s ``mips``)."""
    layers = source.depth_or_array_layers
    base_w, base_h = max(1, source.width >> mips[0]), max(1, source.height >> mips[0])
    # BC textures need a base size in whole blocks
    if not ctx.has("texture-compression-bc") or base_w % 4 or base_h % 4:
        return _rmsle_numpy(ctx, source, levels, mips)
    import wgpu

    blocks = ctx.device.create_texture(
        size=(base_w, base_h, layers), mip_level_count=len(levels), format="bc6h-rgb-ufloat",
        usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST,
    )
    pipe = ctx.pipeline("bc6h_rmsle")
    command_encoder = ctx.device.create_command_encoder(label="bc6h rmsle")
    outputs = []
    for i, (mip, blob) in enumerate(zip(mips, levels, strict=True)):
        w, h = max(1, source.width >> mip), max(1, source.height >> mip)
        bw, bh = -(-w // 4), -(-h // 4)
        ctx.queue.write_texture(
            {"texture": blocks, "mip_level": i, "origin": (0, 0, 0)}, blob,
            {"offset": 0, "bytes_per_row": bw * BLOCK_BYTES, "rows_per_image": bh},
            (4 * bw, 4 * bh, layers),
        )
        gx, gy = -(-w // 8), -(-h // 8)
        partial = empty_buffer(ctx, gx * gy * layers * 4, STORAGE | wgpu.BufferUsage.COPY_SRC)
        group = bind(
            ctx, pipe, "bc6h_rmsle",
            params=uniform(ctx, "bc6h_rmsle", "params", PARAMS, width=w, height=h,
                           groups_x=gx, groups_y=gy),
            source=source.create_view(dimension="2d-array", base_mip_level=mip,
                                      mip_level_count=1),
            decoded=blocks.create_view(dimension="2d-array", base_mip_level=i,
                                       mip_level_count=1),
            partial=partial)
        record_pass(command_encoder, pipe, group, (gx, gy, layers))
        outputs.append((partial, gx * gy * layers, w * h * layers))
    ctx.queue.submit([command_encoder.finish()])
    total, count = 0.0, 0
    for buf, n, texels in outputs:
        sums = np.frombuffer(read_buffer(ctx, buf, 4 * n), np.float32)
        total += float(sums.sum(dtype=np.float64))
        count += 3 * texels
    return float(np.sqrt(total / max(count, 1)))


def _rmsle_numpy(ctx: GpuContext, source: Any, levels: list[bytes], mips: list[int]) -> float:
    from iblkit.codecs.bc6h_decode import decode_bc6h
    from iblkit.gpu.textures import read_level

    num, count = 0.0, 0
    for mip, blob in zip(mips, levels, strict=True):
        ref = read_level(ctx, source, mip)
        layers, h, w = ref.shape[:3]
        per_layer = len(blob) // layers
        for f in range(layers):
            got = decode_bc6h(blob[f * per_layer:(f + 1) * per_layer], w, h).astype(np.float64)
            want = np.clip(ref[f, ..., :3].astype(np.float64), 0.0, 65504.0)
            d = np.log1p(np.maximum(got, 0.0)) - np.log1p(want)
            num += float(np.sum(d * d))
            count += d.size
    return float(np.sqrt(num / max(count, 1)))
