"""GPU BC5 and BC4 encoders: layout (two independent decoders), quality against quicktex (BC5)
and iblkit's CPU BC4, the search against a numpy reference, determinism."""

from __future__ import annotations

import imagecodecs
import numpy as np
import pytest
import texture2ddecoder

from iblkit.codecs.bc4 import Bc4Encoder
from iblkit.codecs.bc5 import QuicktexBc5Encoder
from iblkit.codecs.bc5_gpu import GpuBc4Encoder, GpuBc5Encoder, encode_bc4_levels, encode_bc5_levels
from iblkit.codecs.encoder import pad_to_blocks
from iblkit.texture.quality import angle_deg, decoded_normals
from reference.mips_ref import psnr


def decode_rg(data: bytes, w: int, h: int) -> np.ndarray:
    ours = imagecodecs.bcn_decode(data, 5, shape=(h, w, 2))
    raw = np.frombuffer(texture2ddecoder.decode_bc5(data, w, h), np.uint8).reshape(h, w, 4)
    np.testing.assert_array_equal(ours, raw[..., [2, 1]])
    return ours


def normal_map(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n] / n
    h = sum(rng.random() * np.sin(f * x * 6.3 + rng.random() * 6) * np.cos(f * y * 5.1)
            for f in (1, 3, 7, 13))
    gy, gx = np.gradient(h * n / 8)
    v = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    img = np.zeros((n, n, 4), np.uint8)
    img[..., :2] = np.round((v[..., :2] * 0.5 + 0.5) * 255)
    img[..., 3] = 255
    return img


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_quality_at_least_quicktex(ctx, seed):
    img = normal_map(64, seed)
    true = decoded_normals(img)
    ours = decode_rg(encode_bc5_levels(ctx, [img])[0], 64, 64)
    ref = decode_rg(QuicktexBc5Encoder().encode(img), 64, 64)
    assert psnr(img[..., :2], ours) >= psnr(img[..., :2], ref)
    assert np.mean(angle_deg(decoded_normals(ours), true)) <= np.mean(
        angle_deg(decoded_normals(ref), true)) + 1e-6


def test_extremes_flat_and_both_bc4_modes(ctx):
    rng = np.random.default_rng(3)
    img = np.zeros((16, 16, 4), np.uint8)
    img[:4, :4, :2] = 77  # flat: exact
    img[4:8, :, 0] = rng.choice([0, 255, 120, 130], (4, 16))  # 0/255 favour the 6-value mode
    img[8:, :, :2] = rng.integers(0, 256, (8, 16, 2))
    data = encode_bc5_levels(ctx, [img])[0]
    dec = decode_rg(data, 16, 16)
    np.testing.assert_array_equal(dec[:4, :4], img[:4, :4, :2])
    red = np.frombuffer(data, np.uint8).reshape(-1, 16)[:, :2]
    assert np.any(red[:, 0] <= red[:, 1]) and np.any(red[:, 0] > red[:, 1])
    np.testing.assert_array_equal(dec[4:8, :, 0] == 0, img[4:8, :, 0] == 0)


def test_deterministic_batched_and_edge_replicated(ctx):
    a, b = normal_map(32, 4), normal_map(12, 5)[:10, :7]
    one = [encode_bc5_levels(ctx, [a])[0], encode_bc5_levels(ctx, [b])[0]]
    assert encode_bc5_levels(ctx, [a, b]) == one
    assert one[1] == encode_bc5_levels(ctx, [pad_to_blocks(b)])[0]
    assert GpuBc5Encoder(ctx).encode(a) == one[0]


