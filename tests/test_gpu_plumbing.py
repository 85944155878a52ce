"""One GPU plumbing path (issue 20): pipelines for generated WGSL, passes with several bind
groups and dynamic offsets, buffer and texture uploads."""

from __future__ import annotations

import numpy as np
import wgpu

from iblkit.gpu.kernels import record_pass
from iblkit.gpu.resources import COPY_SRC, STORAGE, UNIFORM, buffer_from, empty_buffer, read_buffer
from iblkit.gpu.textures import read_level, upload

# out[i] = table[dyn + i] * scale, with the table bound at a dynamic offset in group 1
_OFFSET_KERNEL = """
struct P { scale: u32, n: u32, a: u32, b: u32 }
@group(0) @binding(0) var<uniform> p: P;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;
@group(1) @binding(0) var<storage, read> table: array<u32>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x < p.n) { out[id.x] = table[id.x] * p.scale; }
}
"""


def test_generated_code_pipelines_are_cached_per_code(ctx):
    a = ctx.pipeline("gen", code=_OFFSET_KERNEL)
    assert ctx.pipeline("gen", code=_OFFSET_KERNEL) is a
    assert ctx.pipeline("gen", code=_OFFSET_KERNEL + "\n// other\n") is not a


def test_record_pass_binds_every_group_at_its_dynamic_offset(ctx):
    dev = ctx.device
    layout0 = dev.create_bind_group_layout(entries=[
        {"binding": 0, "visibility": wgpu.ShaderStage.COMPUTE, "buffer": {"type": "uniform"}},
        {"binding": 1, "visibility": wgpu.ShaderStage.COMPUTE, "buffer": {"type": "storage"}},
    ])
    layout1 = dev.create_bind_group_layout(entries=[
        {"binding": 0, "visibility": wgpu.ShaderStage.COMPUTE,
         "buffer": {"type": "read-only-storage", "has_dynamic_offset": True}},
    ])
    module = dev.create_shader_module(code=_OFFSET_KERNEL)
    pipe = dev.create_compute_pipeline(
        layout=dev.create_pipeline_layout(bind_group_layouts=[layout0, layout1]),
        compute={"module": module, "entry_point": "main"})
    align = ctx.limits.get("min-storage-buffer-offset-alignment", 256)
    n, step = 16, align // 4
    table = np.arange(3 * step + n, dtype=np.uint32)
    tbuf = buffer_from(ctx, table)
    out = empty_buffer(ctx, n * 4, STORAGE | COPY_SRC)
    g0 = dev.create_bind_group(layout=layout0, entries=[
        {"binding": 0, "resource": {"buffer": buffer_from(ctx, np.array([3, n, 0, 0], "<u4"),
                                                          UNIFORM), "offset": 0, "size": 16}},
        {"binding": 1, "resource": {"buffer": out, "offset": 0, "size": out.size}}])
    g1 = dev.create_bind_group(layout=layout1, entries=[
        {"binding": 0, "resource": {"buffer": tbuf, "offset": 0, "size": n * 4}}])
    for k in (0, 2):
        command_encoder = dev.create_command_encoder()
        record_pass(command_encoder, pipe, (g0, g1), (1, 1, 1), offsets={1: [k * align]})
        ctx.queue.submit([command_encoder.finish()])
        got = np.frombuffer(read_buffer(ctx, out, n * 4), np.uint32)
        np.testing.assert_array_equal(got, 3 * table[k * step:k * step + n])


def test_buffer_from_pads_to_16_bytes_with_zeros(ctx):
    buf = buffer_from(ctx, b"\x01\x02\x03\x04\x05", STORAGE | COPY_SRC)
    assert buf.size == 16
    assert read_buffer(ctx, buf) == b"\x01\x02\x03\x04\x05" + bytes(11)


def test_upload_writes_every_layer(ctx):
    rng = np.random.default_rng(1)
    data = rng.random((3, 5, 7, 4)).astype(np.float16)
    tex = upload(ctx, data, "rgba16float", usage=wgpu.TextureUsage.TEXTURE_BINDING
                 | wgpu.TextureUsage.COPY_DST | wgpu.TextureUsage.COPY_SRC)
    assert (tex.width, tex.height, tex.depth_or_array_layers) == (7, 5, 3)
    np.testing.assert_array_equal(read_level(ctx, tex, 0), data)
