"""process_texture / process_textures: KTX2 layout, quality figures, cache, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import iblkit.texture.build as build_mod
import iblkit.texture.process as process_mod
from helpers import pattern, t2d, write_png
from iblkit.cache import Cache
from iblkit.errors import InputError, UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.batch import TextureItem, process_textures
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import Role, process_texture
from reference import mips_ref as ref
from testenv import DATA


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


@pytest.mark.parametrize(("w", "h"), [(1, 1), (3, 5), (1000, 1), (4097, 3)])
def test_odd_sizes_give_full_valid_chains(tmp_path, cache, w, h):
    src = write_png(tmp_path / f"odd_{w}x{h}.png", pattern(h, w))
    res = process_texture(src, "linear", output_dir=tmp_path / "out", cache=cache)
    tex = read_ktx2(res.output)  # strict reader: layout, DFD, level sizes
    sizes = ref.chain_sizes(w, h)
    assert (tex.width, tex.height) == sizes[0] == (res.width, res.height)
    assert len(tex.levels) == len(sizes) == res.levels
    for i, (lw, lh) in enumerate(sizes):
        assert len(tex.levels[i]) == -(-lw // 4) * -(-lh // 4) * 16
    assert res.vk_format == "BC7_UNORM_BLOCK"
    assert res.output == tmp_path / "out" / f"odd_{w}x{h}.ktx2"


def test_color_psnr_recomputed_independently(tmp_path, cache):
    rgba = np.concatenate([pattern(40, 36), pattern(40, 36, 1, seed=5)], axis=2)
    src = write_png(tmp_path / "albedo.png", rgba)
    res = process_texture(src, Role.COLOR, cache=cache)
    tex = read_ktx2(res.output)
    assert res.vk_format == "BC7_SRGB_BLOCK" == tex.vk_format.name
    want = [ref.quantize(lv) for lv in ref.color_chain(rgba.astype(np.float64) / 255)]
    sse_rgb = n_rgb = 0.0
    for i, lv in enumerate(want):
        got = t2d(tex.levels[i], lv.shape[1], lv.shape[0], "bc7")
        if i == 0:
            assert ref.psnr(lv[..., :3], got[..., :3]) == pytest.approx(
                res.quality["psnr_rgb"], abs=0.05
            )
            assert ref.psnr(lv[..., 3], got[..., 3]) == pytest.approx(
                res.quality["psnr_alpha"], abs=0.05
            )
        d = lv[..., :3].astype(np.float64) - got[..., :3]
        sse_rgb, n_rgb = sse_rgb + np.sum(d * d), n_rgb + d.size
    assert 10 * np.log10(255**2 * n_rgb / sse_rgb) == pytest.approx(
        res.quality["psnr_rgb_all"], abs=0.05
    )
    assert res.quality["psnr_rgb"] > 35


def test_normal_map_quality_and_flip(tmp_path, cache):
    rng = np.random.default_rng(7)
    v = rng.normal(size=(32, 32, 3)) * [0.4, 0.4, 0.0] + [0, 0, 1.0]
    v /= np.linalg.norm(v, axis=2, keepdims=True)
    y = v.copy()
    y[..., 1] = -y[..., 1]  # stored DirectX-style
    src = write_png(tmp_path / "rock_normal.png", ref.quantize(y * 0.5 + 0.5))
    res = process_texture(src, "normal", TextureOptions(normal_y="flip"), cache=cache)
    tex = read_ktx2(res.output)
    assert res.vk_format == "BC5_UNORM_BLOCK" and tex.face_count == 1
    texels = ref.quantize(y * 0.5 + 0.5).astype(np.float64) / 255 * 2 - 1
    texels[..., 1] *= -1  # flip back to +Y up
    true = ref.normal_chain(texels)
    base = t2d(tex.levels[0], 32, 32, "bc5")
    xy = base[..., :2].astype(np.float64) / 255 * 2 - 1
    dec = np.concatenate([xy, np.sqrt(np.clip(1 - (xy**2).sum(2, keepdims=True), 0, 1))], 2)
    ang = np.degrees(np.arccos(np.clip((ref.unit(dec) * true[0]).sum(2), -1, 1)))
    assert ang.mean() == pytest.approx(res.quality["angle_mean_deg"], abs=0.02)
    assert res.quality["angle_mean_deg"] < 5.0  # white-noise normals: hard for BC5
    # +Y up after the flip: decoded green follows the true (flipped) y.
    assert np.corrcoef(xy[..., 1].ravel(), true[0][..., 1].ravel())[0, 1] > 0.95


def test_normal_map_given_as_color_is_processed(tmp_path, cache):
    src = write_png(tmp_path / "n.png", np.full((8, 8, 3), (128, 128, 255), np.uint8))
    res = process_texture(src, "color", cache=cache)
    assert res.vk_format == "BC7_SRGB_BLOCK" and res.levels == 4


def test_16_bit_grey_linear_keeps_precision(tmp_path, cache, monkeypatch):
    rng = np.random.default_rng(8)
    u16 = rng.integers(0, 65536, size=(24, 20), dtype=np.uint16)
    src = write_png(tmp_path / "height.png", u16)
    fed = {}
    original = build_mod.encode_levels

    def spy(encoder, levels):
        fed["levels"] = levels
        return original(encoder, levels)

    monkeypatch.setattr(build_mod, "encode_levels", spy)
    res = process_texture(src, "linear", cache=cache)
    want = ref.linear_chain(u16[..., None].astype(np.float64) / 65535)
    for got, w in zip(fed["levels"], want, strict=True):
        q = ref.quantize(w)[..., 0]
        assert np.all(got[..., 0] == got[..., 1]) and np.all(got[..., 3] == 255)
        diff = np.abs(got[..., 0].astype(int) - q)
        assert diff.max() <= 1 and np.mean(diff == 0) > 0.99
    assert res.quality["psnr_rgb"] > 35


def test_corrupt_png_is_input_error(tmp_path, cache):
    good = write_png(tmp_path / "good.png", pattern(32, 32))
    bad = tmp_path / "bad.png"
    bad.write_bytes(good.read_bytes()[:200])
    with pytest.raises(InputError) as err:
        process_texture(bad, "color", cache=cache)
    assert str(bad) in str(err.value)
    with pytest.raises(InputError):
        process_texture(tmp_path / "missing.png", "color", cache=cache)
    with pytest.raises(UsageError):
        process_texture(good, "bogus", cache=cache)
    with pytest.raises(UsageError):
        process_texture(good, "color", TextureOptions(preset="ultra"), cache=cache)


def test_cache_hit_never_decodes(tmp_path, cache, monkeypatch):
    src = write_png(tmp_path / "wall_basecolor.png", pattern(32, 48))
    first = process_texture(src, "color", output_dir=tmp_path / "a", cache=cache)
    assert not first.cache_hit

    def fail(path):
        raise AssertionError("a cache hit must not decode the source")

    monkeypatch.setattr(process_mod, "load_ldr", fail)
    second = process_texture(src, "color", output_dir=tmp_path / "b", cache=cache)
    assert second.cache_hit
    assert second.quality == pytest.approx(first.quality)
    assert second.output.read_bytes() == first.output.read_bytes()
    assert (second.width, second.height, second.levels) == (first.width, first.height, 6)
    # Without an output folder the result is the cache entry itself.
    third = process_texture(src, "color", cache=cache)
    assert third.cache_hit and third.output.parent == cache.root / "textures"
    assert third.output.name.startswith(third.output.name[:32] + "_bc7s_")


def test_recipe_changes_miss(tmp_path, cache):
    src = write_png(tmp_path / "n_normal.png", pattern(16, 16))
    assert not process_texture(src, "normal", cache=cache).cache_hit
    assert process_texture(src, "normal", cache=cache).cache_hit
    flip = TextureOptions(normal_y="flip")
    assert not process_texture(src, "normal", flip, cache=cache).cache_hit
    assert not process_texture(src, "linear", cache=cache).cache_hit
    assert not process_texture(src, "linear", TextureOptions(preset="fast"), cache=cache).cache_hit
    assert not process_texture(src, "normal", cache=cache, use_cache=False).cache_hit
    names = sorted(p.name for p in (cache.root / "textures").glob("*.ktx2"))
    assert len(names) == 4 and len({n.split("_")[0] for n in names}) == 1


def test_process_textures_dedups_and_keeps_order(tmp_path, cache, monkeypatch):
    a = write_png(tmp_path / "a.png", pattern(16, 16))
    b = tmp_path / "b.png"
    b.write_bytes(a.read_bytes())  # same content, different name
    c = write_png(tmp_path / "c.png", pattern(16, 16, seed=3))
    calls = []
    original = process_mod.build_texture

    def counting(img, role, *args, **kwargs):
        calls.append((img.path.name, role))
        return original(img, role, *args, **kwargs)

    monkeypatch.setattr(process_mod, "build_texture", counting)
    seen = []
    items = [TextureItem(a, Role.COLOR), (b, "color"), (c, "color"), (a, "linear")]
    # threads: the count is kept in this process (test_texture_processes.py: the workers)
    out = process_textures(items, jobs=2, progress=seen.append, output_dir=tmp_path / "o",
                           cache=cache, processes=False)
    assert [r.source for r in out] == [str(a), str(b), str(c), str(a)]
    assert len(calls) == 3 and len(seen) == 4
    assert out[1].output.read_bytes() == out[0].output.read_bytes()
    # a.png is used twice (colour, linear): the output names are made unique.
    assert len({r.output for r in out}) == 4


@pytest.mark.slow
def test_shared_pbr_folder(tmp_path, cache):
    from iblkit.texture.batch import process_path

    folder = DATA.pbr
    results, notes = process_path(folder, options=TextureOptions(normal_y="flip"),
                                  output_dir=tmp_path / "o", cache=cache)
    assert notes == []
    roles = {Path(r.source).stem.removeprefix(f"{DATA.material}_"): r for r in results}
    assert {k: r.role for k, r in roles.items()} == {
        "ambient_occlusion": "mask", "basecolor": "color", "metallic": "mask",
        "normal": "normal", "roughness": "mask",
    }
    for r in results:
        tex = read_ktx2(r.output)
        assert len(tex.levels) == len(ref.chain_sizes(tex.width, tex.height))
    assert roles["basecolor"].quality["psnr_rgb"] > 40
    assert roles["normal"].quality["psnr_rg"] > 35
    assert roles["normal"].quality["angle_mean_deg"] < 2
