"""BC7 / BC5 encoders: block layout, edge replication, determinism, quality (texture2ddecoder)."""

from __future__ import annotations

import ispc_texcomp
import numpy as np
import pytest
import texture2ddecoder

from iblkit.codecs.bc5 import IspcBc5Encoder, QuicktexBc5Encoder, decode_bc5
from iblkit.codecs.bc7 import IspcBc7Encoder, decode_bc7
from iblkit.codecs.encoder import BlockEncoder, block_count, pad_to_blocks
from reference.mips_ref import psnr


def t2d_bc7(data: bytes, w: int, h: int) -> np.ndarray:
    """texture2ddecoder decodes to BGRA; return RGBA of the padded block area."""
    out = np.frombuffer(texture2ddecoder.decode_bc7(data, w, h), np.uint8).reshape(h, w, 4)
    return out[..., [2, 1, 0, 3]]


def t2d_bc5(data: bytes, w: int, h: int) -> np.ndarray:
    out = np.frombuffer(texture2ddecoder.decode_bc5(data, w, h), np.uint8).reshape(h, w, 4)
    return out[..., [2, 1]]


def smooth_image(h: int, w: int, seed: int = 0) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    rng = np.random.default_rng(seed)
    img = np.stack(
        [128 + 100 * np.sin(x / 9 + p) * np.cos(y / 13 + 2 * p) for p in rng.random(4)], axis=2
    )
    img[..., 3] = 255
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def test_pad_replicates_edges():
    img = np.arange(5 * 6 * 4, dtype=np.uint8).reshape(5, 6, 4)
    pad = pad_to_blocks(img)
    assert pad.shape == (8, 8, 4)
    np.testing.assert_array_equal(pad[:5, :6], img)
    np.testing.assert_array_equal(pad[5:, :6], np.broadcast_to(img[4], (3, 6, 4)))
    np.testing.assert_array_equal(pad[:5, 6:], np.broadcast_to(img[:, 5:6], (5, 2, 4)))
    assert np.all(pad[5:, 6:] == img[4, 5])


ENCODERS = [
    IspcBc7Encoder("veryfast"),
    IspcBc7Encoder("basic", alpha=True),
    QuicktexBc5Encoder(),
    IspcBc5Encoder(),
]


@pytest.mark.parametrize("enc", ENCODERS, ids=lambda e: e.name)
@pytest.mark.parametrize(("h", "w"), [(1, 1), (3, 5), (4, 4), (70, 9)])
def test_block_count_and_size(enc, h, w):
    assert isinstance(enc, BlockEncoder)
    data = enc.encode(smooth_image(h, w))
    assert len(data) == block_count(w, h) * 16 == -(-w // 4) * -(-h // 4) * 16


def test_bc7_edge_blocks_replicate_edge_texels():
    # A 6x5 level: the padded texels of the edge blocks must decode to the edge colours,
    # never to transparent black.
    img = np.zeros((5, 6, 4), np.uint8)
    img[..., 0] = 200
    img[..., 1] = np.arange(6)[None, :] * 40
    img[..., 2] = np.arange(5)[:, None] * 50
    img[..., 3] = 255
    data = IspcBc7Encoder("basic").encode(img)
    full = t2d_bc7(data, 8, 8).astype(int)
    expect = pad_to_blocks(img).astype(int)
    assert np.max(np.abs(full - expect)) <= 12
    assert full[7, 7, 0] > 150 and full[7, 7, 3] == 255


def test_bc5_edge_blocks_replicate_edge_texels():
    img = smooth_image(6, 3)
    for enc in (QuicktexBc5Encoder(), IspcBc5Encoder()):
        full = t2d_bc5(enc.encode(img), 4, 8).astype(int)
        assert np.max(np.abs(full - pad_to_blocks(img)[..., :2].astype(int))) <= 8


def test_strips_equal_one_whole_image_call():
    img = smooth_image(300, 200)  # several strips, ragged last strip
    data = IspcBc7Encoder("fast").encode(img)
    pad = pad_to_blocks(img)
    whole = ispc_texcomp.compress_blocks_bc7(
        ispc_texcomp.RGBASurface(pad.tobytes(), pad.shape[1], pad.shape[0]),
        ispc_texcomp.BC7EncSettings.from_profile("fast"),
    )
    assert data == whole
    assert IspcBc7Encoder("fast").encode(img) == data  # deterministic


@pytest.mark.parametrize("profile", ["veryfast", "basic", "slow"])
def test_bc7_quality_and_decoders_agree(profile):
    img = smooth_image(64, 64)
    data = IspcBc7Encoder(profile).encode(img)
    ours = decode_bc7(data, 64, 64)
    theirs = t2d_bc7(data, 64, 64)
    np.testing.assert_array_equal(ours, theirs)  # imagecodecs vs texture2ddecoder
    assert psnr(img[..., :3], theirs[..., :3]) > 40
    assert np.all(theirs[..., 3] >= 254)  # mode-6 p-bits: see iblkit.codecs.bc7


def test_bc7_alpha_profile_keeps_alpha():
    img = smooth_image(32, 32)
    img[..., 3] = np.linspace(0, 255, 32).astype(np.uint8)[None, :]
    dec = t2d_bc7(IspcBc7Encoder("basic", alpha=True).encode(img), 32, 32)
    assert psnr(img[..., 3], dec[..., 3]) > 40
    opaque = t2d_bc7(IspcBc7Encoder("basic").encode(img), 32, 32)
    assert np.all(opaque[..., 3] >= 254)  # RGB profiles ignore the source alpha


@pytest.mark.parametrize("enc", [QuicktexBc5Encoder(), IspcBc5Encoder()], ids=lambda e: e.name)
def test_bc5_reads_red_and_green(enc):
    img = smooth_image(32, 48)
    data = enc.encode(img)
    theirs = t2d_bc5(data, 48, 32)
    np.testing.assert_array_equal(decode_bc5(data, 48, 32), theirs)
    assert psnr(img[..., :2], theirs) > 38
    # B and A do not influence the blocks.
    other = img.copy()
    other[..., 2:] = 7
    assert enc.encode(other) == data


def test_bad_profile_rejected_early():
    with pytest.raises((ValueError, KeyError, TypeError, RuntimeError)):
        IspcBc7Encoder("nonsense")
