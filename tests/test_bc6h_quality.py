"""The bake's BC6H RMSLE figure: the driver-decoded GPU reduction against imagecodecs."""

from __future__ import annotations

import imagecodecs
import numpy as np
import pytest

from iblkit.codecs.bc6h import encode_bc6h
from iblkit.codecs.bc6h_quality import _rmsle_numpy, bc6h_rmsle
from iblkit.gpu.textures import create_cube, mip_count, read_level, write_level


def reference_rmsle(ctx, tex, levels, mips) -> float:
    """float64 RMSLE with imagecodecs decoding each face (an independent decoder)."""
    num, count = 0.0, 0
    for mip, blob in zip(mips, levels, strict=True):
        ref = read_level(ctx, tex, mip)[..., :3].astype(np.float64)
        layers, h, w = ref.shape[:3]
        per = len(blob) // layers
        for f in range(layers):
            hb, wb = -(-h // 4) * 4, -(-w // 4) * 4
            got = imagecodecs.bcn_decode(blob[f * per:(f + 1) * per], 6, shape=(hb, wb, 3))
            got = np.asarray(got, np.float64)[:h, :w]
            d = np.log1p(np.maximum(got, 0)) - np.log1p(np.clip(ref[f], 0, 65504))
            num += float((d * d).sum())
            count += d.size
    return float(np.sqrt(num / count))


@pytest.fixture(scope="module")
def hdr_cube(ctx):
    rng = np.random.default_rng(7)
    size = 32
    tex = create_cube(ctx, size, mips=mip_count(size))
    for m in range(mip_count(size)):
        s = max(1, size >> m)
        texels = np.exp(rng.normal(0, 2.5, (6, s, s, 4))).astype(np.float16)
        texels[..., 3] = 1
        write_level(ctx, tex, texels, m)
    return tex


def test_gpu_rmsle_matches_an_independent_decoder(ctx, hdr_cube):
    if not ctx.has("texture-compression-bc"):
        pytest.skip("adapter cannot sample BC6H textures")
    mips = list(range(hdr_cube.mip_level_count))
    levels = encode_bc6h(ctx, hdr_cube, quality="fast").read_levels(ctx)
    want = reference_rmsle(ctx, hdr_cube, levels, mips)
    assert want > 1e-3  # random HDR data: a real error to measure
    assert bc6h_rmsle(ctx, hdr_cube, levels, mips) == pytest.approx(want, rel=1e-4)
    assert _rmsle_numpy(ctx, hdr_cube, levels, mips) == pytest.approx(want, rel=1e-6)


def test_gpu_rmsle_of_a_single_level_and_of_tiny_faces(ctx, hdr_cube):
    levels = encode_bc6h(ctx, hdr_cube, quality="fast", mips=[0]).read_levels(ctx)
    want = reference_rmsle(ctx, hdr_cube, levels, [0])
    assert bc6h_rmsle(ctx, hdr_cube, levels, [0]) == pytest.approx(want, rel=1e-4)
    tail = [4, 5]  # 2x2 and 1x1 faces: the base of the BC texture is not whole blocks
    levels = encode_bc6h(ctx, hdr_cube, quality="fast", mips=tail).read_levels(ctx)
    want = reference_rmsle(ctx, hdr_cube, levels, tail)
    assert bc6h_rmsle(ctx, hdr_cube, levels, tail) == pytest.approx(want, rel=1e-6)
