"""What a new user trips over (issue 18): defaults, help, one wording per mistake, noise."""

from __future__ import annotations

import logging
import re
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from iblkit.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "iblkit", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def error_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("iblkit: error:")]


def png(path: Path, size: int = 16, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    Image.fromarray((rng.random((size, size, 3)) * 255).astype(np.uint8)).save(path)
    return path


def exr(path: Path, rgb: np.ndarray) -> Path:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}).write(str(path))
    return path


# --- item 3: texture without -o writes into the current folder and says where ---------------


def test_texture_without_output_writes_into_the_current_folder(tmp_path, monkeypatch, capsys):
    src = png(tmp_path / "wall_albedo.png")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["texture", str(src), "--role", "color"]) == 0
    out = capsys.readouterr().out
    assert (work / "wall_albedo.ktx2").is_file()
    assert "written to" in out and "wall_albedo.ktx2" in out
    assert "iblkit texture " in out and "iblkit textures" not in out  # item 8: its own title


# --- item 4: nothing to do is an error ------------------------------------------------------


def test_textures_with_no_role_words_is_an_error(tmp_path):
    png(tmp_path / "a.png")
    png(tmp_path / "b.png", seed=1)
    r = run_cli("textures", str(tmp_path), "-o", str(tmp_path / "out"))
    assert r.returncode == 1
    (line,) = error_lines(r.stderr)
    assert "nothing to do" in line and "--role" in line and str(tmp_path) in line
    assert not (tmp_path / "out").exists()


def test_textures_on_an_empty_folder_is_an_error(tmp_path):
    (tmp_path / "empty").mkdir()
    r = run_cli("textures", str(tmp_path / "empty"))
    assert r.returncode == 1
    (line,) = error_lines(r.stderr)
    assert "nothing to do" in line and "no PNG, JPEG or TGA" in line


# --- item 5: global options after the subcommand ---------------------------------------------


@pytest.mark.parametrize("argv", [
    ["bake", "x.exr", "--verbose"], ["bake", "x.exr", "-q", "--adapter", "cpu"],
    ["texture", "a.png", "--role", "color", "--quiet"], ["cache", "ls", "--verbose"],
    ["gpu", "--adapter", "cpu"], ["info", "x.ktx2", "-v"],
])
def test_global_options_are_accepted_after_the_subcommand(argv):
    args = build_parser().parse_args(argv)
    assert args.verbose or args.quiet or args.adapter == "cpu"


def test_global_option_before_is_kept_when_not_repeated():
    args = build_parser().parse_args(["--adapter", "cpu", "-v", "gpu"])
    assert args.adapter == "cpu" and args.verbose and not args.quiet


def test_verbose_after_the_subcommand_adds_the_traceback(tmp_path):
    r = run_cli("info", str(tmp_path / "missing.ktx2"), "--verbose")
    assert r.returncode == 1 and "Traceback" in r.stderr


# --- item 7 and issue 19 item 7: one wording and one exit code per mistake, before any work ---


@pytest.mark.parametrize("argv", [
    ["preview", "x.exr", "--exposure", "nan"], ["preview", "x.exr", "--yaw", "nan"],
    ["preview", "x.exr", "--yaw", "inf"], ["preview", "x.exr", "--exposure", "-inf"],
    ["texture", "a.png", "--role", "color", "--jobs", "0"],
    ["textures", "dir", "--jobs", "-3"], ["preview", "x.exr", "--width", "0"],
    ["preview", "x.exr", "--samples", "0"], ["bake", "x.exr", "--samples", "-1"],
    ["cache", "ls", "bogus"], ["cache", "clear", "bogus"], ["cache", "clear", ""],
])
def test_bad_numbers_and_names_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and len(error_lines(err)) == 1, err
    assert f"see 'iblkit {argv[0]}" in err


