"""Cold start of whole bakes: cold, second and warm `iblkit bake` processes on one Mesa cache.

    python -m benchmarks.cold_bakes [--sequences 2] [--runs 3] [--encoder auto] [ENV ...]

Each sequence gets a fresh, empty Mesa shader cache (``MESA_SHADER_CACHE_DIR`` and
``XDG_CACHE_HOME`` in a new temp folder); each bake in it gets a fresh ``IBLKIT_CACHE_DIR``
and output folder, so only the driver's cache carries over: run 1 is a first bake on a fresh
machine, run 2 the next one, run 3 warm. Prints one JSON object per bake: process wall and
CPU seconds (user + system of the child), the bake's own ``compile`` stage, its encoder and
its wall stages of 0.3 s or more.
Default inputs: the bundled 512×256 sample and shared/data/hdri/blender_sunrise.exr.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.shared_data import data_dir

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "src" / "iblkit" / "data" / "sample_sunrise_512.exr"


def _default_inputs() -> list[Path]:
    sunrise = data_dir() / "hdri" / "blender_sunrise.exr"
    return [SAMPLE, sunrise] if sunrise.exists() else [SAMPLE]


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def bake_once(env: Path, mesa: Path, extra: list[str]) -> dict[str, Any]:
    """One `iblkit bake --json` in a fresh process with fresh iblkit cache and output."""
    with tempfile.TemporaryDirectory(prefix="iblkit-cold-") as tmp:
        environ = {**os.environ, "MESA_SHADER_CACHE_DIR": str(mesa),
                   "XDG_CACHE_HOME": str(mesa), "IBLKIT_CACHE_DIR": str(Path(tmp) / "cache")}
        cmd = [sys.executable, "-m", "iblkit", "bake", str(env), "-o", str(Path(tmp) / "out"),
               "--json", "-q", *extra]
        cpu0, t0 = _children_cpu(), time.perf_counter()
        proc = subprocess.run(cmd, env=environ, capture_output=True, text=True, check=False)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
        if proc.returncode != 0:
            raise SystemExit(f"{env}: bake failed ({proc.returncode}): {proc.stderr.strip()}")
        manifest = json.loads((Path(tmp) / "out" / "manifest.json").read_text())
    stages = manifest.get("timings_ms", {}).get("wall", {})
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "compile_s": round(stages.get("compile", 0.0) / 1e3, 2),
            "encoder": manifest.get("recipe", {}).get("bc6h_encoder", "gpu"),
            "stages_s": {k: round(v / 1e3, 1) for k, v in stages.items() if v >= 300}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("env", nargs="*", type=Path)
    ap.add_argument("--sequences", type=int, default=1)
    ap.add_argument("--runs", type=int, default=3, help="bakes per fresh Mesa cache")
    ap.add_argument("--encoder", default=None, help="pass --encoder to the bake")
    args = ap.parse_args(argv)
    extra = ["--encoder", args.encoder] if args.encoder else []
    for env in args.env or _default_inputs():
        for seq in range(args.sequences):
            with tempfile.TemporaryDirectory(prefix="iblkit-mesa-") as mesa:
                for run in range(args.runs):
                    row = {"env": env.name, "sequence": seq + 1, "run": run + 1,
                           "load": round(os.getloadavg()[0], 1),
                           **bake_once(env, Path(mesa), extra)}
                    print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
