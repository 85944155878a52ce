"""The alpha policy (texture/alpha.py): keep, ignore, glTF material modes, MASK cut-offs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from helpers import pattern, t2d, write_png
from iblkit.cache import Cache
from iblkit.codecs.bc7 import IspcBc7Encoder, to_blocks
from iblkit.errors import FormatError, UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.io.ldr import LdrImage, load_ldr
from iblkit.texture.alpha import (
    AlphaUse,
    cutoff_levels,
    gltf_alpha_uses,
    resolve_alpha,
    texture_alpha_use,
)
from iblkit.texture.batch import process_path
from iblkit.texture.build import build_texture
from iblkit.texture.levels import color_levels
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import process_texture
from iblkit.texture.roles import Role


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


def rgba_opaque(tmp_path: Path, h: int = 32, w: int = 32) -> Path:
    """An RGBA PNG whose alpha is 255 everywhere (as many base colours are stored); grey, where
    ispc-texcomp's opaque mode-6 blocks most often decode 254 and the fit often wins."""
    rgb = np.repeat(pattern(h, w, 1, seed=11), 3, axis=2)
    return write_png(tmp_path / "opaque_rgba.png",
                     np.concatenate([rgb, np.full((h, w, 1), 255, np.uint8)], axis=2))


def near_cutoff(h: int = 32, w: int = 32, seed: int = 3) -> np.ndarray:
    """RGBA whose alpha wanders around 128 (a 0.5 cut-off) with texel noise: BC7's alpha
    rounding flips some decisions there."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    a = 128 + 24 * np.sin(x / 3.1) * np.cos(y / 4.3) + rng.integers(-3, 4, (h, w))
    rgb = pattern(h, w, 3, seed=seed)
    return np.concatenate([rgb, np.clip(a, 0, 255).astype(np.uint8)[..., None]], axis=2)


def test_ignore_gives_raw_ispc_blocks_and_says_so_in_the_file(tmp_path, cache):
    src = rgba_opaque(tmp_path)
    keep = process_texture(src, "color", TextureOptions(encoder="cpu"), cache=cache)
    ignore = process_texture(src, "color", TextureOptions(encoder="cpu", alpha="ignore"),
                             cache=cache)
    assert keep.output != ignore.output  # the policy is in the key where it changes bytes
    assert (keep.alpha, keep.alpha_reason) == ("keep", "default")
    assert (ignore.alpha, ignore.alpha_reason) == ("ignore", "flag")
    kt, it = read_ktx2(keep.output), read_ktx2(ignore.output)
    assert "iblkit.alpha" not in kt.key_values
    assert bytes(it.key_values["iblkit.alpha"]) == b"ignored"
    assert json.loads(bytes(it.key_values["iblkit.recipe"]))["alpha"] == "ignore"
    assert "+alpha-free" in ignore.encoder and "+alpha-free" not in keep.encoder
    # every block is ispc-texcomp basic's own (alpha 254 allowed) or the exact-alpha search's
    # where that has less RGB error, on the levels without alpha weights
    levels, has_alpha = color_levels(load_ldr(src), (None, True), keep_alpha=False)
    assert not has_alpha and all(np.all(lv[..., 3] == 255) for lv in levels)
    raw = IspcBc7Encoder("basic", opaque_exact=False)
    h, w = levels[0].shape[:2]
    mine, theirs, exact = bytes(it.levels[0]), raw.encode(levels[0]), bytes(kt.levels[0])
    err = [np.sum((to_blocks(t2d(d, w, h, "bc7")).astype(int) - to_blocks(levels[0]))[..., :3]
                  ** 2, axis=(1, 2)) for d in (mine, theirs, exact)]
    assert np.all(err[0] <= err[1]) and np.any(err[0] < err[1])  # never worse than basic
    assert np.any(err[0] < err[2])  # and better than exact alpha somewhere
    assert np.any(to_blocks(t2d(mine, w, h, "bc7"))[..., 3] == 254)
    # keep decodes alpha 255 everywhere (an independent decoder); ignore buys RGB with it
    for tex in (kt,):
        dec = t2d(tex.levels[0], tex.width, tex.height, "bc7")
        assert np.all(dec[..., 3] == 255)
    again = process_texture(src, "color", TextureOptions(encoder="cpu", alpha="ignore"),
                            cache=cache)
    assert again.cache_hit and again.alpha == "ignore" and again.output == ignore.output


def test_ignore_drops_real_alpha_and_lets_bc1_take_it(tmp_path, cache):
    src = write_png(tmp_path / "cut.png", near_cutoff())
    with pytest.raises(Exception, match="transparent texels"):
        process_texture(src, "color", TextureOptions(format="bc1"), cache=cache)
    res = process_texture(src, "color", TextureOptions(format="bc1", alpha="ignore"), cache=cache)
    assert res.vk_format == "BC1_RGB_SRGB_BLOCK"
    ignored = process_texture(src, "color", TextureOptions(alpha="ignore"), cache=cache)
    assert "psnr_alpha" not in ignored.quality  # alpha is no data there


def test_roles_without_alpha_ignore_the_policy(tmp_path, cache):
    grey = write_png(tmp_path / "rough.png", pattern(16, 16, 1)[..., 0].copy())
    first = process_texture(grey, "mask", cache=cache)
    other = process_texture(grey, "mask", TextureOptions(alpha="ignore"), cache=cache)
    assert other.cache_hit and other.output == first.output and other.alpha == ""


def test_resolve_alpha_flag_material_default():
    mask = AlphaUse("keep", (0.5,), "glTF MASK cutoff 0.5")
    assert resolve_alpha(None, None) == AlphaUse("keep", (), "default")
    assert resolve_alpha(None, mask) is mask
    assert resolve_alpha("ignore", mask) == AlphaUse("ignore", (), "flag")
    assert resolve_alpha("keep", mask) == AlphaUse("keep", (0.5,), "flag")  # cut-offs stay
    with pytest.raises(UsageError):
        resolve_alpha("drop", None)  # type: ignore[arg-type]
    assert cutoff_levels((0.5, 0.0, 1.0, 1.5)) == (128, 0, 255, 256)


def _doc() -> dict:
    """Images: 0 base of OPAQUE; 1 base of MASK (0.3) and of OPAQUE; 2 base of BLEND and of
    OPAQUE; 3 emissive of BLEND; 4 metallicRoughness and base of MASK (default 0.5);
    5 base of OPAQUE and an extension's texture."""
    tex = [{"source": i} for i in range(6)]

    def base(t: int) -> dict:
        return {"baseColorTexture": {"index": t}}

    return {"textures": tex, "materials": [
        {"pbrMetallicRoughness": base(0)},
        {"alphaMode": "MASK", "alphaCutoff": 0.3, "pbrMetallicRoughness": base(1)},
        {"alphaMode": "OPAQUE", "pbrMetallicRoughness": base(1)},
        {"alphaMode": "BLEND", "pbrMetallicRoughness": base(2)},
        {"pbrMetallicRoughness": base(2)},
        {"alphaMode": "BLEND", "emissiveTexture": {"index": 3}},
        {"alphaMode": "MASK", "pbrMetallicRoughness": {**base(4),
                                                       "metallicRoughnessTexture": {"index": 4}}},
        {"pbrMetallicRoughness": base(5),
         "extensions": {"KHR_materials_specular": {"specularTexture": {"index": 5}}}},
    ]}


