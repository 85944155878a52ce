"""BC1 (opaque RGB) encoding through quicktex (rgbcx), and a BC1 decoder.

quicktex gave the highest RGB PSNR of the three CPU encoders on the shared base colour
(docs/textures.md). It runs in "three colour" mode without the black/transparent entry: a
block may use the 3-entry palette, but never index 3 of it, so the blocks decode to the same
opaque texels as BC1_RGB and as wgpu's BC1 RGBA formats (the tests check every block).
"""

from __future__ import annotations

import imagecodecs
import numpy as np
import quicktex
from quicktex.s3tc.bc1 import BC1Encoder

from iblkit.codecs.encoder import encode_in_strips, pad_to_blocks

#: quicktex effort level (0..18) per iblkit preset; other presets use the default's.
BC1_LEVELS = {"fast": 5, "ispc-veryfast": 5, "default": 10, "best": 18, "ispc-slow": 18}
DEFAULT_BC1_LEVEL = BC1_LEVELS["default"]


class QuicktexBc1Encoder:
    """Opaque BC1 blocks from quicktex at one effort level, in parallel strips."""

    version = quicktex.__version__
    block_bytes = 8

    def __init__(self, level: int = DEFAULT_BC1_LEVEL) -> None:
        self.name = f"quicktex-bc1-l{level}-3color"
        self._encoder = BC1Encoder(level, BC1Encoder.ColorMode.ThreeColor)

    def _encode_strip(self, strip: np.ndarray) -> bytes:
        h, w = strip.shape[:2]
        rgba = np.ascontiguousarray(strip)
        rgba[..., 3] = 255  # opaque: the encoder must not treat any texel as transparent
        raw = quicktex.RawTexture.frombytes(rgba.tobytes(), w, h)
        return self._encoder.encode(raw).tobytes()

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode RGB of (H, W, 4) uint8 (alpha ignored); edge blocks replicate edge texels."""
        return encode_in_strips(pad_to_blocks(rgba_u8), self._encode_strip)


def bc1_encoder(preset: str) -> QuicktexBc1Encoder:
    """The BC1 encoder for an iblkit preset name."""
    return QuicktexBc1Encoder(BC1_LEVELS.get(preset, DEFAULT_BC1_LEVEL))


def decode_bc1(data: bytes, width: int, height: int) -> np.ndarray:
    """Decode BC1 blocks to (height, width, 4) uint8 RGBA with imagecodecs' bcn decoder."""
    pw, ph = -(-width // 4) * 4, -(-height // 4) * 4
    out = imagecodecs.bcn_decode(data, 1, shape=(ph, pw, 4))
    return np.ascontiguousarray(out[:height, :width])
