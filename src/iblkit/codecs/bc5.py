"""BC5 (two BC4 channels: R then G) encoders and a BC5 decoder.

Two encoders sit behind the same interface: quicktex (a port of rgbcx, the seed's BC5
encoder) and ispc-texcomp. quicktex is the default: on the shared normal map it gives the
higher RG PSNR at about the same speed (docs/textures.md).
"""

from __future__ import annotations

import imagecodecs
import ispc_texcomp
import numpy as np
import quicktex
from quicktex.s3tc.bc5 import BC5Encoder

from iblkit.codecs.encoder import encode_in_strips, pad_to_blocks


class QuicktexBc5Encoder:
    """BC5 from quicktex (rgbcx's BC4 search), reading channels R and G."""

    name = "quicktex-bc5"
    version = quicktex.__version__
    block_bytes = 16

    def __init__(self) -> None:
        self._encoder = BC5Encoder(0, 1)

    def _encode_strip(self, strip: np.ndarray) -> bytes:
        h, w = strip.shape[:2]
        raw = quicktex.RawTexture.frombytes(np.ascontiguousarray(strip).tobytes(), w, h)
        return self._encoder.encode(raw).tobytes()

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode channels R and G of (H, W, 4) uint8; edge blocks replicate edge texels."""
        return encode_in_strips(pad_to_blocks(rgba_u8), self._encode_strip)


class IspcBc5Encoder:
    """BC5 from ispc-texcomp; its BC5 kernel reads a packed two-byte RG surface."""

    name = "ispc-bc5"
    version = ispc_texcomp.__version__
    block_bytes = 16

    @staticmethod
    def _encode_strip(strip: np.ndarray) -> bytes:
        h, w = strip.shape[:2]
        # RGBASurface borrows the buffer: keep the bytes alive until compression returns
        pixels = np.ascontiguousarray(strip[..., :2]).tobytes()
        surface = ispc_texcomp.RGBASurface(pixels, w, h, 2 * w)
        blocks = ispc_texcomp.compress_blocks_bc5(surface)
        del surface, pixels
        return blocks

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode channels R and G of (H, W, 4) uint8; edge blocks replicate edge texels."""
        return encode_in_strips(pad_to_blocks(rgba_u8), self._encode_strip)


BC5_ENCODERS = {"quicktex": QuicktexBc5Encoder, "ispc": IspcBc5Encoder}
DEFAULT_BC5 = "quicktex"


def decode_bc5(data: bytes, width: int, height: int) -> np.ndarray:
    """Decode BC5 blocks to (height, width, 2) uint8 (R, G) with imagecodecs' bcn decoder."""
    pw, ph = -(-width // 4) * 4, -(-height // 4) * 4
    out = imagecodecs.bcn_decode(data, 5, shape=(ph, pw, 2))
    return np.ascontiguousarray(out[:height, :width])