def test_gltf_material_modes_decide():
    uses = gltf_alpha_uses(_doc())
    assert uses[0] == AlphaUse("ignore", (), "glTF OPAQUE")
    assert uses[1] == AlphaUse("keep", (0.3,), "glTF OPAQUE+MASK cutoff 0.3")
    assert uses[2] == AlphaUse("keep", (), "glTF OPAQUE+BLEND")  # shared: alpha kept
    assert uses[3] == AlphaUse("ignore", (), "glTF: no material reads its alpha")
    assert uses[4] == AlphaUse("keep", (0.5,), "glTF MASK cutoff 0.5")
    assert uses[5].policy == "keep" and uses[5].reason == "glTF extension"
    # the metallicRoughness entry of image 4 reads R, G, B only
    assert texture_alpha_use(uses, 4, "linear") == AlphaUse(
        "ignore", (), "glTF: no material reads its alpha")
    assert texture_alpha_use(uses, 5, "linear") == uses[5]
    assert texture_alpha_use(uses, 9, "color") is None


def test_mask_cutoff_decisions_hold_on_every_level():
    """Every texel of every level decodes (texture2ddecoder, an independent decoder) on the
    same side of each cut-off as the level fed to the encoder; without the cut-offs the same
    encoder flips some, so the check can fail."""
    img = LdrImage(pixels=near_cutoff(), bit_depth=8, path=Path("m.png"), has_alpha=True,
                   srgb_hint=True)

    def flips(use: AlphaUse, cut: list[int]) -> int:
        blocks, levels, quality = build_texture(img, Role.COLOR, alpha=use)
        # the blocks re-encoded for the cut-offs are counted (these inputs need some)
        assert (quality.get("cutoff_blocks", 0) > 0) == bool(use.cutoffs)
        n = 0
        for data, lv in zip(blocks, levels, strict=True):
            dec = t2d(data, lv.shape[1], lv.shape[0], "bc7")[..., 3]
            n += sum(int(np.sum((dec >= t) != (lv[..., 3] >= t))) for t in cut)
        return n

    assert flips(AlphaUse(), [128]) > 0
    assert flips(AlphaUse("keep", (0.5,)), [128]) == 0
    assert flips(AlphaUse(), [64, 128]) > 0
    assert flips(AlphaUse("keep", (0.25, 0.5)), [64, 128]) == 0


