"""BC6H decoder in numpy (all 14 modes, unsigned and signed), and the mode tables.

The tables follow the Khronos BPTC_FLOAT description (ARB_texture_compression_bptc, Table.MF
and Table.F) and Microsoft's "BC6H format" page. ``MODES`` is also what the GPU encoder's
packing table is built from (:func:`header_layout`), so one description of the bit layouts
serves both; the decoder is checked against imagecodecs and the Vulkan driver in the tests.

Decoding is vectorised: blocks are unpacked to bit arrays in chunks, grouped by mode, and
fields and indices are gathered with small matrix products and fancy indexing.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from iblkit.errors import InputError

# Bit layouts per mode code, stream LSB first: "v[a:b]" with a >= b puts the next a-b+1 stream
# bits into v's bits b, b+1, ..., a; with a < b it is reversed (the first goes to bit b).
_LAYOUTS: dict[int, str] = {
    0: "m[1:0],g2[4],b2[4],b3[4],r0[9:0],g0[9:0],b0[9:0],r1[4:0],g3[4],g2[3:0],"
    "g1[4:0],b3[0],g3[3:0],b1[4:0],b3[1],b2[3:0],r2[4:0],b3[2],r3[4:0],b3[3]",
    1: "m[1:0],g2[5],g3[4],g3[5],r0[6:0],b3[0],b3[1],b2[4],g0[6:0],b2[5],b3[2],"
    "g2[4],b0[6:0],b3[3],b3[5],b3[4],r1[5:0],g2[3:0],g1[5:0],g3[3:0],b1[5:0],"
    "b2[3:0],r2[5:0],r3[5:0]",
    2: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[4:0],r0[10],g2[3:0],g1[3:0],g0[10],"
    "b3[0],g3[3:0],b1[3:0],b0[10],b3[1],b2[3:0],r2[4:0],b3[2],r3[4:0],b3[3]",
    6: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[3:0],r0[10],g3[4],g2[3:0],g1[4:0],"
    "g0[10],g3[3:0],b1[3:0],b0[10],b3[1],b2[3:0],r2[3:0],b3[0],b3[2],r3[3:0],"
    "g2[4],b3[3]",
    10: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[3:0],r0[10],b2[4],g2[3:0],g1[3:0],"
    "g0[10],b3[0],g3[3:0],b1[4:0],b0[10],b2[3:0],r2[3:0],b3[1],b3[2],r3[3:0],"
    "b3[4],b3[3]",
    14: "m[4:0],r0[8:0],b2[4],g0[8:0],g2[4],b0[8:0],b3[4],r1[4:0],g3[4],g2[3:0],"
    "g1[4:0],b3[0],g3[3:0],b1[4:0],b3[1],b2[3:0],r2[4:0],b3[2],r3[4:0],b3[3]",
    18: "m[4:0],r0[7:0],g3[4],b2[4],g0[7:0],b3[2],g2[4],b0[7:0],b3[3],b3[4],"
    "r1[5:0],g2[3:0],g1[4:0],b3[0],g3[3:0],b1[4:0],b3[1],b2[3:0],r2[5:0],r3[5:0]",
    22: "m[4:0],r0[7:0],b3[0],b2[4],g0[7:0],g2[5],g2[4],b0[7:0],g3[5],b3[4],"
    "r1[4:0],g3[4],g2[3:0],g1[5:0],g3[3:0],b1[4:0],b3[1],b2[3:0],r2[4:0],"
    "b3[2],r3[4:0],b3[3]",
    26: "m[4:0],r0[7:0],b3[1],b2[4],g0[7:0],b2[5],g2[4],b0[7:0],b3[5],b3[4],"
    "r1[4:0],g3[4],g2[3:0],g1[4:0],b3[0],g3[3:0],b1[5:0],b2[3:0],r2[4:0],"
    "b3[2],r3[4:0],b3[3]",
    30: "m[4:0],r0[5:0],g3[4],b3[0],b3[1],b2[4],g0[5:0],g2[5],b2[5],b3[2],"
    "g2[4],b0[5:0],g3[5],b3[3],b3[5],b3[4],r1[5:0],g2[3:0],g1[5:0],g3[3:0],"
    "b1[5:0],b2[3:0],r2[5:0],r3[5:0]",
    3: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[9:0],g1[9:0],b1[9:0]",
    7: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[8:0],r0[10],g1[8:0],g0[10],b1[8:0],b0[10]",
    11: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[7:0],r0[10:11],g1[7:0],g0[10:11],"
    "b1[7:0],b0[10:11]",
    15: "m[4:0],r0[9:0],g0[9:0],b0[9:0],r1[3:0],r0[10:15],g1[3:0],g0[10:15],"
    "b1[3:0],b0[10:15]",
}


@dataclass(frozen=True)
class Bc6hMode:
    """One BC6H mode: ``number`` is Microsoft's 1..14, ``code`` the value of the mode bits."""

    number: int
    code: int
    code_bits: int
    regions: int
    endpoint_bits: int
    delta_bits: tuple[int, int, int]
    transformed: bool


