"""BC7 encoding through ispc-texcomp (Intel ISPC Texture Compressor) and a BC7 decoder.

Presets map to ispc-texcomp's profiles; textures with alpha use its ``alpha_*`` profiles,
opaque ones the RGB profiles. Timings behind the choice of ``default`` are in
docs/textures.md.

Known limitation: ispc-texcomp's mode 6 (RGBA 7 bits + one p-bit per endpoint) picks the
p-bits for RGB accuracy, so fully opaque blocks can decode to alpha 254 (about half of the
blocks of the shared base-colour texture). Forcing alpha 255 costs 1.5 dB (re-encoding those
blocks without mode 6) to 2.6 dB (setting the p-bits) of RGB PSNR on that texture, so iblkit
keeps the encoder's choice: glTF ignores alpha for OPAQUE materials.
"""

from __future__ import annotations

import imagecodecs
import ispc_texcomp
import numpy as np

from iblkit.codecs.encoder import encode_in_strips, pad_to_blocks

BC7_PRESETS: dict[str, str] = {"fast": "veryfast", "default": "basic", "best": "slow"}


class IspcBc7Encoder:
    """BC7 blocks from ispc-texcomp, run in parallel horizontal strips."""

    block_bytes = 16
    version = ispc_texcomp.__version__

    def __init__(self, profile: str = "basic", *, alpha: bool = False) -> None:
        self.profile = f"alpha_{profile}" if alpha else profile
        self.name = f"ispc-bc7-{self.profile}"
        # from_profile validates the name; a bad one raises ValueError here, not mid-batch.
        self._settings = ispc_texcomp.BC7EncSettings.from_profile(self.profile)

    @classmethod
    def for_preset(cls, preset: str, *, alpha: bool) -> IspcBc7Encoder:
        """The encoder behind an iblkit preset name ("fast", "default", "best")."""
        return cls(BC7_PRESETS[preset], alpha=alpha)

    def _encode_strip(self, strip: np.ndarray) -> bytes:
        h, w = strip.shape[:2]
        # RGBASurface borrows the buffer: keep the bytes alive until compression returns
        pixels = np.ascontiguousarray(strip).tobytes()
        surface = ispc_texcomp.RGBASurface(pixels, w, h)
        blocks = ispc_texcomp.compress_blocks_bc7(surface, self._settings)
        del surface, pixels
        return blocks

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode (H, W, 4) uint8 RGBA; edge blocks replicate edge texels."""
        padded = pad_to_blocks(rgba_u8)
        if padded.shape[2] != 4:
            raise ValueError("BC7 input must have 4 channels")
        return encode_in_strips(padded, self._encode_strip)


def decode_bc7(data: bytes, width: int, height: int) -> np.ndarray:
    """Decode BC7 blocks to (height, width, 4) uint8 RGBA (imagecodecs' bcn decoder)."""
    pw, ph = -(-width // 4) * 4, -(-height // 4) * 4
    out = imagecodecs.bcn_decode(data, 7, shape=(ph, pw, 4))
    return np.ascontiguousarray(out[:height, :width])
