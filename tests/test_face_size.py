"""`--face-size` up to 4096 (issue 16 item 4): validation, digest, adapter limit, report."""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from helpers import write_exr
from iblkit.cli import main
from iblkit.errors import UsageError
from iblkit.ibl.bake import _check_face_fits
from iblkit.ibl.recipe import BakeRecipe, digest

SMALL = ["--prefilter-size", "16", "--prefilter-mips", "5", "--samples", "16",
         "--no-compress"]


@pytest.mark.parametrize("face", ["8", "3000", "8192"])
def test_bad_face_sizes_are_usage_errors_before_the_input_is_read(face, tmp_path, capsys):
    # the input does not exist: a usage error proves the size was checked first
    code = main(["bake", str(tmp_path / "missing.exr"), "--face-size", face,
                 "-o", str(tmp_path / "out")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("iblkit: error:") == 1 and "missing.exr" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("face", [16, 4096])
def test_bounds_are_accepted(face):
    BakeRecipe(face_size=face).validate()


def test_default_rule_and_explicit_face_share_a_digest():
    # the digest holds the resolved face: --face-size equal to the default changes nothing
    default, explicit = BakeRecipe(), BakeRecipe(face_size=512)
    assert digest(default.cube_fields(512)) == digest(explicit.cube_fields(512))
    assert digest(explicit.cube_fields(512)) != digest(replace(explicit, face_size=4096)
                                                       .cube_fields(4096))


def test_a_face_over_the_adapters_limit_is_an_error():
    small = SimpleNamespace(limits={"max-texture-dimension-2d": 2048},
                            info=SimpleNamespace(name="tiny"))
    with pytest.raises(UsageError, match="up to 2048"):
        _check_face_fits(small, 4096)  # type: ignore[arg-type]
    _check_face_fits(small, 2048)  # type: ignore[arg-type]


def test_small_faces_report_no_resources(ctx, tmp_path, capsys):
    env = write_exr(tmp_path / "e.exr", np.full((16, 32, 3), 0.5, np.float32))
    assert main(["bake", env, "-o", str(tmp_path / "out"), "--json", "--face-size", "16",
                 *SMALL]) == 0
    assert "resources" not in json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_a_4096_skybox_bakes_and_reports_memory_and_time(ctx, tmp_path, capsys):
    env = write_exr(tmp_path / "e.exr", np.full((32, 64, 3), 0.25, np.float32))
    out = tmp_path / "out"
    assert main(["bake", env, "-o", str(out), "--face-size", "4096", *SMALL]) == 0
    assert "large skybox 4096²: peak memory" in capsys.readouterr().out
    m = json.loads((out / "manifest.json").read_text())
    assert m["recipe"]["face_size"] == 4096 and m["products"]["skybox"]["width"] == 4096
    # six 4096² RGBA16F faces alone are 384 MiB: the high-water mark must be above that
    assert m["resources"]["peak_rss_mib"] > 384
    assert m["resources"]["total_wall_ms"] > 0


def test_a_bake_over_the_adapters_limit_stops_before_writing(ctx, tmp_path, monkeypatch,
                                                             capsys):
    env = write_exr(tmp_path / "e.exr", np.full((16, 32, 3), 0.5, np.float32))
    monkeypatch.setitem(ctx.limits, "max-texture-dimension-2d", 2048)
    code = main(["bake", env, "-o", str(tmp_path / "out"), "--face-size", "4096", *SMALL])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("iblkit: error:") == 1 and "--face-size 4096" in err and "2048" in err
    assert not (tmp_path / "out").exists()