MODES: tuple[Bc6hMode, ...] = (
    Bc6hMode(1, 0, 2, 2, 10, (5, 5, 5), True),
    Bc6hMode(2, 1, 2, 2, 7, (6, 6, 6), True),
    Bc6hMode(3, 2, 5, 2, 11, (5, 4, 4), True),
    Bc6hMode(4, 6, 5, 2, 11, (4, 5, 4), True),
    Bc6hMode(5, 10, 5, 2, 11, (4, 4, 5), True),
    Bc6hMode(6, 14, 5, 2, 9, (5, 5, 5), True),
    Bc6hMode(7, 18, 5, 2, 8, (6, 5, 5), True),
    Bc6hMode(8, 22, 5, 2, 8, (5, 6, 5), True),
    Bc6hMode(9, 26, 5, 2, 8, (5, 5, 6), True),
    Bc6hMode(10, 30, 5, 2, 6, (6, 6, 6), False),
    Bc6hMode(11, 3, 5, 1, 10, (10, 10, 10), False),
    Bc6hMode(12, 7, 5, 1, 11, (9, 9, 9), True),
    Bc6hMode(13, 11, 5, 1, 12, (8, 8, 8), True),
    Bc6hMode(14, 15, 5, 1, 16, (4, 4, 4), True),
)
MODE_BY_NUMBER = {m.number: m for m in MODES}
RESERVED_CODES = (19, 23, 27, 31)

# Two-subset partitions 0..31 (row-major texel -> subset), from the shared BPTC table.
_P2_ROWS = (
    "0011001100110011 0001000100010001 0111011101110111 0001001100110111 "
    "0000000100010011 0011011101111111 0001001101111111 0000000100110111 "
    "0000000000010011 0011011111111111 0000000101111111 0000000000010111 "
    "0001011111111111 0000000011111111 0000111111111111 0000000000001111 "
    "0000100011101111 0111000100000000 0000000010001110 0111001100010000 "
    "0011000100000000 0000100011001110 0000000010001100 0111001100110001 "
    "0011000100010000 0000100010001100 0110011001100110 0011011001101100 "
    "0001011111101000 0000111111110000 0111000110001110 0011100110011100"
)
PARTITIONS = np.array([[int(c) for c in row] for row in _P2_ROWS.split()], dtype=np.int64)
ANCHOR2 = np.array([15] * 16 + [15, 2, 8, 2, 2, 8, 8, 15, 2, 8, 2, 2, 8, 8, 2, 2], dtype=np.int64)
WEIGHTS3 = np.array([0, 9, 18, 27, 37, 46, 55, 64], dtype=np.int64)
WEIGHTS4 = np.array([0, 4, 9, 13, 17, 21, 26, 30, 34, 38, 43, 47, 51, 55, 60, 64], dtype=np.int64)

