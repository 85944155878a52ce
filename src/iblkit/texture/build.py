"""One decoded image → its levels (texture/levels.py) → blocks → quality, with no I/O.

Each step is a stage (``levels``, ``encode``, ``quality``) of the calling thread's clock
(iblkit.timing), when one is active."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import numpy as np

from iblkit.choices import Processor
from iblkit.codecs.bc1 import decode_bc1
from iblkit.codecs.bc4 import decode_bc4
from iblkit.codecs.bc5 import decode_bc5
from iblkit.codecs.bc7 import decode_bc7
from iblkit.codecs.encoder import BlockEncoder, block_count
from iblkit.errors import InputError
from iblkit.io.ldr import LdrImage
from iblkit.texture.alpha import AlphaUse, keep_cutoffs
from iblkit.texture.encoders import block_encoder, color_encoder
from iblkit.texture.formats import encoding_for
from iblkit.texture.levels import (
    Sizes,
    color_levels,
    linear_levels,
    mask_levels,
    normal_levels,
)
from iblkit.texture.options import TextureOptions
from iblkit.texture.quality import channel_quality, color_quality, normal_quality
from iblkit.texture.roles import Role
from iblkit.timing import section

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import GpuBatcher

Built = tuple[list[bytes], list[np.ndarray], dict[str, float]]


def encode_levels(encoder: BlockEncoder, levels: list[np.ndarray]) -> list[bytes]:
    """Each level's blocks; a block count that does not match the level is a bug, raised."""
    out = []
    # GPU block encoders take the whole chain in one submission.
    batch = getattr(encoder, "encode_levels", None)
    with section("encode"):
        encoded = batch(levels) if batch is not None else [encoder.encode(lv) for lv in levels]
    for lv, data in zip(levels, encoded, strict=True):
        expected = block_count(lv.shape[1], lv.shape[0]) * encoder.block_bytes
        if len(data) != expected:  # a wrapper bug must not become a corrupt file
            raise RuntimeError(f"{encoder.name}: {len(data)} bytes for {expected} expected")
        out.append(data)
    return out


def _decode_all(decoder: Callable[[bytes, int, int], np.ndarray], blocks: list[bytes],
                levels: list[np.ndarray]) -> Iterator[np.ndarray]:
    """Each level decoded, one at a time (the quality figures take them in order)."""
    for b, lv in zip(blocks, levels, strict=True):
        yield decoder(b, lv.shape[1], lv.shape[0])


def build_texture(
    img: LdrImage,
    role: Role,
    options: TextureOptions | None = None,
    processor: Processor = "cpu",
    batcher: GpuBatcher | None = None,
    alpha: AlphaUse | None = None,
) -> Built:
    """Encode a decoded image: (blocks per level, uint8 levels fed to the encoder, quality).
    ``processor``: where the BC7/BC5/BC4 block encoders run (a resolved encoder choice,
    texture/encoders.py); ``batcher`` lets the GPU encoders share submissions with other
    textures (same bytes); ``alpha``: the texture's alpha use (texture/alpha.py; default
    ``keep``)."""
    opts = options or TextureOptions()
    use = alpha or AlphaUse()
    preset = opts.preset
    size: Sizes = (opts.max_size, opts.mips)
    codec = encoding_for(role.value, opts.format).codec
    if role is Role.NORMAL:
        with section("levels"):
            levels, true_normals = normal_levels(img, opts.normal_y == "flip", size)
        blocks = encode_levels(block_encoder("bc5", preset, processor, batcher=batcher), levels)
        with section("quality"):
            decoded = _decode_all(decode_bc5, blocks, levels)
            return blocks, levels, normal_quality(levels, decoded, true_normals)
    if role is Role.MASK:
        with section("levels"):
            levels = mask_levels(img, size)
        blocks = encode_levels(block_encoder("bc4", preset, processor, batcher=batcher), levels)
        with section("quality"):
            decoded = _decode_all(decode_bc4, blocks, levels)
            return blocks, levels, channel_quality([lv[..., 0] for lv in levels], decoded)
    keep = use.policy == "keep"
    make = color_levels if role is Role.COLOR else linear_levels
    with section("levels"):
        levels, has_alpha = make(img, size, keep)
    if codec == "bc1":
        if has_alpha:
            raise InputError(img.path, "has transparent texels; BC1 is written opaque (use BC7 "
                             "or --alpha ignore)")
        blocks = encode_levels(block_encoder("bc1", preset), levels)
        # what BC7 would have given on the base level, for the size/quality trade-off
        (bc7_base,) = encode_levels(
            color_encoder(processor, preset, alpha=False, batcher=batcher), levels[:1])
        with section("quality"):
            quality = color_quality(levels, _decode_all(decode_bc1, blocks, levels), alpha=False)
            bc7_decoded = _decode_all(decode_bc7, [bc7_base], levels[:1])
            bc7 = color_quality(levels[:1], bc7_decoded, alpha=False)
            return blocks, levels, {**quality, "bc7_psnr_rgb": bc7["psnr_rgb"]}
    encoder = color_encoder(processor, preset, alpha=has_alpha, exact_alpha=keep,
                            batcher=batcher)
    blocks = encode_levels(encoder, levels)
    repaired = None
    if has_alpha and use.cutoffs:
        with section("encode"):
            blocks, repaired = keep_cutoffs(encoder, levels, blocks, use.cutoffs)
    with section("quality"):
        decoded = _decode_all(decode_bc7, blocks, levels)
        quality = color_quality(levels, decoded, alpha=has_alpha)
    if repaired is not None:  # blocks re-encoded to keep a MASK material's cut-out decisions
        quality["cutoff_blocks"] = float(repaired)
    return blocks, levels, quality
