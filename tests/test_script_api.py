"""The README's Python snippet, pasted into a plain script without a ``__main__`` guard."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from iblkit.cli.demo import sample_path

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_snippet() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 1, "the README has one Python snippet"
    return blocks[0]


def test_readme_snippet_runs_as_a_plain_script(tmp_path: Path) -> None:
    shutil.copy(sample_path(), tmp_path / "studio.exr")
    # 256² is above the size from which BC7 strips go to worker processes
    rng = np.random.default_rng(1)
    img = (rng.random((256, 256, 3)) * 255).astype(np.uint8)
    Image.fromarray(img).save(tmp_path / "albedo.png")
    script = tmp_path / "snippet.py"
    # no guard on purpose: worker processes must not run this file again
    script.write_text('print("SCRIPT-STARTED", flush=True)\n' + readme_snippet())
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("SCRIPT-STARTED") == 1, r.stdout
    assert "Error" not in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "encoding in-process" not in r.stderr  # the worker processes did the BC7 strips
    assert (tmp_path / "studio_ibl" / "prefiltered.ktx2").is_file()
    assert (tmp_path / "out" / "albedo.ktx2").is_file()
