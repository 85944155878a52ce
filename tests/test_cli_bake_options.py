"""`iblkit bake` options from issue 16: --layout, --rotate, --nonfinite; sh and warnings."""

from __future__ import annotations

import json

import numpy as np
import pytest

from iblkit.cli import main
from test_bake import write_exr

SMALL = ["--face-size", "16", "--prefilter-size", "16", "--prefilter-mips", "5", "--samples",
         "64", "--no-compress"]


def test_json_has_sh_repair_count_and_rotation(ctx, tmp_path, capsys):
    rgb = np.full((16, 32, 3), 0.5, np.float32)
    rgb[2, 3, 0] = np.nan
    env = write_exr(tmp_path / "nan.exr", rgb)
    code = main(["bake", env, "-o", str(tmp_path / "out"), "--json", "--rotate", "90",
                 "--nonfinite", "repair", *SMALL])
    assert code == 0
    m = json.loads(capsys.readouterr().out)
    assert m["quality"]["nonfinite_repaired"] == 1
    assert m["source"]["rotate"] == 90.0 and m["source"]["nonfinite"] == "repair"
    assert len(m["sh"]["radiance"]) == 9 and m["warnings"] == []


def test_summary_reports_repairs_and_a_non_2_to_1_map(ctx, tmp_path, capsys):
    rgb = np.full((20, 32, 3), 0.5, np.float32)
    rgb[1, 1] = np.inf
    env = write_exr(tmp_path / "odd.exr", rgb)
    assert main(["bake", env, "-o", str(tmp_path / "out"), "--nonfinite", "repair",
                 *SMALL]) == 0
    out = capsys.readouterr().out
    assert "repaired 3 non-finite values" in out  # the pixel's three channels
    assert "32×20 is not 2:1" in out


def test_nonfinite_without_repair_is_one_error_line(ctx, tmp_path, capsys):
    rgb = np.full((16, 32, 3), 0.5, np.float32)
    rgb[0, 0, 2] = np.nan
    env = write_exr(tmp_path / "nan.exr", rgb)
    assert main(["bake", env, "-o", str(tmp_path / "out"), *SMALL]) == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("iblkit: error:")]
    assert len(err) == 1 and "non-finite" in err[0] and "nan.exr" in err[0]
    assert not (tmp_path / "out" / "manifest.json").exists()


@pytest.mark.parametrize("argv", [["--rotate", "abc"], ["--rotate", "nan"],
                                  ["--nonfinite", "ignore"], ["--layout", "octahedron"]])
def test_bad_values_are_usage_errors(argv):
    with pytest.raises(SystemExit) as exc:
        main(["bake", *argv, "x.exr"])
    assert exc.value.code == 2


def test_encoder_option_reaches_the_manifest_and_the_summary(ctx, tmp_path, capsys):
    env = write_exr(tmp_path / "c.exr", np.full((16, 32, 3), 0.5, np.float32))
    small = [a for a in SMALL if a != "--no-compress"]
    assert main(["bake", env, "-o", str(tmp_path / "json"), "--json", "--encoder", "cpu",
                 *small]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["recipe"]["bc6h_encoder"] == "cpu"
    assert m["recipe"]["bc6h_encoder_name"].startswith("ispc-texcomp ")
    assert main(["bake", env, "-o", str(tmp_path / "sum"), "--encoder", "gpu", *small]) == 0
    assert "(GPU encoder)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as err:  # argparse: a usage error, exit 2
        main(["bake", env, "--encoder", "ispc"])
    assert err.value.code == 2
