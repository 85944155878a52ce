"""BC6H on the hard blocks: decades of range in one 4x4 block (sun edges, near-zero texels next
to bright ones, one saturated channel), against ispc-texcomp `slow` on the same blocks.

Both encoders' blocks are decoded by imagecodecs (independent of both); errors are float64
mean squared log errors, (ln(1+x) - ln(1+y))^2 over a block's 16 texels and RGB.
"""

from __future__ import annotations

import numpy as np
import pytest

from iblkit.codecs.bc6h import encode_bc6h, encode_bc6h_array
from test_bc6h import decode_ref, ispc_encode, rmsle

#: A block may not be worse than this many times ispc `slow` on the same block ...
RATIO = 1.5
#: ... where ispc's own MSLE counts as at least this (about half-float rounding: an RMS log
#: error of 0.001), so two near-exact encodings do not make a ratio.
FLOOR = 1e-6
HDR_MAX = 65504.0


def synthetic_blocks(seed: int = 16) -> np.ndarray:
    """(n, 4, 4, 3) float16 blocks of the kinds that defeat first-order error weights."""
    rng = np.random.default_rng(seed)
    out = []
    yy, xx = np.mgrid[0:4, 0:4]
    # the issue's block: 2.4e-7 next to 251 (dark texels used to decode at 1.74)
    issue = np.full((4, 4), 2.4e-7)
    issue[:, 2:] = [[40.0, 251.0]] * 4
    issue[1:3, 1] = 3.0
    out.append(np.repeat(issue[..., None], 3, -1) * [1.0, 0.9, 0.8])
    for _ in range(40):  # 4-10 decade ranges, any tone curve across the block
        lo, hi = 10 ** rng.uniform(-7, -3), 10 ** rng.uniform(1.5, 3)
        t = rng.random((4, 4)) ** rng.uniform(0.3, 3)
        v = np.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * t)
        out.append(v[..., None] * 10 ** rng.uniform(-0.3, 0, 3))
    for _ in range(40):  # sun edges: a straight step, bright side up to the half maximum
        ang = rng.uniform(0, 2 * np.pi)
        d = (xx - 1.5) * np.cos(ang) + (yy - 1.5) * np.sin(ang) - rng.uniform(-1.5, 1.5)
        v = np.where(d > 0, 10 ** rng.uniform(1, 4.5), 10 ** rng.uniform(-7, 0))
        v = v * (1 + 0.2 * rng.random((4, 4)))
        out.append(v[..., None] * 10 ** rng.uniform(-0.5, 0, (4, 4, 3)))
    for _ in range(30):  # one saturated channel over dark others
        b = 10 ** rng.uniform(-6, 0, (4, 4, 3))
        b[..., rng.integers(3)] = 10 ** rng.uniform(2, 4.8, (4, 4))
        out.append(b)
    for _ in range(30):  # scattered near-zero texels in a bright block
        b = 10 ** rng.uniform(0, 3, (1, 1, 3)) * (1 + 0.3 * rng.random((4, 4, 3)))
        b[rng.random((4, 4)) < rng.uniform(0.05, 0.5)] = 10 ** rng.uniform(-7, -2)
        out.append(b)
    return np.clip(np.stack(out), 0, HDR_MAX).astype(np.float16)