def _asset(tmp_path: Path) -> Path:
    """A glTF with an OPAQUE base colour (RGBA, alpha 255), a MASK cut-out and a BLEND one."""
    write_png(tmp_path / "wall.png", np.asarray(load_ldr(rgba_opaque(tmp_path)).pixels))
    write_png(tmp_path / "leaf.png", near_cutoff())
    write_png(tmp_path / "glass.png", near_cutoff(seed=5))
    doc = {"asset": {"version": "2.0"},
           "images": [{"uri": "wall.png"}, {"uri": "leaf.png"}, {"uri": "glass.png"}],
           "textures": [{"source": 0}, {"source": 1}, {"source": 2}],
           "materials": [
               {"name": "wall", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
               {"name": "leaf", "alphaMode": "MASK", "alphaCutoff": 0.5,
                "pbrMetallicRoughness": {"baseColorTexture": {"index": 1}}},
               {"name": "glass", "alphaMode": "BLEND",
                "pbrMetallicRoughness": {"baseColorTexture": {"index": 2}}}]}
    path = tmp_path / "scene.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_gltf_textures_get_their_materials_policy(tmp_path):
    path = _asset(tmp_path)
    results, _ = process_path(path, cache=Cache(tmp_path / "c"), jobs=1)
    got = {Path(r.source).stem: (r.alpha, r.alpha_reason) for r in results}
    assert got == {"wall": ("ignore", "glTF OPAQUE"),
                   "leaf": ("keep", "glTF MASK cutoff 0.5"),
                   "glass": ("keep", "glTF BLEND")}
    by = {Path(r.source).stem: r for r in results}
    assert bytes(read_ktx2(by["wall"].output).key_values["iblkit.alpha"]) == b"ignored"
    leaf = read_ktx2(by["leaf"].output)
    assert json.loads(bytes(leaf.key_values["iblkit.recipe"]))["alpha_cutoffs"] == [0.5]
    levels, _ = color_levels(load_ldr(tmp_path / "leaf.png"), (None, True))
    for data, lv in zip(leaf.levels, levels, strict=True):  # the file keeps every decision
        dec = t2d(bytes(data), lv.shape[1], lv.shape[0], "bc7")[..., 3]
        np.testing.assert_array_equal(dec >= 128, lv[..., 3] >= 128)
    flagged, _ = process_path(path, options=TextureOptions(alpha="keep"),
                              cache=Cache(tmp_path / "c"), jobs=1)
    assert {r.alpha_reason for r in flagged} == {"flag"}


def test_cli_table_and_json_say_policy_and_encoder(tmp_path, capsys):
    from iblkit.cli import main

    path = _asset(tmp_path)
    assert main(["textures", str(path), "-o", str(tmp_path / "o"), "--json",
                 "--encoder", "cpu"]) == 0
    out = json.loads(capsys.readouterr().out)["results"]
    wall = next(r for r in out if r["source"].endswith("wall.png"))
    assert (wall["alpha"], wall["alpha_reason"], wall["encoder_reason"]) == (
        "ignore", "glTF OPAQUE", "flag")
    assert main(["textures", str(path), "-o", str(tmp_path / "o")]) == 0
    table = capsys.readouterr().out
    assert "ignore (glTF OPAQUE)" in table and "keep (glTF BLEND)" in table
    assert "default: auto" in table


def test_bad_alpha_modes_are_one_error(tmp_path):
    doc = {"asset": {"version": "2.0"}, "materials": [{"alphaMode": "CLEAR"}]}
    path = tmp_path / "bad.gltf"
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="alphaMode must be OPAQUE, MASK or BLEND"):
        process_path(path, cache=Cache(tmp_path / "c"))
    path.write_text(json.dumps({**doc, "materials": [{"alphaCutoff": -1}]}))
    with pytest.raises(FormatError, match="alphaCutoff must be at least 0"):
        process_path(path, cache=Cache(tmp_path / "c"))


