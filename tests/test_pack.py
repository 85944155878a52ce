"""ORM packing (R occlusion, G roughness, B metallic) from files, folders and glTF materials."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from iblkit.cache import Cache
from iblkit.errors import InputError, UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.batch import process_path
from iblkit.texture.gltf import gltf_images
from iblkit.texture.gltf_roles import single_channel_roles
from iblkit.texture.pack import PackInput, channel_of, orm_name, pack_orm, packed_image
from reference import mips_ref as ref
from test_texture import pattern, t2d, write_png


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


def maps(tmp_path: Path, h: int = 24, w: int = 32) -> dict[str, Path]:
    grey = {k: np.ascontiguousarray(pattern(h, w, 1, seed=s)[..., 0])
            for k, s in (("ao", 1), ("roughness", 2), ("metallic", 3))}
    return {k: write_png(tmp_path / f"rock_{k}.png", v) for k, v in grey.items()}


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


def _cli(argv):
    from iblkit.cli import texture as cli_texture
    from iblkit.cli import textures as cli_textures

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cli_texture.register(sub)
    cli_textures.register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_texture_pack_by_file_names(tmp_path, capsys):
    m = maps(tmp_path)
    assert _cli(["texture", "--pack", "orm", str(m["metallic"]), str(m["ao"]),
                 str(m["roughness"]), "-o", str(tmp_path / "o"), "--json"]) == 0
    (res,) = json.loads(capsys.readouterr().out)["results"]
    assert Path(res["output"]).name == "rock_orm.ktx2" and res["vk_format"] == "BC7_UNORM_BLOCK"
    with pytest.raises(UsageError, match="neither occlusion"):
        _cli(["texture", "--pack", "orm", str(write_png(tmp_path / "x.png", pattern(4, 4)))])
    with pytest.raises(UsageError, match="--role is required"):
        _cli(["texture", str(m["ao"])])


def test_cli_textures_folder_pack(tmp_path, capsys):
    folder = tmp_path / "set"
    folder.mkdir()
    maps(folder)
    write_png(folder / "rock_basecolor.png", pattern(24, 32))
    write_png(folder / "tree_ao.png", pattern(8, 8, 1)[..., 0].copy())  # no partner: stays
    assert _cli(["textures", str(folder), "--pack", "orm", "--json", "-o",
                 str(tmp_path / "o")]) == 0
    results = json.loads(capsys.readouterr().out)["results"]
    got = sorted((Path(r["output"]).name, r["vk_format"]) for r in results)
    assert got == [("rock_basecolor.ktx2", "BC7_SRGB_BLOCK"), ("rock_orm.ktx2", "BC7_UNORM_BLOCK"),
                   ("tree_ao.ktx2", "BC4_UNORM_BLOCK")]


def gltf_with_separate_maps(tmp_path: Path) -> Path:
    write_png(tmp_path / "base.png", pattern(16, 16))
    write_png(tmp_path / "occ.png", pattern(16, 16, 1)[..., 0].copy())
    write_png(tmp_path / "mr.png", pattern(16, 16, 3, seed=8))
    doc = {
        "asset": {"version": "2.0"},
        "images": [{"uri": "base.png"}, {"uri": "occ.png"}, {"uri": "mr.png"}],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}],
        "materials": [{
            "name": "Rock Mat",
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                     "metallicRoughnessTexture": {"index": 2}},
            "occlusionTexture": {"index": 1},
        }],
    }
    path = tmp_path / "model.gltf"
    path.write_text(json.dumps(doc))
    return path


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


def test_cli_textures_gltf_pack(tmp_path, capsys):
    path = gltf_with_separate_maps(tmp_path)
    assert _cli(["textures", str(path), "--pack", "orm", "--json", "-o",
                 str(tmp_path / "o")]) == 0
    results = json.loads(capsys.readouterr().out)["results"]
    assert sorted(Path(r["output"]).name for r in results) == ["Rock_Mat_orm.ktx2", "base.ktx2"]
    orm = next(r for r in results if r["output"].endswith("_orm.ktx2"))
    got = t2d(read_ktx2(Path(orm["output"])).levels[0], 16, 16, "bc7")
    occ = pattern(16, 16, 1)[..., 0]
    mr = pattern(16, 16, 3, seed=8)
    assert ref.psnr(occ, got[..., 0]) > 30 and ref.psnr(mr[..., 1:], got[..., 1:3]) > 30


def test_folder_pack_size_error_comes_before_any_output(tmp_path):
    folder = tmp_path / "set"
    folder.mkdir()
    m = maps(folder)
    write_png(m["metallic"], pattern(8, 8, 1)[..., 0].copy())  # 8x8 against 32x24
    write_png(folder / "rock_basecolor.png", pattern(24, 32))
    with pytest.raises(InputError, match="differ in size"):
        _cli(["textures", str(folder), "--pack", "orm", "-o", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()
