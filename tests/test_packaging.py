"""What ships beside the code: the pyproject metadata and the README's advice (issue 18 item 8)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_readme_suggests_no_pipe_into_cache_clear():
    assert not re.search(r"\|\s*iblkit cache clear", (ROOT / "README.md").read_text())

# --- `iblkit bake` options (issue 16): --layout, --rotate, --nonfinite, sh, warnings ---------


def test_pyproject_license_is_an_spdx_string():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert isinstance(doc["project"]["license"], str)
    (setuptools,) = [r for r in doc["build-system"]["requires"] if r.startswith("setuptools")]
    assert tuple(map(int, setuptools.split(">=")[1].split("."))) >= (77,)
