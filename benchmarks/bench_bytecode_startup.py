"""What missing bytecode costs a fresh process: a cached ``iblkit bake`` with and without.

    python benchmarks/bench_bytecode_startup.py [--repeat 5] [--json FILE]

Bakes the shared sunrise map once to fill a private cache, then runs the same bake (every
product a cache hit) in fresh processes, alternating: ``with`` finds the installed bytecode;
``without`` points ``PYTHONPYCACHEPREFIX`` at an empty folder with
``PYTHONDONTWRITEBYTECODE=1``, so numpy, wgpu and iblkit are compiled from source in every
process, as on a machine that sets that variable and installed with ``pip --no-compile``.
Prints the median wall time of each (seconds). Exits 1 when a bake fails.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script


def bake(env: dict[str, str], src: Path, out: Path) -> float:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "iblkit", "bake", str(src), "-o", str(out),
                           "--json", "-q"], env=env, capture_output=True, text=True,
                          check=False)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"bench_bytecode_startup: bake failed: {done.stderr.strip()}")
    return wall


def main() -> int:
    from benchmarks.api import data_dir

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    src = data_dir() / "hdri" / "blender_sunrise.exr"
    with tempfile.TemporaryDirectory() as tmp:
        base = {**os.environ, "IBLKIT_CACHE_DIR": str(Path(tmp) / "cache")}
        base.pop("PYTHONPYCACHEPREFIX", None)
        bake(base, src, Path(tmp) / "fill")  # fills the cache (and writes no bytecode)
        envs = {"with": base,
                "without": {**base, "PYTHONDONTWRITEBYTECODE": "1",
                            "PYTHONPYCACHEPREFIX": str(Path(tmp) / "no-bytecode")}}
        walls: dict[str, list[float]] = {k: [] for k in envs}
        for r in range(args.repeat):
            for name, env in envs.items():
                walls[name].append(bake(env, src, Path(tmp) / f"{name}{r}"))
    out = {k: {"median_s": round(statistics.median(v), 3),
               "range_s": [round(min(v), 3), round(max(v), 3)]} for k, v in walls.items()}
    out["load_average_end"] = os.getloadavg()
    print(json.dumps(out))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