def _bc4_reference(x: np.ndarray, radius: int = 4) -> bytes:
    """BC4 block of 16 uint8 values: the search the kernel's comment describes, in numpy
    (every candidate of both modes in the order (mode, e0, e1), the least squared error
    against the exact integer palette, ties to the earliest; indices: nearest entry, lowest
    on ties)."""
    v = x.astype(np.int64)
    mn, mx = int(v.min()), int(v.max())
    mid = v[(v != 0) & (v != 255)]
    mn6, mx6 = (int(mid.min()), int(mid.max())) if mid.size else (255, 0)
    if mn6 > mx6:
        mn6 = mx6

    def palette(e0: int, e1: int) -> np.ndarray:
        i = np.arange(2, 8)
        if e0 > e1:
            rest = (e0 * (8 - i) + e1 * (i - 1)) // 7
        else:
            rest = np.concatenate([(e0 * (6 - i[:4]) + e1 * (i[:4] - 1)) // 5, [0, 255]])
        return np.concatenate([[e0, e1], rest])

    best, ends = None, (mn, mn)
    if mn != mx:
        for mode in (0, 1):
            for a in range(-radius, radius + 1):
                for b in range(-radius, radius + 1):
                    e0 = (mx if mode == 0 else mn6) + a
                    e1 = (mn if mode == 0 else mx6) + b
                    if not (0 <= e0 <= 255 and 0 <= e1 <= 255):
                        continue
                    if (mode == 0) != (e0 > e1):
                        continue
                    cost = int(((palette(e0, e1)[None, :] - v[:, None]) ** 2).min(1).sum())
                    if best is None or cost < best:
                        best, ends = cost, (e0, e1)
    idx = np.argmin((palette(*ends)[None, :] - v[:, None]) ** 2, axis=1)
    bits = ends[0] | ends[1] << 8
    for t, i in enumerate(idx):
        bits |= int(i) << (16 + 3 * t)
    return bits.to_bytes(8, "little")


def _search_types(ctx) -> list[bool]:
    """f16 search (where the device has shader-f16) and f32: the same bytes."""
    return [False] + ([True] if ctx.has("shader-f16") else [])


def test_palette_reciprocals_floor_every_numerator_exactly():
    """The kernel's floor(n * R7), floor(n * R5) in f32 (a correctly rounded product, as
    Vulkan requires) equal n // 7 and n // 5 for every numerator it forms (n <= 7 x 255)."""
    import re

    from iblkit.gpu.kernels import shader_source

    src = shader_source("bc5_encode")
    for name, div in (("R7", 7), ("R5", 5)):
        r = np.float32(re.search(rf"const {name}: f32 = ([0-9.]+);", src).group(1))
        n = np.arange(7 * 255 + 1)
        got = np.floor(n.astype(np.float32) * r).astype(np.int64)
        np.testing.assert_array_equal(got, n // div)


def _search_image() -> np.ndarray:
    """Blocks of every kind the search meets, over several 256-thread workgroups (the kernel
    sorts each workgroup's channels): noise, 0/255 with mid values (the 6-value mode), flat,
    narrow ranges, gradients."""
    rng = np.random.default_rng(21)
    img = rng.integers(0, 256, (64, 80, 4), dtype=np.uint8)
    img[:16, :32, 0] = rng.choice([0, 255, 40, 60], (16, 32))
    img[16:24, :16, :2] = 9
    img[24:40, :, 1] = rng.integers(100, 108, (16, 80))
    y, x = np.mgrid[0:24, 0:80]
    img[40:, :, 0] = (x * 3 + y) % 256
    img[40:, :, 1] = np.clip(128 + (x - 40) * 2 + rng.integers(-3, 4, (24, 80)), 0, 255)
    return img


@pytest.fixture(scope="module")
def search_case() -> tuple[np.ndarray, bytes]:
    img = _search_image()
    want = b"".join(
        _bc4_reference(img[4 * by : 4 * by + 4, 4 * bx : 4 * bx + 4, c].ravel())
        for by in range(16) for bx in range(20) for c in (0, 1))
    return img, want


@pytest.mark.parametrize("fixed_loop", [True, False])
@pytest.mark.parametrize("f16", [False, True])
def test_blocks_are_the_reference_search_for_any_workgroup_size(ctx, f16, fixed_loop,
                                                                 search_case):
    from iblkit.codecs.bc5_gpu import record_bc5
    from iblkit.codecs.gpu_levels import submit_recorded

    if f16 not in _search_types(ctx):
        pytest.skip("no shader-f16 on this device")
    img, want = search_case
    for threads in (16, 64, 256):
        enc = ctx.device.create_command_encoder()
        rec = record_bc5(ctx, enc, [img], threads=threads, f16=f16, fixed_loop=fixed_loop)
        (blocks,) = submit_recorded(ctx, enc, [rec], None).wait()
        assert blocks[0] == want, threads


def _bc4_blocks_of(img: np.ndarray, channel: int) -> bytes:
    h, w = img.shape[:2]
    return b"".join(_bc4_reference(img[4 * by : 4 * by + 4, 4 * bx : 4 * bx + 4, channel].ravel())
                    for by in range(h // 4) for bx in range(w // 4))


@pytest.mark.parametrize("f16", [False, True])
def test_bc4_blocks_are_the_reference_search_for_any_workgroup_size(ctx, f16):
    from iblkit.codecs.bc5_gpu import record_bc5
    from iblkit.codecs.gpu_levels import submit_recorded

    rng = np.random.default_rng(22)
    img = rng.integers(0, 256, (12, 16, 4), dtype=np.uint8)
    img[:4, :8, 0] = rng.choice([0, 255, 40, 60], (4, 8))  # the 6-value mode's extremes
    img[4:8, :4, 0] = 9  # flat
    img[8:, 8:, 0] = rng.integers(100, 108, (4, 8))  # a narrow range
    outs = []
    if f16 not in _search_types(ctx):
        pytest.skip("no shader-f16 on this device")
    for threads in (16, 64):
        enc = ctx.device.create_command_encoder()
        (blocks,) = submit_recorded(
            ctx, enc, [record_bc5(ctx, enc, [img], threads=threads, channels=1, f16=f16)],
            None).wait()
        outs.append(blocks[0])
    assert outs[0] == outs[1] == _bc4_blocks_of(img, 0)  # channel R only, 8 bytes a block
    assert encode_bc4_levels(ctx, [img])[0] == outs[0]


def test_bc4_decodes_alike_and_is_deterministic_batched_and_edge_replicated(ctx):
    rng = np.random.default_rng(6)
    a = rng.integers(0, 256, (20, 28, 4), dtype=np.uint8)
    b = rng.integers(0, 256, (10, 7, 4), dtype=np.uint8)
    one = [encode_bc4_levels(ctx, [a])[0], encode_bc4_levels(ctx, [b])[0]]
    assert encode_bc4_levels(ctx, [a, b]) == one
    assert one[1] == encode_bc4_levels(ctx, [pad_to_blocks(b)])[0]
    assert GpuBc4Encoder(ctx).encode(a) == one[0] and GpuBc4Encoder.block_bytes == 8
    ours = imagecodecs.bcn_decode(one[0], 4, shape=(20, 28))
    raw = np.frombuffer(texture2ddecoder.decode_bc4(one[0], 28, 20), np.uint8).reshape(20, 28, 4)
    np.testing.assert_array_equal(ours, raw[..., 2])


def test_bc4_quality_at_least_the_cpu_search_on_the_shared_maps(ctx):
    """The GPU search (every endpoint pair within 4 of the extremes, both modes) against
    iblkit's CPU BC4 (quicktex's and ispc-texcomp's blocks refined), on the material's
    roughness and ambient occlusion (the subset's 256² or the shared 1024² maps)."""
    from testenv import DATA

    for role in ("roughness", "ambient_occlusion"):
        px = imagecodecs.imread(DATA.pbr_map(role))
        px = px[..., 0] if px.ndim == 3 else px
        grey = (np.round(px / 257.0) if px.dtype == np.uint16 else px).astype(np.uint8)
        rgba = np.zeros((*grey.shape, 4), np.uint8)
        rgba[..., 0] = grey
        h, w = grey.shape
        gpu = imagecodecs.bcn_decode(encode_bc4_levels(ctx, [rgba])[0], 4, shape=(h, w))
        cpu = imagecodecs.bcn_decode(Bc4Encoder().encode(rgba), 4, shape=(h, w))
        assert psnr(grey, gpu) >= psnr(grey, cpu), role


def test_f16_search_only_on_a_gpu_with_shader_f16(ctx):
    """f16 where the device has shader-f16 and is not a CPU driver (lavapipe emulates f16:
    ~80x slower); asking for it without the feature is a usage error."""
    from types import SimpleNamespace

    from iblkit.codecs.bc5_gpu import _pipeline, f16_search
    from iblkit.errors import UsageError

    def fake(features: set[str], kind: str) -> SimpleNamespace:
        return SimpleNamespace(has=lambda f: f in features,
                               info=SimpleNamespace(adapter_type=kind))

    assert f16_search(fake({"shader-f16"}, "DiscreteGPU"))
    assert f16_search(fake({"shader-f16"}, "IntegratedGPU"))
    assert not f16_search(fake({"shader-f16"}, "CPU"))
    assert not f16_search(fake(set(), "DiscreteGPU"))
    with pytest.raises(UsageError, match="shader-f16"):
        _pipeline(fake(set(), "DiscreteGPU"), True, TPB=64, CHANNELS=2)


def test_the_palette_loop_form_follows_the_driver(ctx, monkeypatch):
    """CPU drivers get the fixed palette loop (which they unroll), GPUs each mode's own count;
    the caller may choose either (both give the reference's bytes, above)."""
    from types import SimpleNamespace

    import iblkit.codecs.bc5_gpu as bc5_gpu

    assert bc5_gpu.cpu_driver(SimpleNamespace(info=SimpleNamespace(adapter_type="CPU")))
    for kind in ("DiscreteGPU", "IntegratedGPU"):
        assert not bc5_gpu.cpu_driver(SimpleNamespace(info=SimpleNamespace(adapter_type=kind)))
    seen = []
    real = bc5_gpu._pipeline

    def spy(c, f16, **constants):
        seen.append(constants["FIXED_LOOP"])
        return real(c, f16, **constants)

    monkeypatch.setattr(bc5_gpu, "_pipeline", spy)
    img = normal_map(8, 1)
    for choice in (None, True, False):
        enc = ctx.device.create_command_encoder()
        bc5_gpu.record_bc5(ctx, enc, [img], fixed_loop=choice)
    assert seen == [int(bc5_gpu.cpu_driver(ctx)), 1, 0]
