"""``encoder`` = cpu / gpu / auto for textures: the choice, the bytes, the recipe
(``--encoder``: test_cli.py)."""

from __future__ import annotations

import json

import pytest

import iblkit.texture.encoders as encoders
from helpers import gradient_png as png
from iblkit.cache import Cache
from iblkit.codecs.bc5_gpu import encode_bc5_levels
from iblkit.codecs.bc7_gpu import encode_bc7_levels
from iblkit.errors import UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.io.ldr import load_ldr
from iblkit.texture.batch import process_textures
from iblkit.texture.build import build_texture
from iblkit.texture.encoders import resolve_encoder
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import Role, process_texture


def test_resolve(monkeypatch, ctx):
    assert resolve_encoder("cpu", "default") == "cpu"
    assert resolve_encoder("gpu", "best") == "gpu"
    assert resolve_encoder("auto", "ispc-basic") == "cpu"  # a CPU encoder's own preset
    monkeypatch.setattr(encoders, "real_gpu", lambda: True)
    assert resolve_encoder("auto", "default") == "gpu"
    monkeypatch.setattr(encoders, "real_gpu", lambda: False)
    assert resolve_encoder("auto", "default") == "cpu"
    with pytest.raises(UsageError, match="no GPU encoder"):
        resolve_encoder("gpu", "etcpak")
    with pytest.raises(UsageError, match="expected one of"):
        resolve_encoder("fpga", "default")


def test_auto_is_cpu_on_a_cpu_driver(ctx):
    want = "gpu" if ctx.info.adapter_type != "CPU" else "cpu"
    assert resolve_encoder("auto", "default") == want


@pytest.mark.parametrize("role", [Role.COLOR, Role.NORMAL])
def test_gpu_encoder_writes_its_blocks_and_says_so(tmp_path, ctx, role):
    src = png(tmp_path / "t.png")
    cache = Cache(tmp_path / "cache")
    res = process_texture(src, role, TextureOptions(encoder="gpu"), cache=cache)
    kind = "bc5" if role is Role.NORMAL else "bc7"
    assert res.encoder.startswith(f"iblkit-gpu-{kind}-")
    tex = read_ktx2(res.output)
    assert json.loads(bytes(tex.key_values["iblkit.recipe"]))["encoder"] == res.encoder
    # The file holds what the GPU encoder gives for the pipeline's levels, all levels at once.
    blocks, levels, _ = build_texture(load_ldr(src), role, processor="gpu")
    encode = encode_bc5_levels if role is Role.NORMAL else encode_bc7_levels
    assert [bytes(b) for b in tex.levels] == blocks == encode(ctx, levels)
    cpu = process_texture(src, role, TextureOptions(encoder="cpu"), cache=cache)
    assert cpu.output != res.output and not cpu.encoder.startswith("iblkit-gpu")
    hit = process_texture(src, role, TextureOptions(encoder="gpu"), cache=cache)
    assert hit.cache_hit and hit.encoder == res.encoder and hit.output == res.output


def test_batch_passes_the_choice(tmp_path, ctx):
    a, b = png(tmp_path / "a.png"), png(tmp_path / "b.png", seed=1)
    out = process_textures([(a, "color"), (b, "linear")], options=TextureOptions(encoder="gpu"),
                           output_dir=tmp_path / "o", cache=Cache(tmp_path / "c"))
    assert all(r.encoder.startswith("iblkit-gpu-bc7-default@") for r in out)
