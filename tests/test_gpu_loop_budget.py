"""Kernels that run a block's whole search on one thread stay under lavapipe's loop cap.

Mesa's CPU driver ends every loop of an invocation once the loop iterations of that invocation
together pass 65,535, without an error (docs/architecture.md): a BC7 `best` block once came out
with a few bits of its endpoints and nothing else. Each kernel here is run with a counter added
to the top of every loop body (`for`, `while`, `loop`), the counter written in place of the
block, on noise (every candidate live, every refinement step improving); the count is an upper
bound of what the driver counts (it also unrolls small constant loops), so it must stay below
the cap on any driver.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import iblkit.gpu.kernels as kernels

CAP = 65_535
_LOOP = re.compile(r"((?:\bfor\s*\([^{]*\)|\bwhile\b[^{;]*|\bloop)\s*\{)")


def counting(source: str, out_line: str, counted: str) -> str:
    """``source`` with a private counter bumped in every loop body and ``out_line`` replaced by
    ``counted`` (which writes the counter)."""
    assert out_line in source
    decl = "var<private> loop_count: u32;\n"
    body, n = _LOOP.subn(r"\1 loop_count += 1u;", source)
    assert n >= 8  # the pattern sees the kernel's loops
    return decl + body.replace(out_line, counted)


@pytest.fixture
def counted_kernel(ctx, monkeypatch):
    def install(name: str, out_line: str, counted: str) -> None:
        expanded = kernels.shader_source

        def source(shader: str) -> str:
            text = expanded(shader)
            return counting(text, out_line, counted) if shader == name else text

        monkeypatch.setattr(kernels, "shader_source", source)
        # pipelines compiled from now on are the counting ones, and stay out of the session's
        # cache (the original cache comes back after the test)
        monkeypatch.setattr(ctx, "_pipelines", {})

    return install


def noise_rgba(n: int = 32) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    opaque = rng.integers(0, 256, (n, n, 4), dtype=np.uint8)
    opaque[..., 3] = 255
    return [rng.integers(0, 256, (n, n, 4), dtype=np.uint8), opaque]


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_bc7_search_stays_under_the_cap(ctx, counted_kernel, quality):
    from iblkit.codecs.bc7_gpu import encode_bc7_detailed

    counted_kernel("bc7_encode", "    out[g] = block;",
                   "    out[g] = vec4<u32>(loop_count, block.y & 0u, 0u, 0u);")
    blocks, _ = encode_bc7_detailed(ctx, noise_rgba(), quality=quality)
    counts = np.concatenate([np.frombuffer(b, np.uint32).reshape(-1, 4)[:, 0] for b in blocks])
    assert counts.min() > 100  # the counter ran
    assert counts.max() < CAP, (quality, int(counts.max()))


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_bc6h_search_stays_under_the_cap(ctx, counted_kernel, quality):
    from iblkit.codecs.bc6h import encode_bc6h_array

    counted_kernel("bc6h_encode", "= pack_best();",
                   "= select(pack_best(), vec4<u32>(loop_count, 0u, 0u, 0u), params.bw > 0u);")
    rng = np.random.default_rng(5)
    # decades of range inside blocks (the wide-block path tries every partition)
    hdr = np.exp(rng.normal(0.0, 2.5, (1, 32, 32, 3))).clip(0, 60000).astype(np.float16)
    counts = np.frombuffer(encode_bc6h_array(ctx, hdr, quality), np.uint32).reshape(-1, 4)[:, 0]
    assert counts.min() > 100
    assert counts.max() < CAP, (quality, int(counts.max()))


def test_bc5_search_stays_under_the_cap(ctx, counted_kernel):
    from iblkit.codecs.bc5_gpu import encode_bc5_levels

    # every candidate of both modes is live on noise away from 0 and 255
    counted_kernel("bc5_encode", "    out[2u * (CHANNELS * blk + c)] = bits.x;",
                   "    out[2u * (CHANNELS * blk + c)] = loop_count | (bits.x & 0u);")
    rng = np.random.default_rng(13)
    img = rng.integers(20, 236, (32, 32, 4), dtype=np.uint8)
    words = np.frombuffer(encode_bc5_levels(ctx, [img])[0], np.uint32).reshape(-1, 4)
    counts = words[:, [0, 2]].ravel()
    assert counts.min() > 1000  # the counter ran, over the candidates
    assert counts.max() < CAP, int(counts.max())
