"""BC4_UNORM (one channel) encoding: best of two encoders per block, then endpoint refinement.

Every block starts from the endpoints of quicktex (rgbcx's BC4 search) and of ispc-texcomp,
then tries least-squares refits and small endpoint moves in both BC4 modes, and keeps the
least squared error. Each texel's index is always the nearest palette entry, so the result is
never worse, block by block, than either encoder's own blocks (measured against the same
decoder). The palette is the one imagecodecs and texture2ddecoder decode (integer division,
truncating; ``palette`` below, checked bit-exactly in the tests). D3D defines exact division;
a GPU may therefore return values that differ by at most one 8-bit step on the interpolated
entries.
"""

from __future__ import annotations

import imagecodecs
import ispc_texcomp
import numpy as np
import quicktex
from quicktex.s3tc.bc4 import BC4Encoder

from iblkit.codecs.encoder import encode_in_strips, pad_to_blocks

#: Bump when the search changes the bytes.
BC4_RECIPE = 1
# Endpoint moves tried around the best pair so far (each endpoint independently).
_MOVES = (0,)
# Least-squares refits of the best pair before the moves.
_REFITS = 2
# Blocks per vectorised batch: bounds the (blocks, candidates, 16, 8) work arrays.
_BATCH = 1024


def palette(e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """(..., 8) int32 palette of BC4 endpoints (as imagecodecs/texture2ddecoder decode it)."""
    a = np.asarray(e0, np.int32)[..., None]
    b = np.asarray(e1, np.int32)[..., None]
    i7 = np.arange(1, 7, dtype=np.int32)
    eight = ((7 - i7) * a + i7 * b) // 7
    i5 = np.arange(1, 5, dtype=np.int32)
    six = np.concatenate(
        [((5 - i5) * a + i5 * b) // 5, np.zeros_like(a), np.full_like(a, 255)], axis=-1
    )
    return np.concatenate([a, b, np.where(a > b, eight, six)], axis=-1)


def _diff(texels: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """(N, K, 16, 8) int16 texel minus palette entry (|difference| <= 255 fits int16, which
    halves the memory traffic against int32)."""
    pal = palette(e0, e1).astype(np.int16)  # (N, K, 8)
    return texels.astype(np.int16)[:, None, :, None] - pal[:, :, None, :]


def _sse(texels: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """(N, K) squared error of (N, 16) texels with each at its nearest entry of each pair."""
    near = np.abs(_diff(texels, e0, e1)).min(axis=-1).astype(np.int32)
    return (near * near).sum(axis=-1)


def _indices(texels: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """(N, 16) nearest-entry indices for one (N,) endpoint pair per block (first on ties)."""
    return np.argmin(np.abs(_diff(texels, e0[:, None], e1[:, None])[:, 0]), axis=-1)


def _parse(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return blocks[:, 0].astype(np.int32), blocks[:, 1].astype(np.int32)


def _least_squares(texels: np.ndarray, idx: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Endpoints (N, 2) that best fit (N, 16) indices read as 8-entry-mode weights, rounded.

    Blocks whose indices give a singular system keep ``fallback`` (N, 2).
    """
    # weight of e1 per index in 8-entry mode: 0, 1, 1/7 ... 6/7
    w1 = np.array([0, 7, 1, 2, 3, 4, 5, 6], np.float64)[idx] / 7.0
    w0 = 1.0 - w1
    a00 = (w0 * w0).sum(1)
    a01 = (w0 * w1).sum(1)
    a11 = (w1 * w1).sum(1)
    b0 = (w0 * texels).sum(1)
    b1 = (w1 * texels).sum(1)
    det = a00 * a11 - a01 * a01
    ok = np.abs(det) > 1e-9
    safe = np.where(ok, det, 1.0)
    x0 = np.where(ok, (a11 * b0 - a01 * b1) / safe, fallback[:, 0])
    x1 = np.where(ok, (a00 * b1 - a01 * b0) / safe, fallback[:, 1])
    return np.clip(np.round(np.stack([x0, x1], axis=1)), 0, 255).astype(np.int32)


def _pack(e0: np.ndarray, e1: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(N, 8) uint8 blocks from endpoints and (N, 16) indices (3 bits each, texel 0 lowest)."""
    bits = np.zeros(len(e0), np.uint64)
    for k in range(16):
        bits |= idx[:, k].astype(np.uint64) << np.uint64(3 * k)
    out = np.zeros((len(e0), 8), np.uint8)
    out[:, 0], out[:, 1] = e0, e1
    for b in range(6):
        out[:, 2 + b] = ((bits >> np.uint64(8 * b)) & np.uint64(0xFF)).astype(np.uint8)
    return out


def _keep_better(state: tuple, texels: np.ndarray, cand: np.ndarray) -> tuple:
    """(pairs, SSE) of the best so far, updated with (N, K, 2) candidates; the earlier pair
    wins ties, so the result is deterministic."""
    pairs, sse = state
    c_sse = _sse(texels, cand[..., 0], cand[..., 1])
    pick = np.argmin(c_sse, axis=1)
    rows = np.arange(len(texels))
    better = c_sse[rows, pick] < sse
    best = c_sse[rows, pick]
    return np.where(better[:, None], cand[rows, pick], pairs), np.where(better, best, sse)


def refine_blocks(texels: np.ndarray, candidates: list[np.ndarray]) -> np.ndarray:
    """Best BC4 blocks for (N, 16) texels, starting from candidate (N, 8) block arrays."""
    texels = texels.astype(np.int32)
    n = len(texels)
    lo, hi = texels.min(1), texels.max(1)
    starts = [np.stack(_parse(c), 1) for c in candidates]
    # both modes over the block's range: 8 entries (hi, lo), and 6 plus exact 0 and 255 (lo, hi)
    first = np.stack([*starts, np.stack([hi, lo], 1), np.stack([lo, hi], 1)], axis=1)
    state = _keep_better((np.zeros((n, 2), np.int32), np.full(n, 1 << 30)), texels, first)
    refits = [_least_squares(texels, _indices(texels, p[:, 0], p[:, 1]), p) for p in starts]
    state = _keep_better(state, texels, np.stack(refits, axis=1))
    for _ in range(_REFITS):
        idx = _indices(texels, state[0][:, 0], state[0][:, 1])
        state = _keep_better(state, texels, _least_squares(texels, idx, state[0])[:, None])
    moves = np.array([(d0, d1) for d0 in _MOVES for d1 in _MOVES], np.int32)
    near = np.clip(state[0][:, None, :] + moves[None], 0, 255)
    near = near[..., ::-1] if len(_MOVES) == 1 else np.concatenate([near[..., ::-1], near], 1)
    pairs, _ = _keep_better(state, texels, near)  # swapped endpoints: the other mode
    return _pack(pairs[:, 0], pairs[:, 1], _indices(texels, pairs[:, 0], pairs[:, 1]))


def _block_texels(channel: np.ndarray) -> np.ndarray:
    """(H, W) block-aligned uint8 to (N, 16) texels, blocks row-major, texels row-major."""
    h, w = channel.shape
    return channel.reshape(h // 4, 4, w // 4, 4).transpose(0, 2, 1, 3).reshape(-1, 16)


class Bc4Encoder:
    """BC4_UNORM of channel R: quicktex and ispc-texcomp candidates, refined (module doc)."""

    name = f"iblkit-bc4-r{BC4_RECIPE}"
    version = f"quicktex {quicktex.__version__}, ispc-texcomp {ispc_texcomp.__version__}"
    block_bytes = 8

    def __init__(self) -> None:
        self._quicktex = BC4Encoder(0)

    def _encode_strip(self, strip: np.ndarray) -> bytes:
        h, w = strip.shape[:2]
        rgba = np.ascontiguousarray(strip)
        raw = quicktex.RawTexture.frombytes(rgba.tobytes(), w, h)
        qt = np.frombuffer(self._quicktex.encode(raw).tobytes(), np.uint8).reshape(-1, 8)
        red = np.ascontiguousarray(rgba[..., 0]).tobytes()
        surface = ispc_texcomp.RGBASurface(red, w, h, w)  # borrows ``red``: keep it alive
        ispc = np.frombuffer(ispc_texcomp.compress_blocks_bc4(surface), np.uint8).reshape(-1, 8)
        del surface, red
        texels = _block_texels(rgba[..., 0])
        out = [
            refine_blocks(texels[i : i + _BATCH], [qt[i : i + _BATCH], ispc[i : i + _BATCH]])
            for i in range(0, len(texels), _BATCH)
        ]
        return np.concatenate(out).tobytes()

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode channel R of (H, W, 4) uint8; edge blocks replicate edge texels."""
        return encode_in_strips(pad_to_blocks(rgba_u8), self._encode_strip)


def decode_bc4(data: bytes, width: int, height: int) -> np.ndarray:
    """Decode BC4 blocks to (height, width) uint8 with imagecodecs' bcn decoder."""
    pw, ph = -(-width // 4) * 4, -(-height // 4) * 4
    out = imagecodecs.bcn_decode(data, 4, shape=(ph, pw))
    return np.ascontiguousarray(out[:height, :width])
