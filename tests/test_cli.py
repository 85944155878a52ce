"""The command line: every test that runs ``iblkit`` lives here (issue 20 item 5).

Rule: a test belongs here when its subject is the command line: it runs ``python -m iblkit``,
``iblkit.cli.main(argv)``, the parser, or a command function of ``iblkit.cli.*``, and what it
checks is what the command does (exit code, error line, printed or JSON output, the files it
writes or refuses to write). A test stays in its topical module when the command is a second
view of a library result that the same test checks through the library first (e.g.
test_cache_safety's foreign folders, test_manifest's ``info --verify``, test_hdr's
non-UTF-8 channel name, test_limits' KTX2 bomb, test_gltf_fuzz's type-confused glTF), when
the command only produces inputs for library checks (test_lut_options' preview of a
multiscatter bake, test_preview's default sample count), or when it is the vehicle of a
scenario about a subsystem (test_batch_ray's Ray cluster). Shared helpers are in
tests/helpers.py.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from batch_data import BAKE_FLAGS, library_with_strays, make_library, product_bytes, recipe
from helpers import (
    HOSTILE,
    bake_folder,
    gltf_with_separate_maps,
    gradient_png,
    make_texture,
    orm_maps,
    pattern,
    png_bytes,
    t2d,
    write_exr,
    write_png,
)
from helpers import noise_png as png
from iblkit import __version__
from iblkit.cache import Cache
from iblkit.cli import build_parser, main
from iblkit.cli import cache as cli
from iblkit.cli import info as info_cli
from iblkit.errors import CacheError, FormatError, InputError, UsageError
from iblkit.formats import VkFormat
from iblkit.io.ktx2 import IDENTIFIER, Ktx2Texture, read_ktx2, write_ktx2
from reference import mips_ref as ref
from reference import shading_ref
from reference.ktx2_ref import ref_level_size

ROOT = Path(__file__).resolve().parents[1]

#: Tiny bakes: five 16² prefiltered mips, no BC6H (FACE_SMALL leaves the face size to the test).
FACE_SMALL = ["--prefilter-size", "16", "--prefilter-mips", "5", "--samples", "16",
              "--no-compress"]
BAKE_SMALL = ["--face-size", "16", "--prefilter-size", "16", "--prefilter-mips", "5",
              "--samples", "64", "--no-compress"]


def run_cli(*args: str, env: dict[str, str] | None = None,
            cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m iblkit`` as a user would, in a separate process."""
    return subprocess.run(
        [sys.executable, "-m", "iblkit", *args],
        capture_output=True, text=True, timeout=300,
        env={**os.environ, **(env or {})}, cwd=cwd,
    )


def batch(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """``iblkit batch ARGS`` with the tiny bake flags; ``env`` replaces the environment."""
    return subprocess.run([sys.executable, "-m", "iblkit", "batch", *args, *BAKE_FLAGS],
                          capture_output=True, text=True, timeout=300, env=env)


def error_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("iblkit: error:")]


# --- the entry point: version, error line and exit codes, the GPU report ---------------------


def test_version():
    r = run_cli("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"iblkit {__version__}"


def test_usage_error_exits_2_with_one_line():
    r = run_cli("bake")  # missing ENV
    assert r.returncode == 2
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("iblkit: error:")]
    assert len(errors) == 1 and "env" in errors[0]
    assert "Traceback" not in r.stderr


def test_unknown_command_exits_2():
    assert run_cli("no-such-command").returncode == 2


def test_user_error_is_one_line_exit_1(tmp_path):
    missing = tmp_path / "missing.exr"
    r = run_cli("bake", str(missing), "-o", str(tmp_path / "out"))
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("iblkit: error: ") and str(missing) in lines[-1]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists(), "a failed bake left an output folder behind"


def test_verbose_adds_traceback(tmp_path):
    r = run_cli("--verbose", "info", str(tmp_path / "missing.ktx2"))
    assert r.returncode == 1
    assert "Traceback" in r.stderr and "iblkit: error:" in r.stderr


def test_bad_adapter_is_a_clear_error():
    r = run_cli("--adapter", "no-such-gpu-xyz", "gpu")
    assert r.returncode == 1
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("iblkit: error: adapter 'no-such-gpu-xyz': no adapter matches")