def test_gpu_encoder_takes_the_policy(tmp_path, ctx, cache):
    """``ignore`` reaches the GPU BC7 kernel (EXACT_ALPHA off): its opaque blocks may decode
    alpha 254, and its squared RGBA error is at most the exact kernel's."""
    from iblkit.codecs.bc7_gpu import GpuBc7Encoder

    rgb = pattern(16, 16, 3, seed=2)
    img = np.concatenate([rgb, np.full((16, 16, 1), 255, np.uint8)], axis=2)
    exact = GpuBc7Encoder("fast", ctx).encode(img)
    free = GpuBc7Encoder("fast", ctx, exact_alpha=False).encode(img)
    de, df = t2d(exact, 16, 16, "bc7"), t2d(free, 16, 16, "bc7")
    assert np.all(de[..., 3] == 255)
    sse = [float(np.sum((d.astype(float) - img) ** 2)) for d in (de, df)]
    assert sse[1] <= sse[0]
    res = process_texture(rgba_opaque(tmp_path), "color",
                          TextureOptions(preset="fast", encoder="gpu", alpha="ignore"), cache=cache)
    assert res.encoder.startswith("iblkit-gpu-bc7-fast+alpha-free@")
    assert bytes(read_ktx2(res.output).key_values["iblkit.alpha"]) == b"ignored"