_FIELD = re.compile(r"^([mrgb])(\d?)\[(\d+)(?::(\d+))?\]$")
_CHANNEL = {"r": 0, "g": 1, "b": 2}


def header_layout(code: int) -> list[tuple[int, int, int]]:
    """Per stream bit after the mode bits: (endpoint 0..3, channel 0..2, value bit)."""
    out: list[tuple[int, int, int]] = []
    for token in _LAYOUTS[code].split(","):
        m = _FIELD.match(token.strip())
        if m is None:
            raise ValueError(f"bad layout token {token!r}")
        name, endpoint, a, b = m.group(1), m.group(2), int(m.group(3)), m.group(4)
        b = a if b is None else int(b)
        bits = range(b, a + 1) if a >= b else range(b, a - 1, -1)
        if name == "m":
            continue
        out.extend((int(endpoint), _CHANNEL[name], bit) for bit in bits)
    return out


def _field_matrix(mode: Bc6hMode) -> np.ndarray:
    """(128, 12) float32: stream bits -> endpoint components e*3+c, as bit weights."""
    mat = np.zeros((128, 12), dtype=np.float32)
    for pos, (e, c, bit) in enumerate(header_layout(mode.code), start=mode.code_bits):
        mat[pos, e * 3 + c] = float(1 << bit)
    return mat


_MATRICES = {m.code: _field_matrix(m) for m in MODES}


def _index_positions() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bit offsets and widths of the 16 indices: one-region, and per two-region partition."""
    one_pos = np.array([65] + [68 + 4 * (i - 1) for i in range(1, 16)], dtype=np.int64)
    one_w = np.array([3] + [4] * 15, dtype=np.int64)
    two_pos = np.zeros((32, 16), dtype=np.int64)
    two_w = np.zeros((32, 16), dtype=np.int64)
    for p in range(32):
        pos = 82
        for i in range(16):
            w = 2 if i in (0, ANCHOR2[p]) else 3
            two_pos[p, i], two_w[p, i] = pos, w
            pos += w
    return one_pos, one_w, two_pos, two_w


_ONE_POS, _ONE_W, _TWO_POS, _TWO_W = _index_positions()


def _sign_extend(x: np.ndarray, bits: int) -> np.ndarray:
    sign = 1 << (bits - 1)
    return (x & (sign - 1)) - (x & sign)


def _unquantize(x: np.ndarray, bits: int, signed: bool) -> np.ndarray:
    if not signed:
        if bits >= 15:
            return x
        top = (1 << bits) - 1
        unq = ((x << 15) + 0x4000) >> (bits - 1)
        return np.where(x == 0, 0, np.where(x == top, 0xFFFF, unq))
    if bits >= 16:
        return x
    mag = np.abs(x)
    unq = ((mag << 15) + 0x4000) >> (bits - 1)
    unq = np.where(mag == 0, 0, np.where(mag >= (1 << (bits - 1)) - 1, 0x7FFF, unq))
    return np.where(x < 0, -unq, unq)


def _gather_bits(bits: np.ndarray, pos: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Per block and texel, the little-endian value of ``width`` bits starting at ``pos``."""
    rows = np.arange(bits.shape[0])[:, None]
    out = np.zeros(pos.shape, dtype=np.int64)
    for k in range(4):
        take = width > k
        p = np.where(take, pos + k, 0)
        out += np.where(take, bits[rows, p].astype(np.int64) << k, 0)
    return out