def test_gpu_report_json_names_the_adapter():
    r = run_cli("gpu", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["adapter"]["name"] and report["adapter"]["backend"]
    assert "max-storage-buffer-binding-size" in report["limits"]


def test_gpu_report_text(capsys):
    assert main(["gpu"]) == 0
    out = capsys.readouterr().out
    assert "adapter" in out and "texture-compression-bc" in out


@pytest.mark.parametrize("argv", [["bake", "--samples", "abc", "x.exr"], ["bake", "--quality",
                                                                           "ultra", "x.exr"]])
def test_bad_option_values_are_usage_errors(argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2


def test_a_bake_command_imports_only_what_bake_needs():
    """`iblkit bake` builds only its own subparser: no PIL, texture encoders or rich."""
    code = ("import sys\nfrom iblkit.cli import main\n"
            "try:\n    main(['--adapter', 'cpu', 'bake', '--json', '--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('PIL', 'iblkit.texture.process', 'iblkit.cli.texture', "
            "'multiprocessing', 'rich') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "usage: iblkit bake" in out
    assert out.strip().splitlines()[-1] == "[]"


def test_top_level_help_still_lists_every_command(capsys):
    from iblkit.cli import SUBCOMMANDS

    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert all(name in out for name in SUBCOMMANDS)


# What a new user trips over (issue 18), by item of that issue.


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
    env = write_exr(tmp_path / "e.exr", np.ones((8, 16, 3)))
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
    env = write_exr(tmp_path / "e.exr", np.ones((64, 128, 3)))
    cache = tmp_path / "cache"
    r = run_cli("preview", str(env), "--width", "0", "-o", str(tmp_path / "p.png"),
                env={"IBLKIT_CACHE_DIR": str(cache)})
    assert r.returncode == 2 and len(error_lines(r.stderr)) == 1
    r2 = run_cli("preview", str(env), "--width", "9000", "-o", str(tmp_path / "p.png"),
                 env={"IBLKIT_CACHE_DIR": str(cache)})
    assert r2.returncode == 2 and "--width 9000" in r2.stderr
    r3 = run_cli("preview", str(env), "-o", str(tmp_path / "p.gif"),
                 env={"IBLKIT_CACHE_DIR": str(cache)})
    assert r3.returncode == 2 and ".png or .jpg" in r3.stderr
    assert "hash source" not in r.stderr + r2.stderr + r3.stderr  # no bake stage started
    # refused before any work: nothing baked into the cache, no image written
    assert not any(cache.rglob("*.ktx2")) and not list(tmp_path.glob("p.*"))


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
    assert re.search(r"--jobs N\s+textures processed at once \(default: one per CPU core,",
                     text)
    flat = " ".join(text.split())  # argparse wraps the help
    assert "at most 16 in worker processes on a real GPU" in flat
    assert "at most 8 on threads otherwise" in flat


def test_help_states_what_best_costs():
    bake = " ".join(_subcommands()["bake"].format_help().split())
    assert "'best' costs" in bake and "39.4 s" in bake and "5.8 s" in bake
    texture = " ".join(_subcommands()["texture"].format_help().split())
    assert "best 5.0 s" in texture


# --- `iblkit bake` options: --layout, --rotate, --nonfinite, --encoder; sh, warnings -------


def test_json_has_sh_repair_count_and_rotation(ctx, tmp_path, capsys):
    rgb = np.full((16, 32, 3), 0.5, np.float32)
    rgb[2, 3, 0] = np.nan
    env = write_exr(tmp_path / "nan.exr", rgb)
    code = main(["bake", env, "-o", str(tmp_path / "out"), "--json", "--rotate", "90",
                 "--nonfinite", "repair", *BAKE_SMALL])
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
                 *BAKE_SMALL]) == 0
    out = capsys.readouterr().out
    assert "repaired 3 non-finite values" in out  # the pixel's three channels
    assert "32×20 is not 2:1" in out


def test_nonfinite_without_repair_is_one_error_line(ctx, tmp_path, capsys):
    rgb = np.full((16, 32, 3), 0.5, np.float32)
    rgb[0, 0, 2] = np.nan
    env = write_exr(tmp_path / "nan.exr", rgb)
    assert main(["bake", env, "-o", str(tmp_path / "out"), *BAKE_SMALL]) == 1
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
    small = [a for a in BAKE_SMALL if a != "--no-compress"]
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


# --- `iblkit bake --face-size` up to 4096 (issue 16 item 4) ----------------------------------


@pytest.mark.parametrize("face", ["8", "3000", "8192"])
def test_bad_face_sizes_are_usage_errors_before_the_input_is_read(face, tmp_path, capsys):
    # the input does not exist: a usage error proves the size was checked first
    code = main(["bake", str(tmp_path / "missing.exr"), "--face-size", face,
                 "-o", str(tmp_path / "out")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("iblkit: error:") == 1 and "missing.exr" not in err
    assert not (tmp_path / "out").exists()


def test_small_faces_report_no_resources(ctx, tmp_path, capsys):
    env = write_exr(tmp_path / "e.exr", np.full((16, 32, 3), 0.5, np.float32))
    assert main(["bake", env, "-o", str(tmp_path / "out"), "--json", "--face-size", "16",
                 *FACE_SMALL]) == 0
    assert "resources" not in json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_a_4096_skybox_bakes_and_reports_memory_and_time(ctx, tmp_path, capsys):
    env = write_exr(tmp_path / "e.exr", np.full((32, 64, 3), 0.25, np.float32))
    out = tmp_path / "out"
    assert main(["bake", env, "-o", str(out), "--face-size", "4096", *FACE_SMALL]) == 0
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
    code = main(["bake", env, "-o", str(tmp_path / "out"), "--face-size", "4096", *FACE_SMALL])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("iblkit: error:") == 1 and "--face-size 4096" in err and "2048" in err
    assert not (tmp_path / "out").exists()


# --- `iblkit bake --lut` and `--lut-size` ----------------------------------------------------


@pytest.mark.parametrize("argv", [["--lut-size", "8"], ["--lut-size", "2048"],
                                  ["--lut-size", "0"], ["--lut", "dfg"]])
def test_bad_lut_options_are_usage_errors(argv, tmp_path, capsys):
    try:
        code = main(["bake", str(tmp_path / "missing.exr"), *argv])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("iblkit: error:") == 1 and "missing.exr" not in err


# --- `iblkit bake --sheen` (issue 16 item 1) ---------------------------------------------


def test_cli_sheen_flag(ctx, tmp_path, capsys):
    from iblkit.cli import main

    constant_env = write_exr(tmp_path / "const.exr", np.full((32, 64, 3), 0.5, np.float32))

    out = tmp_path / "cli"
    assert main(["bake", str(constant_env), "-o", str(out), "--sheen", "--samples", "64",
                 "--sheen-samples", "128",
                 "--face-size", "16", "--prefilter-size", "16", "--prefilter-mips", "5",
                 "--lut-size", "16", "--no-compress", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["recipe"]["sheen"] is True and doc["sheen"]["visibility"] == "ashikhmin"
    assert doc["recipe"]["sheen_samples"] == 128
    assert (out / "sheen.ktx2").is_file() and (out / "sheen_lut.ktx2").is_file()
    plain = tmp_path / "plain"
    assert main(["bake", str(constant_env), "-o", str(plain), "--samples", "64",
                 "--face-size", "16", "--prefilter-size", "16", "--prefilter-mips", "5",
                 "--lut-size", "16", "--no-compress", "--json"]) == 0
    assert not (plain / "sheen.ktx2").exists() and "sheen" not in json.loads(
        capsys.readouterr().out)


# --- `iblkit batch` with the local executor --------------------------------------------------


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    return library_with_strays(tmp_path_factory.mktemp("lib"))


def test_batch_equals_single_items_and_reports_the_bad_one(library, tmp_path, monkeypatch):
    from iblkit import bake_environment, process_texture
    from iblkit.texture.batch import infer_role

    out = tmp_path / "out"
    run = batch(str(library), "-o", str(out), "-q")
    assert run.returncode == 1, run.stderr
    errors = [ln for ln in run.stderr.splitlines() if ln.startswith("iblkit: error:")]
    assert len(errors) == 1 and "broken.exr" in errors[0]
    # the reference: each item on its own, through the public API, with its own cache
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path / "ref-cache"))
    ref = tmp_path / "ref"
    for f in sorted(library.glob("*.exr")):
        if f.name != "broken.exr":
            bake_environment(f, output_dir=ref / "env" / f.stem, recipe=recipe())
    singles = {f.stem: process_texture(f, infer_role(f.name), output_dir=ref / "textures")
               for f in sorted(library.glob("*.png"))}
    got, want = product_bytes(out), product_bytes(ref)
    assert len(want) == 2 * 5 + 4
    assert got == want
    report = json.loads((out / "batch-report.json").read_text())
    assert report["summary"]["items"] == 7 and report["summary"]["failed"] == 1
    from iblkit.batch.report import RECORD_KEYS

    assert all(tuple(r) == RECORD_KEYS for r in report["items"])  # the documented schema
    by_name = {r["name"]: r for r in report["items"]}
    assert by_name["broken"]["error"].startswith(str(library / "broken.exr"))
    assert by_name["broken"]["outputs"] == []
    assert by_name["sky00"]["encoder"] in ("BC6H default (cpu)", "BC6H default (gpu)")
    assert by_name["sky00"]["adapter"]
    sky = read_ktx2(out / "env" / "sky00" / "skybox.ktx2")
    assert by_name["sky00"]["format"] == VkFormat(sky.vk_format).name == "BC6H_UFLOAT_BLOCK"
    assert by_name["mat00_basecolor"]["outputs"] == ["textures/mat00_basecolor.ktx2"]
    for stem, res in singles.items():  # the encoder that ran (auto: CPU ones on lavapipe)
        assert (by_name[stem]["encoder"], by_name[stem]["format"]) == (res.encoder,
                                                                       res.vk_format)
        assert res.encoder and res.vk_format.endswith("_BLOCK")
    assert report["notes"] == ["notes.md: not an environment map, image or glTF asset, skipped"]
    # staging folders and markers are gone; the second run resumes from the cache
    assert sorted(p.name for p in out.iterdir()) == ["batch-report.json", "env", "textures"]
    again = batch(str(library), "-o", str(out), "-q", "--json")
    second = json.loads(again.stdout)
    assert [r["cache_hit"] for r in second["items"] if not r["error"]] == [True] * 6
    assert product_bytes(out) == want


def test_batch_gpu_encoder_shares_one_batcher(ctx, tmp_path, monkeypatch, capsys):
    """`iblkit batch --encoder gpu`: the textures go through one GPU batcher (all of their
    chains, in its submissions), the files equal one `process_texture` each, the records name
    each encoder, its format and adapter; the rerun's cache hits ran no encoder."""
    from iblkit import TextureOptions, process_texture
    from iblkit.batch import local
    from iblkit.codecs.encoder import is_gpu_encoder
    from iblkit.texture import encoders
    from iblkit.texture.batch import infer_role

    made = []

    class Counted(local.GpuBatcher):  # the batcher the executor makes, seen from here
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(local, "GpuBatcher", Counted)
    # threads, as on a CPU driver (on a real GPU the textures go to worker processes, each
    # with its own submissions: test_texture_processes.py)
    monkeypatch.setattr(encoders, "real_gpu", lambda: False)
    lib = make_library(tmp_path / "lib", envs=0, textures=4, size=16)
    out = tmp_path / "out"
    flags = ["--encoder", "gpu", "--preset", "fast", "--jobs", "4", "--json", "-o", str(out)]
    assert main(["batch", str(lib), *flags]) == 0
    first = json.loads(capsys.readouterr().out)["items"]
    ref = tmp_path / "ref"
    singles = {f.stem: process_texture(f, infer_role(f.name),
                                       TextureOptions(preset="fast", encoder="gpu"),
                                       output_dir=ref / "textures", use_cache=False)
               for f in sorted(lib.glob("*.png"))}
    assert product_bytes(out) == product_bytes(ref) and len(product_bytes(ref)) == 4
    assert len(made) == 1 and made[0].submissions
    gpu_chains = [r for r in singles.values() if is_gpu_encoder(r.encoder)]
    assert len(gpu_chains) == 4  # BC7 sRGB, BC5, BC4 (the roughness map), BC7 linear
    assert sum(s.textures for s in made[0].submissions) >= 4
    assert sum(s.texels for s in made[0].submissions) == 4 * sum((16 >> i) ** 2
                                                                for i in range(5))
    for r in first:
        res = singles[r["name"]]
        gpu = is_gpu_encoder(res.encoder)
        assert (r["encoder"], r["format"], r["adapter"], r["cache_hit"]) == (
            res.encoder, res.vk_format, ctx.info.name if gpu else "cpu", False)
        assert r["encoder"].startswith(("iblkit-gpu-bc7-fast@", "iblkit-gpu-bc5-",
                                        "iblkit-gpu-bc4-")) == gpu
    assert main(["batch", str(lib), *flags]) == 0
    again = json.loads(capsys.readouterr().out)["items"]
    assert [(r["cache_hit"], r["adapter"]) for r in again] == [(True, "cpu")] * 4
    assert [r["encoder"] for r in again] == [r["encoder"] for r in first]


def test_batch_gpu_encoder_needs_a_gpu_preset(tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=1)
    run = batch(str(lib), "-o", str(tmp_path / "out"), "--encoder", "gpu", "--preset",
                "ispc-basic")
    assert run.returncode == 2
    assert error_lines(run.stderr) == ["iblkit: error: --preset ispc-basic: has no GPU "
                                       "encoder; with --encoder gpu use one of fast, "
                                       "default, best"]
    assert not (tmp_path / "out").exists()


def test_all_good_exits_zero(tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=2)
    run = batch(str(lib), "-o", str(tmp_path / "out"), "-q")
    assert run.returncode == 0, run.stderr
    assert len(list((tmp_path / "out" / "textures").glob("*.ktx2"))) == 2


@pytest.mark.parametrize("spec, why", [
    ("missing-folder", "no such file or folder"),
    ("nothing-*.exr", "the glob matches no file"),
])
def test_bad_spec_is_one_error_line(tmp_path, spec, why):
    run = batch(str(tmp_path / spec), "-o", str(tmp_path / "out"))
    assert run.returncode == 1
    assert run.stderr.strip().splitlines()[-1].endswith(why)
    assert not (tmp_path / "out").exists()


def test_ray_options_need_the_ray_executor(tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=1)
    run = batch(str(lib), "-o", str(tmp_path / "out"), "--address", "127.0.0.1:1")
    assert run.returncode == 2
    assert run.stderr.strip() == "iblkit: error: --address: needs --executor ray"


# --- `iblkit cache` --------------------------------------------------------------------------


@pytest.fixture
def env_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Cache:
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path / "cache"))
    c = Cache()
    c.put("ibl", "h_skybox", ".ktx2", b"s" * 2048)
    c.put("textures", "t_bc7s", ".ktx2", b"t" * 10)
    return c


def test_register_builds_parser() -> None:
    parser = argparse.ArgumentParser(prog="iblkit")
    cli.register(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["cache", "path"]).func is cli.cmd_path
    args = parser.parse_args(["cache", "ls", "ibl", "--json"])
    assert args.func is cli.cmd_ls and args.category == "ibl" and args.json
    args = parser.parse_args(["cache", "clear"])
    assert args.func is cli.cmd_clear and args.category is None
    with pytest.raises(SystemExit):
        parser.parse_args(["cache"])


def test_cli_path(env_cache: Cache, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.cmd_path(argparse.Namespace()) == 0
    assert capsys.readouterr().out.strip() == str(env_cache.root)


def test_cli_ls_table(env_cache: Cache, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.cmd_ls(argparse.Namespace(category=None, json=False)) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"cache: {env_cache.root}"
    assert out[1].split() == ["category", "file", "size"]
    assert out[2].split() == ["ibl", "h_skybox.ktx2", "2.0", "KiB"]
    assert out[3].split() == ["textures", "t_bc7s.ktx2", "10", "B"]
    assert out[4] == "total: 2 files, 2.0 KiB"


def test_cli_ls_json(env_cache: Cache, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.cmd_ls(argparse.Namespace(category="textures", json=True)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["root"] == str(env_cache.root) and doc["total_size"] == 10
    assert [(e["category"], e["file"], e["size"]) for e in doc["entries"]] == [
        ("textures", "t_bc7s.ktx2", 10)
    ]


def test_cli_clear(env_cache: Cache, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.cmd_clear(argparse.Namespace(category="ibl")) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [
        "removed 1 file (2.0 KiB) from ibl",
        f"total: removed 1 file (2.0 KiB) from {env_cache.root}",
    ]
    assert [e.name for e in env_cache.entries()] == ["t_bc7s.ktx2"]
    assert cli.cmd_clear(argparse.Namespace(category=None)) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"total: removed 1 file (10 B) from {env_cache.root}"
    assert env_cache.entries() == []


def test_cli_errors_propagate(env_cache: Cache) -> None:
    with pytest.raises(CacheError):
        cli.cmd_ls(argparse.Namespace(category="../x", json=False))
    with pytest.raises(CacheError):
        cli.cmd_clear(argparse.Namespace(category="Bad"))


def test_clear_empty_category_is_an_error(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path / "c"))
    c = Cache()
    c.put("ibl", "k", ".bin", b"x")
    with pytest.raises(SystemExit) as exc:  # a usage error: '' is no category
        main(["cache", "clear", ""])
    err = capsys.readouterr().err.splitlines()
    assert exc.value.code == 2 and len(err) == 1 and "invalid choice: ''" in err[0]
    assert c.get("ibl", "k", ".bin") is not None


# --- `iblkit info` ---------------------------------------------------------------------------


def test_info_register_parses_arguments():
    parser = argparse.ArgumentParser(prog="iblkit")
    info_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["info", "x.ktx2", "--json"])
    assert (args.file, args.json, args.func) == ("x.ktx2", True, info_cli.run)


def test_info_json_and_text(tmp_path, capsys):
    tex = make_texture(VkFormat.BC6H_UFLOAT_BLOCK, 8, 8, 6, 4, kv={"note": b"\xff\x00"})
    path = write_ktx2(tmp_path / "c.ktx2", tex, zstd_level=2)
    assert info_cli.run(argparse.Namespace(file=str(path), json=True)) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["file"] == str(path) and d["format"] == "BC6H_UFLOAT" and d["cubemap"] is True
    assert d["supercompression"] == "zstd"
    assert [lv["bytes"] for lv in d["levels"]] == [
        6 * ref_level_size(143, 8, 8, i) for i in range(4)
    ]
    assert d["keyValues"]["note"] == "0xff00"
    assert d["keyValues"]["KTXorientation"] == "rd"
    assert info_cli.run(argparse.Namespace(file=str(path), json=False)) == 0
    text = capsys.readouterr().out
    assert "BC6H_UFLOAT" in text and "cubemap" in text and "zstd" in text
    assert f"iblkit {__version__}" in text


def test_info_errors_propagate(tmp_path):
    bad = tmp_path / "bad.ktx2"
    bad.write_bytes(b"nope")
    with pytest.raises(FormatError, match="not a KTX2 file"):
        info_cli.run(argparse.Namespace(file=str(bad), json=False))
    bad.write_bytes(IDENTIFIER + b"\0" * 4)  # a KTX2 start, cut short
    with pytest.raises(FormatError, match="too short"):
        info_cli.run(argparse.Namespace(file=str(bad), json=False))
    with pytest.raises(InputError):
        info_cli.run(argparse.Namespace(file=str(tmp_path / "none.ktx2"), json=True))


# --- file-derived text is escaped before it reaches the terminal (issue 19 item 7) -----------


def test_info_escapes_key_values(tmp_path, capsys) -> None:
    tex = Ktx2Texture(vk_format=int(VkFormat.R8G8B8A8_UNORM), width=1, height=1, face_count=1,
                      levels=[np.zeros(4, np.uint8).tobytes()],
                      key_values={"evil\x1b[2J": HOSTILE.encode()[:-1], "plain": b"value"})
    path = tmp_path / "evil.ktx2"
    write_ktx2(path, tex)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and "\x9b" not in out and "\u202e" not in out
    assert "evil\\x1b[2J" in out and "\\x1b]0;pwned\\x07" in out
    assert "plain" in out and "value" in out


def test_error_lines_are_escaped(tmp_path, capsys) -> None:
    missing = tmp_path / "no\x1b[31mfile\n.ktx2"
    assert main(["info", str(missing)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\x1b" not in err and "no\\x1b[31mfile\\n.ktx2" in err


# --- `iblkit texture` and `iblkit textures` --------------------------------------------------


def test_cli_texture_json(tmp_path, capsys):
    from iblkit.cli import texture as cli_texture

    src = write_png(tmp_path / "x_albedo.png", pattern(8, 12))
    parser = argparse.ArgumentParser()
    cli_texture.register(parser.add_subparsers())
    args = parser.parse_args(["texture", str(src), "--role", "color", "-o", str(tmp_path / "o"),
                              "--json"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    (res,) = doc["results"]
    assert res["role"] == "color" and res["levels"] == 4 and Path(res["output"]).is_file()


def test_cli_size_and_format_options(tmp_path, capsys):
    from iblkit.cli import texture as cli_texture

    src = write_png(tmp_path / "x_albedo.png", pattern(40, 80))
    parser = argparse.ArgumentParser()
    cli_texture.register(parser.add_subparsers())
    args = parser.parse_args(["texture", str(src), "--role", "color", "--max-size", "32",
                              "--no-mips", "--format", "bc1", "--json", "-o", str(tmp_path / "o")])
    assert args.func(args) == 0
    (res,) = json.loads(capsys.readouterr().out)["results"]
    assert (res["width"], res["height"], res["levels"]) == (32, 16, 1)
    assert res["vk_format"] == "BC1_RGB_SRGB_BLOCK" and res["quality"]["bc7_psnr_rgb"] > 0
    args = parser.parse_args(["texture", str(src), "--role", "color", "--format", "bc1",
                              "-o", str(tmp_path / "o")])
    assert args.func(args) == 0
    assert "(BC7 " in capsys.readouterr().out
    for bad in (["--max-size", "2"], ["--format", "bc9"]):
        with pytest.raises(SystemExit):
            parser.parse_args(["texture", str(src), "--role", "color", *bad])


def _parse(argv):
    from iblkit.cli import texture as cli_texture

    parser = argparse.ArgumentParser()
    cli_texture.register(parser.add_subparsers())
    return parser.parse_args(argv)


def test_cli_zstd_flag(tmp_path, capsys):
    src = write_png(tmp_path / "c_albedo.png", pattern(12, 12))
    args = _parse(["texture", str(src), "--role", "color", "-o", str(tmp_path / "o"),
                   "--json", "--zstd"])
    assert args.zstd == 3 and args.func(args) == 0
    (res,) = json.loads(capsys.readouterr().out)["results"]
    assert res["supercompression"] == "zstd" and res["zstd_ratio"] > 0
    args = _parse(["texture", str(src), "--role", "color", "-o", str(tmp_path / "p"),
                   "--zstd", "12"])
    assert args.zstd == 12 and args.func(args) == 0
    assert "zstd ratio" in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["0", "23", "x"])
def test_cli_bad_zstd_is_a_usage_error(tmp_path, bad, capsys):
    with pytest.raises(SystemExit) as exc:
        _parse(["texture", "f.png", "--role", "color", "--zstd", bad])
    assert exc.value.code == 2 and "zstd level" in capsys.readouterr().err


def test_cli_bake_zstd_option():
    from iblkit.cli import bake as cli_bake

    parser = argparse.ArgumentParser()
    cli_bake.register(parser.add_subparsers())
    assert cli_bake.recipe_from(parser.parse_args(["bake", "e.exr", "--zstd"])).zstd == 3
    assert cli_bake.recipe_from(parser.parse_args(["bake", "e.exr", "--zstd", "19"])).zstd == 19
    assert cli_bake.recipe_from(parser.parse_args(["bake", "e.exr"])).zstd is None


def test_cli_encoder_option(tmp_path, ctx):
    src = gradient_png(tmp_path / "c.png")
    r = run_cli("texture", str(src), "--role", "color", "--encoder", "gpu", "--preset", "fast",
                "--json", "--no-cache", "-o", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["results"][0]["encoder"].startswith("iblkit-gpu-bc7-fast@")
    r = run_cli("texture", str(src), "--role", "color", "--encoder", "gpu", "--preset",
                "etcpak", "--no-cache", "-o", str(tmp_path / "o2"))
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("iblkit: error:")]
    assert r.returncode != 0 and len(errors) == 1 and "no GPU encoder" in errors[0]
    assert not (tmp_path / "o2").exists() or not any((tmp_path / "o2").iterdir())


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
    m = orm_maps(tmp_path)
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
    orm_maps(folder)
    write_png(folder / "rock_basecolor.png", pattern(24, 32))
    write_png(folder / "tree_ao.png", pattern(8, 8, 1)[..., 0].copy())  # no partner: stays
    assert _cli(["textures", str(folder), "--pack", "orm", "--json", "-o",
                 str(tmp_path / "o")]) == 0
    results = json.loads(capsys.readouterr().out)["results"]
    got = sorted((Path(r["output"]).name, r["vk_format"]) for r in results)
    assert got == [("rock_basecolor.ktx2", "BC7_SRGB_BLOCK"), ("rock_orm.ktx2", "BC7_UNORM_BLOCK"),
                   ("tree_ao.ktx2", "BC4_UNORM_BLOCK")]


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
    m = orm_maps(folder)
    write_png(m["metallic"], pattern(8, 8, 1)[..., 0].copy())  # 8x8 against 32x24: not 4:3
    write_png(folder / "rock_basecolor.png", pattern(24, 32))
    with pytest.raises(InputError, match="aspect ratios differ"):
        _cli(["textures", str(folder), "--pack", "orm", "-o", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()


def test_cli_textures_keeps_outputs_inside(tmp_path: Path, capsys) -> None:
    from iblkit.cli import main

    work = tmp_path / "a" / "b" / "c" / "work"
    work.mkdir(parents=True)
    data = "data:image/png;base64," + base64.b64encode(png_bytes(9)).decode()
    names = ["../../../../escaped", str(tmp_path / "abs" / "escaped"), "x" * 10_000]
    doc = {"images": [{"uri": data, "name": n} for n in names],
           "textures": [{"source": j} for j in range(3)],
           "materials": [{"normalTexture": {"index": j}} for j in range(3)]}
    (work / "evil.gltf").write_text(json.dumps(doc))
    assert main(["textures", str(work / "evil.gltf"), "-o", str(work / "out"), "--json"]) == 0
    outputs = [Path(r["output"]) for r in json.loads(capsys.readouterr().out)["results"]]
    # the first two names reduce to "escaped" (one image, one file); the long one is cut
    assert len(set(outputs)) == 2 and all(p.parent == work / "out" for p in outputs)
    assert sorted(p.name for p in (work / "out").iterdir()) == sorted({p.name for p in outputs})
    assert not (tmp_path / "a" / "escaped.ktx2").exists() and not (tmp_path / "abs").exists()


def test_unreadable_folder_is_one_line(tmp_path, monkeypatch, capsys) -> None:
    folder = tmp_path / "locked"
    folder.mkdir()

    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "iterdir", denied)  # root ignores chmod 000, so simulate it
    assert main(["textures", str(folder)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == [f"iblkit: error: {folder}: cannot list folder: Permission denied"]


# --- `iblkit preview` ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def preview_products(tmp_path_factory):
    """Small products from the shading reference (as tests/test_preview.py's ``env``)."""
    return shading_ref.write_products(tmp_path_factory.mktemp("env"))


def test_cli_preview_and_compare(preview_products, tmp_path, capsys):
    from iblkit.cli import main

    folder = bake_folder(preview_products, tmp_path)
    out = tmp_path / "p.png"
    assert main(["preview", str(folder), "-o", str(out), "--width", "48", "--height", "24",
                 "--yaw", "90", "--tonemap", "reinhard"]) == 0
    assert Image.open(out).size == (48, 24)
    cmp = tmp_path / "c.png"
    assert main(["preview", str(folder), "-o", str(cmp), "--width", "48", "--height", "24",
                 "--compare", "--samples", "8"]) == 0
    width, height = Image.open(cmp).size
    assert width == 144 and height > 24  # panels plus title band and colour scale
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "relative RMSE" in ln]
    assert len(lines) == 12 and "metal r=1.00" in lines[-1]
    assert all("Monte Carlo noise" in ln for ln in lines)
    jpg = tmp_path / "c.jpg"
    assert main(["preview", str(folder), "-o", str(jpg), "--width", "48", "--height", "24",
                 "--compare", "--samples", "8"]) == 0
    with Image.open(jpg) as im:
        assert im.format == "JPEG" and im.size == (width, height)
    assert main(["preview", str(folder), "-o", str(tmp_path / "r.png"), "--reference",
                 "--samples", "4", "--width", "16", "--height", "8"]) == 0
    assert main(["preview", str(tmp_path / "nowhere"), "-o", str(out)]) == 1


# --- progress display ------------------------------------------------------------------------


def test_compile_stage_has_a_display_name():
    from iblkit.cli.progress import _STAGE_NAMES

    assert "compiling GPU kernels" in _STAGE_NAMES["compile"]
