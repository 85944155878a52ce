"""zstd supercompression of texture and bake outputs: same blocks, smaller files, valid KTX2."""

from __future__ import annotations

import json

import numpy as np
import pytest
import zstandard

from helpers import KTX_TOOL, assert_info_agrees, needs_ktx, pattern, validate, write_png
from iblkit.cache import Cache
from iblkit.errors import UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.batch import process_textures
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import process_texture


def level_index(data: bytes) -> list[tuple[int, int, int]]:
    count = int.from_bytes(data[40:44], "little")
    return [
        tuple(int.from_bytes(data[80 + 24 * i + 8 * k : 88 + 24 * i + 8 * k], "little")
              for k in range(3))
        for i in range(count)
    ]


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


@pytest.mark.parametrize("role", ["color", "linear", "normal"])
def test_zstd_texture_holds_the_same_blocks(tmp_path, cache, role):
    src = write_png(tmp_path / "t.png", pattern(40, 24))
    plain = process_texture(src, role, output_dir=tmp_path / "a", cache=cache)
    packed = process_texture(src, role, TextureOptions(zstd=9), output_dir=tmp_path / "b",
                             cache=cache)
    assert not packed.cache_hit  # the level is part of the recipe digest
    data = packed.output.read_bytes()
    assert int.from_bytes(data[44:48], "little") == 2  # supercompressionScheme zstd
    assert data[64:80] == bytes(16)  # no supercompression global data
    want = read_ktx2(plain.output).levels
    # decoded independently of iblkit's reader: each level is one zstd frame of the blocks
    for (offset, length, raw), level in zip(level_index(data), want, strict=True):
        assert raw == len(level)
        assert zstandard.ZstdDecompressor().decompress(data[offset : offset + length]) == level
    assert read_ktx2(packed.output).levels == want
    stored = sum(length for _, length, _ in level_index(data))
    assert packed.supercompression == "zstd"
    assert packed.zstd_ratio == pytest.approx(sum(map(len, want)) / stored, abs=1e-4)
    assert plain.zstd_ratio is None and plain.supercompression == "none"
    again = process_texture(src, role, TextureOptions(zstd=9), cache=cache)
    assert again.cache_hit and again.zstd_ratio == packed.zstd_ratio
    json.dumps(again.to_dict())


@needs_ktx
def test_zstd_texture_passes_ktx_validate(tmp_path, cache):
    src = write_png(tmp_path / "v.png", pattern(20, 36))
    res = process_texture(src, "color", TextureOptions(zstd=3), output_dir=tmp_path / "o",
                          cache=cache)
    validate(res.output)
    assert_info_agrees(res.output)


@pytest.mark.parametrize("level", [0, 23, -1, 2.5, True, "3"])
def test_bad_zstd_level_is_a_usage_error(tmp_path, cache, level):
    src = write_png(tmp_path / "u.png", pattern(8, 8))
    with pytest.raises(UsageError, match="zstd level"):
        process_texture(src, "color", TextureOptions(zstd=level), output_dir=tmp_path / "o",
                        cache=cache)
    assert not (tmp_path / "o").exists()


def test_process_textures_forwards_zstd(tmp_path, cache):
    a = write_png(tmp_path / "a.png", pattern(8, 8))
    b = write_png(tmp_path / "b.png", pattern(8, 8, seed=2))
    out = process_textures([(a, "color"), (b, "linear")], options=TextureOptions(zstd=4),
                           cache=cache)
    assert [r.supercompression for r in out] == ["zstd", "zstd"]


def test_bake_zstd_products(ctx, tmp_path):
    from helpers import SMALL, write_exr
    from iblkit.ibl.bake import BakeRecipe, bake_environment

    env = write_exr(tmp_path / "e.exr", np.random.default_rng(1).random((32, 64, 3)) * 4)
    plain = bake_environment(env, recipe=SMALL, output_dir=tmp_path / "a")
    packed = bake_environment(env, recipe=BakeRecipe(**{**SMALL.__dict__, "zstd": 5}),
                              output_dir=tmp_path / "b")
    # zstd is in the cube and LUT recipes; the alias table is not a KTX2 file and is shared
    assert packed.cache_hits == {"cubemaps": False, "brdf_lut": False, "alias_table": True}
    for name in ("skybox", "irradiance", "prefiltered", "brdf_lut"):
        a, b = read_ktx2(plain.paths[name]), read_ktx2(packed.paths[name])
        assert b.supercompression == 2 and a.supercompression == 0
        assert a.levels == b.levels
        entry = packed.manifest["products"][name]
        assert entry["supercompression"] == "zstd" and entry["zstd_ratio"] > 0
        assert "zstd_ratio" not in plain.manifest["products"][name]
        if KTX_TOOL.is_file():
            validate(packed.paths[name])
            assert_info_agrees(packed.paths[name])
    with pytest.raises(UsageError, match="zstd level"):
        bake_environment(env, recipe=BakeRecipe(**{**SMALL.__dict__, "zstd": 30}))
