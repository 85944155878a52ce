"""Alias-table build (``AliasTable.from_equirect``) per part, per map size and thread count.

    python benchmarks/bench_alias_build.py [--sizes 1k,4k,8k] [--threads 1,2,4,8,16]
        [--repeat 5] [--json FILE]

Inputs are seeded synthetic half-float equirects (a bake's EXR stays half): 1024×512,
4096×2048, 8192×4096. Each round builds the table once per thread count, in turn (so a
noisy machine slows every count alike); the figures are medians over rounds of the wall
time and of this process's CPU time, split into ``scan`` (non-finite check, luminance and
weights: ``_cell_scan``), ``sweep`` (``_sweep``) and ``rest`` (the serial total, the pdf
pass, the entries), wall seconds each; ``to_bytes`` is timed after the build. Every thread
count must give the same bytes as the first (exit 1 if not). BLAS is pinned to one thread:
the luminance's small matmuls run on our own threads.
Run against another checkout with PYTHONPATH=that/src (an older alias.py without the shared
pool has ``_LUMA_THREADS`` for the luminance only; its sweep is single-threaded).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads its BLAS

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from iblkit.ibl import alias  # noqa: E402

SIZES = {"1k": (512, 1024), "4k": (2048, 4096), "8k": (4096, 8192)}
PARTS = ("scan", "sweep")


def synthetic_half(h: int, w: int) -> np.ndarray:
    """Seeded heavy-tailed radiance with black patches and one bright sun, as float16."""
    rng = np.random.default_rng(13)
    rgb = rng.random((h, w, 3), dtype=np.float32)
    rgb **= 4
    rgb *= 8.0
    rgb[: h // 8, : w // 5] = 0.0  # a black block: many light cells of weight 0
    rgb[h // 3 : h // 3 + 4, w // 2 : w // 2 + 4] = 6e4  # a sun near half's max
    return rgb.astype(np.float16)


def set_threads(n: int) -> None:
    try:
        from iblkit import chunked
    except ImportError:  # a checkout before the shared pool
        alias._LUMA_THREADS = n
    else:
        chunked.threads = n


class PartClock:
    """Wraps the module's part functions (looked up at call time) to time each call."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        scan = "_cell_scan" if hasattr(alias, "_cell_scan") else "_cell_luminance"
        for name, attr in (("scan", scan), ("sweep", "_sweep")):
            setattr(alias, attr, self._timed(name, getattr(alias, attr)))

    def _timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any) -> Any:
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*args)
            finally:
                self.wall[name] = time.perf_counter() - w0
                self.cpu[name] = time.process_time() - c0

        return call


def build_once(rgb: np.ndarray, clock: PartClock) -> tuple[dict[str, float], str]:
    w0, c0 = time.perf_counter(), time.process_time()
    table = alias.AliasTable.from_equirect(rgb)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    out = {"wall": wall, "cpu": cpu}
    for p in PARTS:
        out[f"{p}_wall"], out[f"{p}_cpu"] = clock.wall[p], clock.cpu[p]
    out["rest_wall"] = wall - sum(clock.wall[p] for p in PARTS)
    w0 = time.perf_counter()
    data = table.to_bytes()  # the bake's alias thread does this too, then writes the file
    out["to_bytes_wall"] = time.perf_counter() - w0
    return out, hashlib.sha256(data).hexdigest()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1k,4k,8k")
    ap.add_argument("--threads", default="1,2,4,8,16")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="also write the medians here")
    args = ap.parse_args(argv)
    counts = [int(t) for t in args.threads.split(",")]
    clock = PartClock()
    print(f"# {os.cpu_count()} CPUs, numpy {np.__version__}, module {alias.__file__}")
    print("| map | threads | build wall (s) | build CPU (s) | scan | sweep | rest | to_bytes |")
    print("|---|---|---|---|---|---|---|---|")
    results: list[dict[str, Any]] = []
    ok = True
    for size in args.sizes.split(","):
        h, w = SIZES[size]
        rgb = synthetic_half(h, w)
        runs: dict[int, list[dict[str, float]]] = {t: [] for t in counts}
        digests: dict[int, set[str]] = {t: set() for t in counts}
        for _ in range(args.repeat):
            for t in counts:  # alternate the counts within a round
                set_threads(t)
                run, digest = build_once(rgb, clock)
                runs[t].append(run)
                digests[t].add(digest)
        want = digests[counts[0]]
        for t in counts:
            med = {k: statistics.median(r[k] for r in runs[t]) for k in runs[t][0]}
            same = digests[t] == want and len(want) == 1
            ok &= same
            results.append({"map": f"{w}x{h}", "threads": t, "same_bytes": same, **med})
            print(f"| {w}×{h} | {t} | {med['wall']:.3f} | {med['cpu']:.3f} | "
                  f"{med['scan_wall']:.3f} | {med['sweep_wall']:.3f} | {med['rest_wall']:.3f} | "
                  f"{med['to_bytes_wall']:.3f} |"
                  + ("" if same else " **bytes differ**"))
        del rgb
    print(f"bytes equal across thread counts: {'yes' if ok else 'NO'}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
