"""Recipe digests and warm-up lists come from the stage modules' ``SHADERS`` (issue 20)."""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

from iblkit.gpu import kernels
from iblkit.ibl import recipe as recipe_mod
from iblkit.ibl.recipe import BakeRecipe, digest, kernels_needed

STAGES = ("iblkit.ibl.cubemap", "iblkit.ibl.irradiance", "iblkit.ibl.prefilter",
          "iblkit.ibl.brdf_lut", "iblkit.ibl.sheen", "iblkit.codecs.bc6h",
          "iblkit.codecs.bc6h_quality")
_PIPELINE = re.compile(r"""\.pipeline\(\s*["'](\w+)["']""")


@pytest.mark.parametrize("name", STAGES)
def test_stage_declares_every_kernel_it_dispatches(name):
    module = importlib.import_module(name)
    used = set(_PIPELINE.findall(inspect.getsource(module)))
    assert used, f"{name} dispatches no kernel by name: the check would see nothing"
    assert used == set(module.SHADERS)


def test_warm_list_covers_every_stage_kernel():
    names = {n for n, _, _ in kernels_needed(BakeRecipe(), cubes=True, lut=True,
                                             sheen_lut=True)}
    declared = {s for m in STAGES for s in importlib.import_module(m).SHADERS}
    assert names == declared
    assert {n for n, _, _ in kernels_needed(BakeRecipe(compress=False), cubes=True,
                                            lut=False)} == declared - {
        "bc6h_encode", "bc6h_rmsle", "brdf_lut", "sheen_lut"}


@pytest.mark.parametrize("kernel, fields", [
    ("prefilter", "cube"), ("irradiance_clusters", "cube"), ("equirect_to_cube", "cube"),
    ("bc6h_encode", "cube"), ("brdf_lut", "lut"), ("common", "cube"), ("common", "lut"),
    ("prefilter", "sheen"), ("sheen_lut", "sheen_lut"), ("common", "sheen_lut"),
])
def test_a_changed_kernel_changes_its_digest(monkeypatch, kernel, fields):
    rec = BakeRecipe(sheen=True)

    def digests() -> str:
        return digest({"cube": lambda: rec.cube_fields(64), "lut": rec.lut_fields,
                       "sheen": lambda: rec.sheen_fields(64),
                       "sheen_lut": rec.sheen_lut_fields}[fields]())

    before = digests()
    real = kernels.shader_source
    monkeypatch.setattr(recipe_mod, "shader_source",
                        lambda n: real(n) + ("// changed\n" if n == kernel else ""))
    assert digests() != before


def test_sheen_lut_kernel_does_not_change_the_other_digests(monkeypatch):
    rec = BakeRecipe(sheen=True)
    before = [digest(rec.cube_fields(64)), digest(rec.lut_fields())]
    real = kernels.shader_source
    monkeypatch.setattr(recipe_mod, "shader_source",
                        lambda n: real(n) + ("// changed\n" if n == "sheen_lut" else ""))
    assert [digest(rec.cube_fields(64)), digest(rec.lut_fields())] == before


def test_rmsle_kernel_does_not_change_product_digests(monkeypatch):
    """The quality pass measures the products; it does not make their bytes."""
    rec = BakeRecipe()
    before = digest(rec.cube_fields(64))
    real = kernels.shader_source
    monkeypatch.setattr(recipe_mod, "shader_source",
                        lambda n: real(n) + ("// changed\n" if n == "bc6h_rmsle" else ""))
    assert digest(rec.cube_fields(64)) == before


@pytest.mark.parametrize("field, value, message", [
    ("bc6h_quality", "fastest", "BC6H quality 'fastest' must be one of fast, default, best"),
    ("lut_geometry", "ggx", "LUT geometry 'ggx' must be one of smith-schlick, "
                            "height-correlated"),
])
def test_recipe_choices_are_checked_before_any_work(field, value, message):
    from iblkit.errors import UsageError

    with pytest.raises(UsageError, match=message):
        BakeRecipe(**{field: value}).validate()


def test_one_recipe_digest_for_bakes_and_textures():
    import xxhash

    from iblkit.cache import recipe_digest
    from iblkit.texture import process

    fields = {"b": [1, 2], "a": "x"}
    # the canonical form, written out: sorted keys, no spaces
    want = xxhash.xxh3_64(b'{"a":"x","b":[1,2]}').hexdigest()[:12]
    assert recipe_digest(fields) == want == recipe_digest(dict(reversed(fields.items())))
    assert digest is recipe_digest and process.recipe_digest is recipe_digest


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_a_changed_bc6h_setting_changes_the_gpu_cube_keys(monkeypatch, quality):
    """The GPU BC6H encoder's search settings (codecs/bc6h.py QUALITY, the Python side of
    its Params) are key fields: today's settings leave today's keys as they were (no field
    added), one changed setting changes the GPU cube and sheen keys of that quality only,
    and never the CPU encoder's keys (its settings are its profile, in its name)."""
    from iblkit.codecs import bc6h

    rec = BakeRecipe(bc6h_quality=quality, sheen=True)
    other = BakeRecipe(bc6h_quality="fast" if quality != "fast" else "best")
    assert "encoder_settings" not in rec.cube_fields(64, "gpu")  # today's keys unchanged
    before = [digest(rec.cube_fields(64, "gpu")), digest(rec.sheen_fields(64, "gpu")),
              digest(rec.cube_fields(64, "cpu")), digest(other.cube_fields(64, "gpu"))]
    settings = dict(bc6h.QUALITY[quality])
    settings["FIT_ITERS"] += 1
    monkeypatch.setitem(bc6h.QUALITY, quality, settings)
    after = [digest(rec.cube_fields(64, "gpu")), digest(rec.sheen_fields(64, "gpu")),
             digest(rec.cube_fields(64, "cpu")), digest(other.cube_fields(64, "gpu"))]
    assert after[0] != before[0] and after[1] != before[1]
    assert after[2:] == before[2:]
    monkeypatch.setitem(bc6h.QUALITY, quality, dict(settings, FIT_ITERS=settings["FIT_ITERS"] - 1))
    assert digest(rec.cube_fields(64, "gpu")) == before[0]  # the same settings: the same key
    monkeypatch.setattr(bc6h, "_MODES", {**bc6h._MODES, "TWO_MODES": 0x1FF})
    assert digest(rec.cube_fields(64, "gpu")) != before[0]  # the modes searched count too
