"""The command line: version, error line and exit codes, the GPU report."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from iblkit import __version__
from iblkit.cli import main


def run_cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m iblkit`` as a user would, in a separate process."""
    return subprocess.run(
        [sys.executable, "-m", "iblkit", *args],
        capture_output=True, text=True, timeout=300,
        env={**os.environ, **(env or {})},
    )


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
