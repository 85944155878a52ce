"""The BC6H/BC7 interpolation weights and the BC6H anchors the kernels compute instead of
looking them up (``shaders/bc_weights.wgsl``, ``anchor_of`` in ``bc6h_encode.wgsl``; issue
29): every entry equals the format's tables, written out here from the BC7 and BC6H
specifications."""

from __future__ import annotations

import re

import numpy as np

from iblkit.gpu.kernels import record_pass, shader_source
from iblkit.gpu.resources import COPY_SRC, STORAGE, empty_buffer, read_buffer

# Khronos Data Format Specification, BC7 and BC6H: weights of 2-, 3- and 4-bit indices
WEIGHTS = {
    2: [0, 21, 43, 64],
    3: [0, 9, 18, 27, 37, 46, 55, 64],
    4: [0, 4, 9, 13, 17, 21, 26, 30, 34, 38, 43, 47, 51, 55, 60, 64],
}
# BC6H two-region partitions: the second subset's anchor (fix-up) index
ANCHORS = [15] * 16 + [15, 2, 8, 2, 2, 8, 8, 15, 2, 8, 2, 2, 8, 8, 2, 2]

_PROBE = """
@group(0) @binding(0) var<storage, read_write> out: array<u32>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i < 48u { out[i] = bc_weight(2u + i / 16u, i % 16u); }
    if i >= 48u && i < 80u { out[i] = anchor_of(i - 48u); }
}
"""


def _anchor_fn() -> str:
    src = shader_source("bc6h_encode")
    return re.search(r"fn anchor_of\(.*?\n}\n", src, re.S).group(0)


def test_computed_weights_and_anchors_are_the_formats_tables(ctx):
    code = shader_source("bc_weights") + _anchor_fn() + _PROBE
    pipe = ctx.pipeline("bc_weights_probe", code=code)
    out = empty_buffer(ctx, 80 * 4, STORAGE | COPY_SRC)
    group = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": {"buffer": out, "offset": 0, "size": out.size}}])
    enc = ctx.device.create_command_encoder()
    record_pass(enc, pipe, group, (2, 1, 1))
    ctx.queue.submit([enc.finish()])
    got = np.frombuffer(read_buffer(ctx, out), np.uint32)
    for bits, table in WEIGHTS.items():
        row = got[(bits - 2) * 16:(bits - 2) * 16 + len(table)]
        assert row.tolist() == table, bits
    assert got[48:80].tolist() == ANCHORS