def test_the_alpha_workload_runs_and_checks_its_bars(tmp_path):
    """The ``alpha`` workload of benchmarks/ on the two ramps at --smoke sizes: the rows come
    out, the bars are checked (the workload fails only when one is missed), twice in a row as
    every benchmark must."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.api import Options
    from benchmarks.children import launch
    from benchmarks.workloads.materials import alpha_bars

    for rep in range(2):
        run = launch("alpha", Options(quick=True, smoke=True, work=tmp_path, rep=rep,
                                      params={"only": "ramp"}), timeout_s=600)
        res = run.result
        if res["status"] == "failed":
            assert "alpha bars missed" in res["error"], res
            continue
        assert res["status"] == "ok", res
        names = {r["name"].split(":")[0] for r in res["rows"]}
        assert names == {"16-bit PNG ramp (32×32)", "16-bit ramp (32×32)"}
        assert all(r["metrics"]["alpha_exact"] for r in res["rows"] if "keep" in r["name"])
    cells = {"raw basic": {"psnr": 50.0}, "raw slow": {"psnr": 51.0},
             "cpu default ignore": {"psnr": 49.9}, "gpu best ignore": {"psnr": 50.95},
             "cpu default keep": {"psnr": 49.0, "alpha_exact": False}}
    assert len(alpha_bars([{"texture": "x", "cells": cells}])) == 2  # 0.1 dB below; α lost


def test_batch_takes_the_alpha_flag(tmp_path, capsys):
    from batch_data import make_library
    from iblkit.cli import main

    lib = make_library(tmp_path / "lib", envs=0, textures=4, size=16)
    out = tmp_path / "out"
    assert main(["batch", str(lib), "-o", str(out), "--alpha", "ignore", "--encoder", "cpu",
                 "--json"]) == 0
    records = json.loads(capsys.readouterr().out)["items"]
    by_role = {r["role"]: r for r in records}
    colour = read_ktx2(out / by_role["color"]["outputs"][0])
    assert bytes(colour.key_values["iblkit.alpha"]) == b"ignored"
    normal = read_ktx2(out / by_role["normal"]["outputs"][0])
    assert "iblkit.alpha" not in normal.key_values  # no alpha channel: nothing to say
    with pytest.raises(SystemExit):
        main(["batch", str(lib), "-o", str(out), "--alpha", "drop"])


def test_batch_on_gltf_takes_the_materials_modes(tmp_path, capsys):
    """issue 30: ``iblkit batch`` on a glTF encodes the OPAQUE material's base colour with
    alpha ignored (and says so in the file) and keeps the MASK material's alpha and its
    cut-off decisions on every level, as ``iblkit textures`` does; ``--alpha`` overrides."""
    from iblkit.cli import main

    path = _asset(tmp_path)
    out = tmp_path / "out"
    assert main(["batch", str(path), "-o", str(out), "--encoder", "cpu", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)["items"]
    files = {Path(r["input"]).stem: out / r["outputs"][0] for r in records}
    by = {k: read_ktx2(f) for k, f in files.items()}
    assert set(by) == {"wall", "leaf", "glass"}
    assert bytes(by["wall"].key_values["iblkit.alpha"]) == b"ignored"
    for name in ("leaf", "glass"):
        assert "iblkit.alpha" not in by[name].key_values, name
    leaf = json.loads(bytes(by["leaf"].key_values["iblkit.recipe"]))
    assert leaf["alpha_cutoffs"] == [0.5]
    levels, _ = color_levels(load_ldr(tmp_path / "leaf.png"), (None, True))
    for data, lv in zip(by["leaf"].levels, levels, strict=True):
        dec = t2d(bytes(data), lv.shape[1], lv.shape[0], "bc7")[..., 3]
        np.testing.assert_array_equal(dec >= 128, lv[..., 3] >= 128)
    # the same files as `iblkit textures` writes for the asset, with the same encoder (the
    # default, auto, is the GPU's on a real GPU: other bytes than the batch's --encoder cpu)
    results, _ = process_path(path, cache=Cache(tmp_path / "c"), jobs=1,
                              options=TextureOptions(encoder="cpu"))
    for r in results:
        assert Path(r.output).read_bytes() == files[Path(r.source).stem].read_bytes()
    assert main(["batch", str(path), "-o", str(tmp_path / "kept"), "--encoder", "cpu",
                 "--alpha", "keep", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)["items"]
    wall = next(r for r in records if r["input"].endswith("wall.png"))
    assert "iblkit.alpha" not in read_ktx2(tmp_path / "kept" / wall["outputs"][0]).key_values


def test_the_material_corpus_takes_the_pbr_set_all_or_nothing(tmp_path):
    """A partial copy of the PBR set (a GPU host's carry held the base colour alone) leaves
    the PBR items out instead of failing on the first missing map."""
    import shutil
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.texture_corpus import material_files

    from testenv import DATA

    part = tmp_path / DATA.material
    part.mkdir()
    shutil.copy(DATA.pbr_map("basecolor"), part)
    names = [m.name for m in material_files(tmp_path / "a", part, 32, 32)]
    assert names and not any(n.startswith(("pbr", "ORM", "metallic")) for n in names)
    full = [m.name for m in material_files(tmp_path / "b", DATA.pbr, 32, 32)]
    assert sum(n.startswith("pbr") for n in full) == 3 and set(names) < set(full)
