"""ORM packing (R occlusion, G roughness, B metallic) from files, folders and glTF materials."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import iblkit.texture.pack as pack_mod
from helpers import gltf_with_separate_maps, pattern, t2d, write_png
from helpers import orm_maps as maps
from iblkit.cache import Cache
from iblkit.errors import InputError, UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.batch import process_path
from iblkit.texture.gltf import gltf_images
from iblkit.texture.gltf_roles import single_channel_roles
from iblkit.texture.options import TextureOptions
from iblkit.texture.pack import PackInput, channel_of, orm_name, pack_orm, packed_image
from reference import mips_ref as ref


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


def decoded_base(res) -> np.ndarray:
    tex = read_ktx2(res.output)
    assert tex.vk_format.name == "BC7_UNORM_BLOCK"
    return t2d(tex.levels[0], tex.width, tex.height, "bc7")


def test_pack_orm_puts_each_map_in_its_channel(tmp_path, cache):
    m = maps(tmp_path)
    res = pack_orm(m["ao"], m["roughness"], m["metallic"], output_dir=tmp_path / "o", cache=cache)
    assert res.output.name == "rock_orm.ktx2" and res.role == "linear"
    got = decoded_base(res)
    stacked = np.stack([np.asarray(Image.open(m[k])) for k in ("ao", "roughness", "metallic")],
                       axis=2)
    want = ref.quantize(ref.linear_chain(stacked / 255.0)[0])
    for c in range(3):
        assert ref.psnr(want[..., c], got[..., c]) > 35
    # channels are not mixed up: each decoded channel is closest to its own source
    for c in range(3):
        errs = [np.mean((want[..., k].astype(float) - got[..., c]) ** 2) for k in range(3)]
        assert int(np.argmin(errs)) == c
    assert pack_orm(m["ao"], m["roughness"], m["metallic"], cache=cache).cache_hit
    assert not pack_orm(m["roughness"], m["ao"], m["metallic"], cache=cache).cache_hit


def test_pack_orm_honours_its_options(tmp_path, cache):
    m = maps(tmp_path)
    opts = TextureOptions(preset="fast", mips=False, zstd=3, max_size=8)
    res = pack_orm(m["ao"], m["roughness"], m["metallic"], opts, cache=cache)
    assert res.levels == 1 and max(res.width, res.height) <= 8
    assert res.supercompression == "zstd"
    rec = json.loads(bytes(read_ktx2(res.output).key_values["iblkit.recipe"]))
    assert (rec["preset"], rec["max_size"], rec["mips"], rec["zstd"]) == ("fast", 8, False, 3)
    assert pack_orm(m["ao"], m["roughness"], m["metallic"], options=opts, cache=cache).cache_hit


def test_missing_occlusion_is_one_and_missing_both_is_an_error(tmp_path, cache):
    m = maps(tmp_path)
    inputs = {"occlusion": None, "roughness": PackInput(m["roughness"]),
              "metallic": PackInput(m["metallic"])}
    img, _ = packed_image(inputs, Path("x"))
    assert np.all(img.pixels[..., 0] == 255) and img.pixels.dtype == np.uint8
    res = pack_orm(None, m["roughness"], m["metallic"], cache=cache)
    assert np.all(decoded_base(res)[..., 0] >= 250)  # BC7 is lossy, even on a flat channel
    only_metal, _ = packed_image({**inputs, "roughness": None}, Path("x"))
    assert np.all(only_metal.pixels[..., :2] == 255)
    with pytest.raises(UsageError, match="both are missing"):
        pack_orm(m["ao"], None, None, cache=cache)


def test_aspect_ratios_that_differ_name_both_files(tmp_path, cache):
    m = maps(tmp_path)
    small = write_png(tmp_path / "small_metallic.png", pattern(8, 8, 1)[..., 0].copy())
    with pytest.raises(InputError) as exc:
        pack_orm(m["ao"], m["roughness"], small, output_dir=tmp_path / "o", cache=cache)
    text = str(exc.value)
    assert str(m["ao"]) in text and str(small) in text and "32x24" in text and "8x8" in text
    assert "aspect ratios differ" in text
    assert not (tmp_path / "o").exists()


def test_mixed_sizes_are_resampled_to_the_largest(tmp_path, cache, monkeypatch):
    """A 16×12 roughness and a 1×1 metallic beside a 32×24 occlusion: the roughness is
    resampled as linear data (the reference's float64 filter), the constant map broadcast
    without any filtering, and the result and the cache entry say so."""
    m = maps(tmp_path)
    rough = np.ascontiguousarray(pattern(12, 16, 1, seed=4)[..., 0])
    small = write_png(tmp_path / "rock_roughness.png", rough)
    metal = write_png(tmp_path / "rock_metallic.png", np.full((1, 1), 77, np.uint8))
    filtered = []
    original = pack_mod.mips.resampled

    def spy(src, width, height, **kw):
        filtered.append((src.height, src.width))
        return original(src, width, height, **kw)

    monkeypatch.setattr(pack_mod.mips, "resampled", spy)
    inputs = {"occlusion": PackInput(m["ao"]), "roughness": PackInput(small),
              "metallic": PackInput(metal)}
    img, resampled = packed_image(inputs, Path("x"))
    assert filtered == [(12, 16)]  # only the roughness: the constant map costs no filter
    assert resampled == {"roughness": [16, 12], "metallic": [1, 1]}
    assert img.pixels.shape == (24, 32, 3)
    want = ref.quantize(np.clip(ref.resize(rough[..., None] / 255.0, 32, 24), 0, 1))[..., 0]
    assert np.abs(img.pixels[..., 1].astype(int) - want).max() <= 1
    assert np.all(img.pixels[..., 2] == 77)
    np.testing.assert_array_equal(img.pixels[..., 0], np.asarray(Image.open(m["ao"])))

    monkeypatch.setattr(pack_mod.mips, "resample", original)
    res = pack_orm(m["ao"], small, metal, output_dir=tmp_path / "o", cache=cache)
    assert (res.width, res.height) == (32, 24)
    assert res.notes == ["metallic resampled from 1×1", "roughness resampled from 16×12"]
    assert np.abs(decoded_base(res)[..., 2].astype(int) - 77).max() <= 2
    hit = pack_orm(m["ao"], small, metal, cache=cache)
    assert hit.cache_hit and hit.notes == res.notes
    meta = json.loads(bytes(read_ktx2(res.output).key_values["iblkit.recipe"]))
    assert meta["resampled"] == {"roughness": [16, 12], "metallic": [1, 1]}


def test_mixed_sizes_keep_odd_shapes_and_16_bits(tmp_path, cache):
    """Non-square, non-power-of-two inputs whose aspect agrees within a texel (30×18 and
    5×3; 31×18 is within one texel of 5:3 too); a 16-bit input makes the pack 16-bit."""
    ao = write_png(tmp_path / "t_ao.png", pattern(18, 30, 1)[..., 0].astype(np.uint16) * 257)
    rough = write_png(tmp_path / "t_roughness.png", pattern(3, 5, 1, seed=2)[..., 0].copy())
    img, resampled = packed_image({"occlusion": PackInput(ao), "roughness": PackInput(rough),
                                   "metallic": None}, Path("x"))
    assert img.pixels.shape == (18, 30, 3) and img.pixels.dtype == np.uint16
    assert resampled == {"roughness": [5, 3]} and np.all(img.pixels[..., 2] == 65535)
    wide = write_png(tmp_path / "w_ao.png", pattern(18, 31, 1)[..., 0].copy())
    res = pack_orm(wide, rough, None, cache=cache)
    assert res.notes == ["roughness resampled from 5×3"]
    meta = json.loads(bytes(read_ktx2(res.output).key_values["iblkit.recipe"]))
    assert meta["source_size"] == [31, 18] and (res.width, res.height) == (32, 20)  # ×4 base


def test_the_table_says_what_was_resampled(tmp_path, capsys):
    from iblkit.cli import main

    m = maps(tmp_path)
    write_png(tmp_path / "rock_metallic.png", np.full((16, 16), 200, np.uint8))
    args = ["texture", "--pack", "orm", str(m["ao"]), str(m["roughness"]),
            str(tmp_path / "rock_metallic.png"), "-o", str(tmp_path / "o")]
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["results"][0]["notes"] == ["metallic resampled from 16×16"]
    assert main(args) == 0
    assert "metallic resampled from 16×16" in capsys.readouterr().out


def test_pack_input_channels_of_a_metallic_roughness_image(tmp_path, cache):
    mr = pattern(16, 16, 3, seed=5)
    src = write_png(tmp_path / "mr.png", mr)
    res = pack_orm(None, PackInput(src, 1), PackInput(src, 2), cache=cache)
    got = decoded_base(res)
    assert ref.psnr(mr[..., 1:], got[..., 1:3]) > 35
    with pytest.raises(InputError, match="channel 3"):
        pack_orm(None, PackInput(src, 3), None, cache=cache)


def test_names():
    assert channel_of("rock_AO.png") == "occlusion"
    assert channel_of("ceramic_ambient_occlusion.png") == "occlusion"
    assert channel_of("x-Rough.jpg") == "roughness" and channel_of("t_metalness.png") == "metallic"
    assert channel_of("albedo.png") is None
    assert orm_name("ceramic_small_diamond_ambient_occlusion.png") == "ceramic_small_diamond_orm"


def test_gltf_occlusion_only_image_is_a_mask(tmp_path):
    path = gltf_with_separate_maps(tmp_path)
    images, _ = gltf_images(path)
    assert [(i.image_index, i.role) for i in images] == [(0, "color"), (2, "linear"),
                                                         (1, "linear")]
    refined = single_channel_roles(path, images)
    assert [(i.image_index, i.role) for i in refined] == [(0, "color"), (2, "linear"),
                                                          (1, "mask")]
    results, _ = process_path(path, cache=Cache(tmp_path / "c"))
    assert [r.vk_format for r in results] == ["BC7_SRGB_BLOCK", "BC7_UNORM_BLOCK",
                                              "BC4_UNORM_BLOCK"]
