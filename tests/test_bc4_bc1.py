"""BC4 (mask role) and BC1 (--format bc1): decoders, encoder quality, the pipeline's output."""

from __future__ import annotations

import imagecodecs
import ispc_texcomp
import numpy as np
import pytest
import quicktex
import texture2ddecoder
from quicktex.s3tc.bc4 import BC4Encoder

from helpers import KTX_TOOL, assert_info_agrees, pattern, validate, write_png
from iblkit.cache import Cache
from iblkit.codecs.bc4 import Bc4Encoder, palette
from iblkit.errors import InputError, UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import Role, process_texture
from reference import mips_ref as ref


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


def t2d_bc4(data: bytes, w: int, h: int) -> np.ndarray:
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    out = np.frombuffer(texture2ddecoder.decode_bc4(data, pw, ph), np.uint8).reshape(ph, pw, 4)
    return out[:h, :w, 2]  # BGRA out: red in byte 2


def t2d_bc1(data: bytes, w: int, h: int) -> np.ndarray:
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    out = np.frombuffer(texture2ddecoder.decode_bc1(data, pw, ph), np.uint8).reshape(ph, pw, 4)
    return out[:h, :w][..., [2, 1, 0, 3]]


def grey_cases() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(4)
    y, x = np.mgrid[0:64, 0:64]
    return {
        "noise": rng.integers(0, 256, (64, 64)).astype(np.uint8),
        "gradient": np.round(40 + x * 0.7 + y * 0.3).astype(np.uint8),
        "edges": np.where((x // 5 + y // 3) % 2, 20, 230).astype(np.uint8),
        "smooth_noise": np.clip(128 + 70 * np.sin(x / 6) * np.cos(y / 9)
                                + rng.normal(0, 5, (64, 64)), 0, 255).astype(np.uint8),
        "near_flat": (100 + rng.integers(-2, 3, (64, 64))).astype(np.uint8),
        "extremes": rng.choice([0, 1, 254, 255, 128], (64, 64)).astype(np.uint8),
    }


def block_sse(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = (a.astype(np.int64) - b).reshape(a.shape[0] // 4, 4, a.shape[1] // 4, 4)
    return (d * d).sum(axis=(1, 3)).ravel()


def test_bc4_palette_equals_both_independent_decoders():
    """Every (e0, e1) pair, every index: the palette the search uses is what they decode."""
    e0, e1 = (v.ravel() for v in np.meshgrid(np.arange(256), np.arange(256), indexing="ij"))
    bits = sum(k % 8 << (3 * k) for k in range(16))  # texel k takes index k mod 8
    blocks = np.zeros((e0.size, 8), np.uint8)
    blocks[:, 0], blocks[:, 1] = e0, e1
    blocks[:, 2:] = np.frombuffer(bits.to_bytes(6, "little"), np.uint8)
    size = 256 * 4
    data = blocks.tobytes()
    for decoded in (imagecodecs.bcn_decode(data, 4, shape=(size, size)), t2d_bc4(data, size, size)):
        texels = decoded.reshape(256, 4, 256, 4).transpose(0, 2, 1, 3).reshape(-1, 16)
        assert np.array_equal(texels[:, :8], palette(e0, e1))


@pytest.mark.parametrize("case", sorted(grey_cases()))
def test_bc4_never_worse_than_quicktex_or_ispc_on_any_block(case):
    g = grey_cases()[case]
    h, w = g.shape
    rgba = np.ascontiguousarray(np.repeat(g[..., None], 4, axis=2))
    ours = t2d_bc4(Bc4Encoder().encode(rgba), w, h)
    raw = quicktex.RawTexture.frombytes(rgba.tobytes(), w, h)
    qt = t2d_bc4(BC4Encoder(0).encode(raw).tobytes(), w, h)
    surface = ispc_texcomp.RGBASurface(g.tobytes(), w, h, w)
    ispc = t2d_bc4(ispc_texcomp.compress_blocks_bc4(surface), w, h)
    mine = block_sse(g, ours)
    assert np.all(mine <= block_sse(g, qt)) and np.all(mine <= block_sse(g, ispc))
    if case == "noise":  # where the searches differ, the refinement must pay off
        assert mine.sum() < 0.9 * min(block_sse(g, qt).sum(), block_sse(g, ispc).sum())


def test_bc4_encoder_is_deterministic_and_pads_by_replication():
    g = grey_cases()["smooth_noise"][:13, :10]
    rgba = np.ascontiguousarray(np.repeat(g[..., None], 4, axis=2))
    a, b = Bc4Encoder().encode(rgba), Bc4Encoder().encode(rgba)
    assert a == b and len(a) == 4 * 3 * 8
    padded = np.pad(g, ((0, 3), (0, 2)), mode="edge")
    assert np.array_equal(t2d_bc4(a, 12, 16)[:13, :10], t2d_bc4(
        Bc4Encoder().encode(np.repeat(padded[..., None], 4, axis=2)), 12, 16)[:13, :10])


def test_mask_role_writes_bc4_with_linear_mips_and_true_psnr(tmp_path, cache):
    g = grey_cases()["smooth_noise"][:, :40]
    src = write_png(tmp_path / "rock_roughness.png", g)
    res = process_texture(src, "mask", output_dir=tmp_path / "o", cache=cache)
    tex = read_ktx2(res.output)
    assert res.vk_format == "BC4_UNORM_BLOCK" == tex.vk_format.name
    want = [ref.quantize(lv)[..., 0] for lv in ref.linear_chain(g[..., None] / 255.0)]
    assert [lv.shape[::-1] for lv in want] == [tex.level_extent(i) for i in range(tex.level_count)]
    sse = n = 0.0
    for i, lv in enumerate(want):
        got = t2d_bc4(tex.levels[i], lv.shape[1], lv.shape[0])
        if i == 0:
            assert ref.psnr(lv, got) == pytest.approx(res.quality["psnr_r"], abs=0.05)
        d = lv.astype(np.float64) - got
        sse, n = sse + np.sum(d * d), n + d.size
    assert 10 * np.log10(255**2 * n / sse) == pytest.approx(res.quality["psnr_r_all"], abs=0.05)
    assert res.bytes < process_texture(src, "linear", cache=cache).bytes  # 8-byte blocks
    if KTX_TOOL.is_file():
        validate(res.output)
        assert_info_agrees(res.output)


def test_mask_role_reads_red_of_a_colour_file(tmp_path, cache, caplog):
    rgb = pattern(16, 16, 3)
    grey = write_png(tmp_path / "grey.png", np.ascontiguousarray(rgb[..., 0]))
    colour = write_png(tmp_path / "colour.png", rgb)
    a = read_ktx2(process_texture(grey, "mask", cache=cache).output)
    b = read_ktx2(process_texture(colour, "mask", cache=cache).output)
    assert a.levels == b.levels
    assert "red channel only" in caplog.text


@pytest.mark.parametrize("role", ["color", "linear"])
def test_bc1_opaque_output_and_bc7_comparison(tmp_path, cache, role):
    rgb = pattern(36, 28, 3, seed=2)
    src = write_png(tmp_path / "base.png", rgb)
    res = process_texture(src, role, TextureOptions(format="bc1"), output_dir=tmp_path / "o",
                          cache=cache)
    tex = read_ktx2(res.output)
    want = "BC1_RGB_SRGB_BLOCK" if role == "color" else "BC1_RGB_UNORM_BLOCK"
    assert res.vk_format == want == tex.vk_format.name
    for i, level in enumerate(tex.levels):
        w, h = tex.level_extent(i)
        ours = imagecodecs.bcn_decode(level, 1, shape=(-(-h // 4) * 4, -(-w // 4) * 4, 4))
        theirs = t2d_bc1(level, -(-w // 4) * 4, -(-h // 4) * 4)
        # BC1 decoders round the 1/3 and 2/3 entries differently: at most one step apart
        assert np.abs(ours.astype(int) - theirs).max() <= 1
        assert np.all(ours[..., 3] == 255) and np.all(theirs[..., 3] == 255)  # never transparent
    base = imagecodecs.bcn_decode(tex.levels[0], 1, shape=(36, 28, 4))[..., :3]
    chain = ref.linear_chain(rgb / 255.0) if role == "linear" else ref.color_chain(
        np.concatenate([rgb, np.full((36, 28, 1), 255)], axis=2) / 255.0)
    assert ref.psnr(ref.quantize(chain[0])[..., :3], base) == pytest.approx(
        res.quality["psnr_rgb"], abs=0.05)
    assert res.quality["bc7_psnr_rgb"] > res.quality["psnr_rgb"]
    bc7 = process_texture(src, role, cache=cache)
    assert bc7.quality["psnr_rgb"] == pytest.approx(res.quality["bc7_psnr_rgb"], abs=1e-9)
    assert res.bytes < bc7.bytes
    if KTX_TOOL.is_file():
        validate(res.output)
        assert_info_agrees(res.output)


def test_bc1_rejects_alpha_and_wrong_roles(tmp_path, cache):
    rgba = np.concatenate([pattern(8, 8, 3), pattern(8, 8, 1, seed=9)], axis=2)
    src = write_png(tmp_path / "cutout.png", rgba)
    with pytest.raises(InputError, match="transparent texels"):
        process_texture(src, "color", TextureOptions(format="bc1"), output_dir=tmp_path / "o",
                        cache=cache)
    assert not (tmp_path / "o").exists()
    for role in ("normal", "mask"):
        with pytest.raises(UsageError, match="color and linear roles"):
            process_texture(src, role, TextureOptions(format="bc1"), cache=cache)
    with pytest.raises(UsageError, match="unknown format"):
        process_texture(src, Role.COLOR, TextureOptions(format="bc3"), cache=cache)


# How far (8-bit steps) a driver's interpolated BC1/BC4 entries may lie from imagecodecs' on
# narrow ramps (rounding alone; wide BC4 ramps: check_bc4_ramps).
DRIVER_STEPS = 2.0


def _driver_decode(ctx, data: bytes, w: int, h: int, fmt: str, block_bytes: int) -> np.ndarray:
    """The Vulkan driver's own decode (textureLoad), as (h, w, 4) float32."""
    import wgpu

    from iblkit.gpu.kernels import record_pass
    from iblkit.gpu.resources import bind, empty_buffer, read_buffer, uniform_from

    tex = ctx.device.create_texture(
        size=(w, h, 1), format=fmt,
        usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
    ctx.queue.write_texture({"texture": tex, "mip_level": 0, "origin": (0, 0, 0)}, data,
                            {"offset": 0, "bytes_per_row": w // 4 * block_bytes,
                             "rows_per_image": h // 4}, (w, h, 1))
    pipe = ctx.pipeline("bc6h_probe")  # a generic textureLoad probe
    out = empty_buffer(ctx, w * h * 16)
    group = bind(ctx, pipe, {0: uniform_from(ctx, w, h, 0, 0), 1: tex.create_view(), 2: out})
    enc = ctx.device.create_command_encoder()
    record_pass(enc, pipe, group, (-(-w // 8), -(-h // 8), 1))
    ctx.queue.submit([enc.finish()])
    return np.frombuffer(read_buffer(ctx, out), np.float32).reshape(h, w, 4)


def check_bc4_ramps(texels: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> None:
    """Assert what the format fixes about a decoder's (N, 8) BC4 entries of endpoints e0, e1.

    The Khronos Data Format Specification (RGTC) fixes the endpoints, and 0 and 1 for codes 6
    and 7 of the six-entry mode, exactly; the interpolated entries are the weighted means
    (6 e0 + e1) / 7 ... or (4 e0 + e1) / 5 ..., which D3D lets hardware compute at its own
    precision (lavapipe's fixed point lands 1.6 steps off; NVIDIA's landed up to 7.49
    steps from the truncating palette on an H200, 2026-12-24). Whatever the precision, each
    entry must stay nearer its own weighted mean than its neighbours' (else an index would
    mean another entry): within half the spacing of the ramp, or DRIVER_STEPS on narrow
    ramps; and the ramp stays between its endpoints, in order. Swapped entries, a wrong mode
    or a wrong index layout break this.
    """
    e0, e1 = e0.astype(np.float64), e1.astype(np.float64)
    assert np.array_equal(np.round(texels[:, :2]), np.stack([e0, e1], 1)), "endpoints"
    eight = e0 > e1
    assert np.all(texels[~eight, 6] == 0) and np.all(texels[~eight, 7] == 255), "0 and 255"
    lo, hi = np.minimum(e0, e1), np.maximum(e0, e1)
    spacing = (hi - lo) / np.where(eight, 7, 5)
    for code in range(2, 8):
        inner = eight | (code < 6)
        mean = e0 + (e1 - e0) * (code - 1) / np.where(eight, 7, 5)
        over = inner & (np.abs(texels[:, code] - mean) > np.maximum(DRIVER_STEPS, spacing / 2)
                        + 1e-3)
        if over.any():  # the worst one, for the driver's record
            w = int(np.argmax(np.where(over, np.abs(texels[:, code] - mean), -1)))
            raise AssertionError(f"code {code} of e0={e0[w]:.0f} e1={e1[w]:.0f} decodes to "
                                 f"{texels[w, code]:.3f}, its weighted mean is {mean[w]:.3f} "
                                 f"({int(over.sum())} entries off their own)")
        t = texels[inner, code]
        assert np.all((t >= lo[inner] - 1e-3) & (t <= hi[inner] + 1e-3)), code
    ramp = np.concatenate([texels[:, :1], texels[:, 2:8], texels[:, 1:2]], axis=1)[eight]
    assert np.all(np.diff(ramp, axis=1) * np.sign(e1 - e0)[eight, None] >= -1e-3), "order"
    six = np.concatenate([texels[:, :1], texels[:, 2:6], texels[:, 1:2]], axis=1)[~eight]
    assert np.all(np.diff(six, axis=1) >= -1e-3), "order (six entries)"


def _all_pairs() -> tuple[np.ndarray, np.ndarray]:
    return tuple(v.ravel() for v in np.meshgrid(np.arange(256), np.arange(256), indexing="ij"))


def test_bc4_ramp_check_takes_other_precisions_and_refuses_wrong_entries():
    e0, e1 = _all_pairs()
    exact = palette(e0, e1).astype(np.float64)
    check_bc4_ramps(exact, e0, e1)  # the truncating decoders
    # interpolation weights rounded to 16ths (6.8 steps off on a full ramp) still decode
    # every index as its own entry
    k = np.arange(1, 7)
    coarse = exact.copy()
    coarse[:, 2:] = np.where((e0 > e1)[:, None],
                             e0[:, None] + (e1 - e0)[:, None] * np.round(k / 7 * 16) / 16,
                             exact[:, 2:])
    check_bc4_ramps(coarse, e0, e1)
    swapped = exact.copy()
    swapped[:, [3, 4]] = swapped[:, [4, 3]]  # two entries exchanged
    with pytest.raises(AssertionError):
        check_bc4_ramps(swapped, e0, e1)
    eights = exact.copy()
    eights[:, 2:] = (e0[:, None] * (7 - k) + e1[:, None] * k) // 7  # always the 8-entry mode
    with pytest.raises(AssertionError):
        check_bc4_ramps(eights, e0, e1)


def test_driver_decodes_bc4_within_its_own_palette_entry(ctx):
    if not ctx.has("texture-compression-bc"):
        pytest.skip("adapter lacks texture-compression-bc")
    e0, e1 = _all_pairs()
    bits = sum(k % 8 << (3 * k) for k in range(16))
    blocks = np.zeros((e0.size, 8), np.uint8)
    blocks[:, 0], blocks[:, 1] = e0, e1
    blocks[:, 2:] = np.frombuffer(bits.to_bytes(6, "little"), np.uint8)
    got = _driver_decode(ctx, blocks.tobytes(), 1024, 1024, "bc4-r-unorm", 8)[..., 0] * 255
    texels = got.reshape(256, 4, 256, 4).transpose(0, 2, 1, 3).reshape(-1, 16)[:, :8]
    check_bc4_ramps(texels, e0, e1)  # the palette the encoders search: exact, tested above


def test_driver_samples_iblkit_bc1_and_bc4_like_the_reference(ctx, tmp_path, cache):
    if not ctx.has("texture-compression-bc"):
        pytest.skip("adapter lacks texture-compression-bc")
    src = write_png(tmp_path / "c.png", pattern(32, 32, 3, seed=6))
    bc1 = read_ktx2(process_texture(src, "linear", TextureOptions(format="bc1"),
                                    cache=cache).output)
    got = _driver_decode(ctx, bc1.levels[0], 32, 32, "bc1-rgba-unorm", 8) * 255
    ref_rgba = imagecodecs.bcn_decode(bc1.levels[0], 1, shape=(32, 32, 4)).astype(np.float64)
    assert np.abs(got[..., :3] - ref_rgba[..., :3]).max() <= DRIVER_STEPS + 1e-3
    assert np.all(got[..., 3] == 255)  # opaque through wgpu's RGBA BC1 format too
    bc4 = read_ktx2(process_texture(src, "mask", cache=cache).output)
    got4 = _driver_decode(ctx, bc4.levels[0], 32, 32, "bc4-r-unorm", 8)[..., 0] * 255
    ref4 = imagecodecs.bcn_decode(bc4.levels[0], 4, shape=(32, 32)).astype(np.float64)
    assert np.abs(got4 - ref4).max() <= DRIVER_STEPS + 1e-3
