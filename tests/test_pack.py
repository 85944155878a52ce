"""ORM packing (R occlusion, G roughness, B metallic) from files, folders and glTF materials."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers import gltf_with_separate_maps, pattern, t2d, write_png
from helpers import orm_maps as maps
from iblkit.cache import Cache
from iblkit.errors import InputError, UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.batch import process_path
from iblkit.texture.gltf import gltf_images
from iblkit.texture.gltf_roles import single_channel_roles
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


def test_missing_occlusion_is_one_and_missing_both_is_an_error(tmp_path, cache):
    m = maps(tmp_path)
    inputs = {"occlusion": None, "roughness": PackInput(m["roughness"]),
              "metallic": PackInput(m["metallic"])}
    img = packed_image(inputs, Path("x"))
    assert np.all(img.pixels[..., 0] == 255) and img.pixels.dtype == np.uint8
    res = pack_orm(None, m["roughness"], m["metallic"], cache=cache)
    assert np.all(decoded_base(res)[..., 0] >= 250)  # BC7 is lossy, even on a flat channel
    only_metal = packed_image({**inputs, "roughness": None}, Path("x"))
    assert np.all(only_metal.pixels[..., :2] == 255)
    with pytest.raises(UsageError, match="both are missing"):
        pack_orm(m["ao"], None, None, cache=cache)


def test_sizes_that_differ_name_both_files(tmp_path, cache):
    m = maps(tmp_path)
    small = write_png(tmp_path / "small_metallic.png", pattern(8, 8, 1)[..., 0].copy())
    with pytest.raises(InputError) as exc:
        pack_orm(m["ao"], m["roughness"], small, output_dir=tmp_path / "o", cache=cache)
    text = str(exc.value)
    assert str(m["ao"]) in text and str(small) in text and "32x24" in text and "8x8" in text
    assert not (tmp_path / "o").exists()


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