def test_existing_file_as_output_folder_is_one_usage_error(tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("x")
    src = png(tmp_path / "t_albedo.png")
    env = exr(tmp_path / "e.exr", np.ones((8, 16, 3)))
    lines = set()
    for argv in (["texture", str(src), "--role", "color", "-o", str(taken)],
                 ["textures", str(tmp_path), "-o", str(taken)],
                 ["bake", str(env), "-o", str(taken)],
                 ["demo", "-o", str(taken)]):
        r = run_cli(*argv)
        assert r.returncode == 2, (argv, r.stderr)
        (line,) = error_lines(r.stderr)
        lines.add(line)
    assert lines == {f"iblkit: error: {taken}: output exists and is not a folder"}
    assert taken.read_text() == "x"


@pytest.mark.parametrize("argv", [["texture", "{d}", "--role", "color", "-o", "{o}"],
                                  ["bake", "{d}", "-o", "{o}"], ["info", "{d}"]])
def test_a_folder_given_as_input_file_says_so(tmp_path, capsys, argv):
    (tmp_path / "some_dir.exr").mkdir()
    argv = [a.format(d=tmp_path / "some_dir.exr", o=tmp_path / "o") for a in argv]
    assert main(argv) == 1
    (line,) = error_lines(capsys.readouterr().err)
    assert line == f"iblkit: error: {tmp_path / 'some_dir.exr'}: is a directory, not a file"


def test_info_of_a_png_is_not_a_ktx2_file(tmp_path, capsys):
    assert main(["info", str(png(tmp_path / "file.png", size=2))]) == 1
    assert "not a KTX2 file" in capsys.readouterr().err


def test_preview_rejects_a_bad_size_before_baking(tmp_path):
    env = exr(tmp_path / "e.exr", np.ones((64, 128, 3)))
    t0 = time.perf_counter()
    r = run_cli("preview", str(env), "--width", "0", "-o", str(tmp_path / "p.png"))
    assert r.returncode == 2 and len(error_lines(r.stderr)) == 1
    r2 = run_cli("preview", str(env), "--width", "9000", "-o", str(tmp_path / "p.png"))
    assert r2.returncode == 2 and "--width 9000" in r2.stderr
    r3 = run_cli("preview", str(env), "-o", str(tmp_path / "p.gif"))
    assert r3.returncode == 2 and ".png or .jpg" in r3.stderr
    assert "hash source" not in r.stderr + r2.stderr + r3.stderr  # no bake stage started
    assert time.perf_counter() - t0 < 30


def test_tiny_source_is_reported(tmp_path, caplog):
    from iblkit.ibl.bake import BakeRecipe, bake_environment

    recipe = BakeRecipe(irradiance_size=8, prefilter_size=16, prefilter_mips=5, samples=16,
                        lut_size=16, compress=False)
    with caplog.at_level(logging.WARNING, logger="iblkit.bake"):
        bake_environment(exr(tmp_path / "one.exr", np.ones((1, 1, 3))), recipe=recipe)
    (rec,) = [r for r in caplog.records if "upsampled" in r.getMessage()]
    assert "1×1" in rec.getMessage()
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="iblkit.bake"):
        bake_environment(exr(tmp_path / "ok.exr", np.ones((32, 64, 3))),
                         recipe=replace(recipe, face_size=None))
    assert not [r for r in caplog.records if "upsampled" in r.getMessage()]


def test_same_output_name_from_two_sources_is_refused_before_work(tmp_path):
    from iblkit.errors import UsageError
    from iblkit.texture.batch import TextureItem, process_textures

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    one = png(tmp_path / "a" / "t.png", seed=1)
    two = png(tmp_path / "b" / "t.png", seed=2)
    out = tmp_path / "out"
    with pytest.raises(UsageError, match=r"t\.ktx2.*both be written"):
        process_textures([TextureItem(one, "color"), TextureItem(two, "color")],
                         output_dir=out)
    assert not out.exists()
    # the same file twice is no clash: one output
    res = process_textures([TextureItem(one, "color"), TextureItem(one, "color")],
                           output_dir=out)
    assert res[0].output == res[1].output == out / "t.ktx2"


# --- item 8: quiet when not a terminal, help texts, packaging ---------------------------------


def test_progress_on_a_pipe_is_plain_lines(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    png(folder / "x_albedo.png")
    png(folder / "x_normal.png", seed=3)
    r = run_cli("textures", str(folder), "-o", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert lines and all(ln.startswith("iblkit: ") for ln in lines), r.stderr
    assert "\x1b" not in r.stderr and "\r" not in r.stderr
    q = run_cli("textures", str(folder), "-o", str(tmp_path / "out"), "--quiet")
    assert q.returncode == 0 and q.stderr == ""


def _subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


@pytest.mark.parametrize("name", ["demo", "bake", "texture", "textures", "preview", "info",
                                  "cache", "gpu"])
def test_every_subcommand_has_a_description(name):
    assert (_subcommands()[name].description or "").strip()


@pytest.mark.parametrize("name", ["texture", "textures"])
def test_jobs_help_states_the_default(name):
    text = _subcommands()[name].format_help()
    assert re.search(r"--jobs N\s+textures processed in parallel \(default:", text)


def test_help_states_what_best_costs():
    bake = " ".join(_subcommands()["bake"].format_help().split())
    assert "'best' costs" in bake and "39.4 s" in bake and "5.8 s" in bake
    texture = " ".join(_subcommands()["texture"].format_help().split())
    assert "best 5.0 s" in texture


def test_readme_suggests_no_pipe_into_cache_clear():
    assert not re.search(r"\|\s*iblkit cache clear", (ROOT / "README.md").read_text())


def test_pyproject_license_is_an_spdx_string():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert isinstance(doc["project"]["license"], str)
    (setuptools,) = [r for r in doc["build-system"]["requires"] if r.startswith("setuptools")]
    assert tuple(map(int, setuptools.split(">=")[1].split("."))) >= (77,)
