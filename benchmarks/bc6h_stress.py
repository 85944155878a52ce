"""The BC6H stress corpus: 4x4 blocks with decades of range, iblkit against ispc-texcomp `slow`.

Synthetic blocks (the issue-16 sun-edge block, 4-10 decade ranges, sun edges, one saturated
channel, near-zero texels in bright blocks) and the real high-range blocks of every shared
map's cube faces. Both encoders' blocks are decoded by imagecodecs; per block the float64
MSLE of ln(1+x), and its ratio to ispc slow's (ispc's counted as at least FLOOR).

A library: tests/test_bc6h_stress.py checks the encoder on it, and the ``bc6h-stress`` workload
(``python -m benchmarks run --only bc6h-stress``) prints its table.
"""

from __future__ import annotations

import numpy as np

HDR_MAX = 65504.0
#: ispc's own MSLE counts as at least this in a ratio (about half-float rounding: an RMS log
#: error of 0.001), so two near-exact encodings do not make a ratio.
FLOOR = 1e-6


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
    """float64 MSLE per block of ``blob`` (decoded by imagecodecs) against ``blocks``."""
    import imagecodecs

    n = len(blocks)
    got = np.asarray(imagecodecs.bcn_decode(blob, 6, shape=(4, 4 * n, 3)), np.float64)
    got = got.reshape(4, n, 4, 3).transpose(1, 0, 2, 3)
    d = np.log1p(np.maximum(got, 0)) - np.log1p(blocks.astype(np.float64))
    return (d * d).reshape(n, -1).mean(1)


def ispc_blocks(blocks: np.ndarray, profile: str = "slow") -> bytes:
    """ispc-texcomp BC6H of the blocks laid side by side."""
    import ispc_texcomp

    row = as_row(blocks)[0]
    rgba = np.ones((*row.shape[:2], 4), np.float16)
    rgba[..., :3] = row
    raw = rgba.tobytes()  # must outlive the surface, which only borrows it
    surface = ispc_texcomp.RGBASurface(raw, row.shape[1], 4, row.shape[1] * 8)
    return ispc_texcomp.compress_blocks_bc6h(
        surface, ispc_texcomp.BC6HEncSettings.from_profile(profile))


def compare(ctx, blocks: np.ndarray, quality: str) -> dict:
    """Per-block MSLE of iblkit ``quality`` and ispc slow, and their ratios."""
    from iblkit.codecs.bc6h import encode_bc6h_array

    ours = block_msle(blocks, encode_bc6h_array(ctx, as_row(blocks), quality))
    ispc = block_msle(blocks, ispc_blocks(blocks))
    return {"ours": ours, "ispc": ispc, "ratio": ours / np.maximum(ispc, FLOOR)}