def _decode_mode(bits: np.ndarray, mode: Bc6hMode, signed: bool) -> np.ndarray:
    """(n, 16, 3) uint16 half bits for blocks (as bit arrays) that all use ``mode``."""
    n = bits.shape[0]
    e = (bits.astype(np.float32) @ _MATRICES[mode.code]).astype(np.int64).reshape(n, 4, 3)
    epb = mode.endpoint_bits
    if signed:
        e[:, 0] = _sign_extend(e[:, 0], epb)
    if signed or mode.transformed:
        for c in range(3):
            e[:, 1:, c] = _sign_extend(e[:, 1:, c], mode.delta_bits[c])
    if mode.transformed:
        e[:, 1:] = (e[:, :1] + e[:, 1:]) & ((1 << epb) - 1)
        if signed:
            e[:, 1:] = _sign_extend(e[:, 1:], epb)
    unq = _unquantize(e, epb, signed)
    if mode.regions == 1:
        idx = _gather_bits(bits, np.broadcast_to(_ONE_POS, (n, 16)), _ONE_W)
        weights = WEIGHTS4[idx]
        region = np.zeros((n, 16), dtype=np.int64)
    else:
        part = (bits[:, 77:82].astype(np.int64) << np.arange(5)).sum(axis=1)
        idx = _gather_bits(bits, _TWO_POS[part], _TWO_W[part])
        weights = WEIGHTS3[idx]
        region = PARTITIONS[part]
    rows = np.arange(n)[:, None]
    a = unq[rows, 2 * region]  # (n, 16, 3)
    b = unq[rows, 2 * region + 1]
    w = weights[..., None]
    # numpy's >> on negative ints is an arithmetic shift, as the signed format needs
    mixed = ((64 - w) * a + w * b + 32) >> 6
    if not signed:
        return ((mixed * 31) >> 6).astype(np.uint16)
    mag = (np.abs(mixed) * 31) >> 5
    # a magnitude that scales to 0 is +0, as in Microsoft's reference decoder (see docs/bc6h.md)
    return (np.where((mixed < 0) & (mag > 0), 0x8000, 0) | mag).astype(np.uint16)


def decode_blocks(blocks: bytes | np.ndarray, *, signed: bool = False) -> np.ndarray:
    """Decode BC6H blocks to (n, 16, 3) float16 texels, row-major inside each block."""
    raw = np.frombuffer(blocks, dtype=np.uint8) if isinstance(blocks, bytes | bytearray) else (
        np.ascontiguousarray(blocks).view(np.uint8).reshape(-1)
    )
    if raw.size % 16:
        raise InputError("bc6h data", f"{raw.size} bytes is not a whole number of 16-byte blocks")
    raw = raw.reshape(-1, 16)
    out = np.zeros((raw.shape[0], 16, 3), dtype=np.uint16)  # reserved modes decode to 0
    chunk = 1 << 15
    for start in range(0, raw.shape[0], chunk):
        bits = np.unpackbits(raw[start : start + chunk], axis=1, bitorder="little")
        low2 = bits[:, 0].astype(np.int64) | (bits[:, 1].astype(np.int64) << 1)
        low5 = (bits[:, :5].astype(np.int64) << np.arange(5)).sum(axis=1)
        code = np.where(low2 < 2, low2, low5)
        view = out[start : start + chunk]
        for mode in MODES:
            sel = np.flatnonzero(code == mode.code)
            if sel.size:
                view[sel] = _decode_mode(bits[sel], mode, signed)
    return out.view(np.float16)


def decode_bc6h(
    blocks: bytes | np.ndarray, width: int, height: int, *, signed: bool = False
) -> np.ndarray:
    """Decode a BC6H level (row-major blocks) to (height, width, 3) float16.

    A cube level whose faces are stored back to back decodes as one image of height
    6·height when height is a multiple of 4 (or decode each face's slice separately).
    """
    bw, bh = (width + 3) // 4, (height + 3) // 4
    texels = decode_blocks(blocks, signed=signed)
    if texels.shape[0] != bw * bh:
        raise InputError(
            "bc6h data", f"{texels.shape[0]} blocks for a {width}x{height} level (needs {bw * bh})"
        )
    img = texels.reshape(bh, bw, 4, 4, 3).transpose(0, 2, 1, 3, 4).reshape(4 * bh, 4 * bw, 3)
    return np.ascontiguousarray(img[:height, :width])