def real_blocks(ctx, hdri, face: int = 128) -> np.ndarray:
    """The blocks of every map's cube faces that span >= 64x (6 octaves) and reach > 4."""
    from iblkit.gpu.textures import read_level
    from iblkit.ibl.cubemap import equirect_to_cube
    from iblkit.io.hdr import load_hdr

    found = []
    for path in sorted(hdri.glob("*.exr")):
        cube = equirect_to_cube(ctx, load_hdr(path).pixels, face)
        f = np.clip(np.nan_to_num(read_level(ctx, cube.texture, 0)[..., :3].astype(np.float32)),
                    0, HDR_MAX).astype(np.float16)
        b = f.reshape(6, face // 4, 4, face // 4, 4, 3).transpose(0, 1, 3, 2, 4, 5)
        b = b.reshape(-1, 4, 4, 3)
        v = b.astype(np.float64).reshape(len(b), -1)
        lo = np.maximum(v.min(1), 2.0**-24)  # smallest half subnormal
        found.append(b[(v.max(1) >= 64 * lo) & (v.max(1) > 4)])
    return np.concatenate(found)


def as_row(blocks: np.ndarray) -> np.ndarray:
    """(n, 4, 4, 3) -> (1, 4, 4n, 3): the blocks side by side as one image."""
    return np.concatenate(list(blocks), axis=1)[None]


def block_msle(blocks: np.ndarray, blob: bytes) -> np.ndarray:
    """float64 MSLE per block of ``blob`` (imagecodecs-decoded) against ``blocks``."""
    n = len(blocks)
    got = decode_ref(blob, 4 * n, 4)[0].reshape(4, n, 4, 3).transpose(1, 0, 2, 3)
    d = np.log1p(np.maximum(got, 0)) - np.log1p(blocks.astype(np.float64))
    return (d * d).reshape(n, -1).mean(1)


def check_against_ispc(ctx, blocks: np.ndarray, quality: str) -> None:
    ours = block_msle(blocks, encode_bc6h_array(ctx, as_row(blocks), quality))
    ispc = block_msle(blocks, ispc_encode(as_row(blocks), "slow"))
    ratio = ours / np.maximum(ispc, FLOOR)
    worst = int(np.argmax(ratio))
    assert ratio[worst] <= RATIO, (
        f"block {worst}: MSLE {ours[worst]:.3g} vs ispc slow {ispc[worst]:.3g} "
        f"({int((ratio > RATIO).sum())} of {len(blocks)} blocks over {RATIO}x)")


@pytest.fixture(scope="module")
def sun_blocks(ctx, shared_data) -> np.ndarray:
    blocks = real_blocks(ctx, shared_data / "hdri")
    if len(blocks) < 100:
        pytest.skip(f"only {len(blocks)} high-range blocks in {shared_data / 'hdri'}")
    return blocks


def test_the_issue_block_keeps_its_dark_texels_dark(ctx):
    block = synthetic_blocks()[:1]
    got = decode_ref(encode_bc6h_array(ctx, as_row(block)), 4, 4)[0]
    dark = block[0, ..., 0] < 1e-6
    assert dark.sum() == 6
    assert got[dark].max() < 0.01  # it decoded at 1.74 before
    assert block_msle(block, encode_bc6h_array(ctx, as_row(block)))[0] < 0.01


@pytest.mark.parametrize("quality", ["default", pytest.param("best", marks=pytest.mark.slow)])
def test_synthetic_hard_blocks_are_within_1_5x_of_ispc_slow(ctx, quality):
    check_against_ispc(ctx, synthetic_blocks(), quality)


@pytest.mark.parametrize("quality", ["default", pytest.param("best", marks=pytest.mark.slow)])
def test_real_high_range_blocks_are_within_1_5x_of_ispc_slow(ctx, sun_blocks, quality):
    check_against_ispc(ctx, sun_blocks, quality)


@pytest.mark.parametrize("face", [64, pytest.param(128, marks=pytest.mark.slow)])
def test_face_rmsle_is_at_most_ispc_slow_on_every_map(ctx, shared_data, face):
    from iblkit.gpu.textures import read_level
    from iblkit.ibl.cubemap import equirect_to_cube
    from iblkit.io.hdr import load_hdr

    maps = sorted((shared_data / "hdri").glob("*.exr"))
    assert maps
    for path in maps:
        cube = equirect_to_cube(ctx, load_hdr(path).pixels, face)
        faces = read_level(ctx, cube.texture, 0)
        want = np.clip(faces[..., :3].astype(np.float64), 0, HDR_MAX)
        ours = encode_bc6h(ctx, cube.texture, mips=[0]).read_levels(ctx)[0]
        ours_err = rmsle(decode_ref(ours, face, face, 6), want)
        ispc_err = rmsle(decode_ref(ispc_encode(faces, "slow"), face, face, 6), want)
        assert ours_err <= ispc_err, f"{path.name}: {ours_err:.5f} > ispc slow {ispc_err:.5f}"
