"""``iblkit batch``'s local executor on textures with the GPU encoders: one shared GpuBatcher
against one submission per texture (issue 14 item 5).

    python benchmarks/bench_batch_textures.py [--count 24] [--size 256] [--preset fast]
        [--jobs N] [--runs 3]

Writes ``--count`` PNGs (tests/batch_data.py: roles cycled basecolor / normal / roughness /
orm, so BC7 sRGB, BC5, BC4 on the CPU and BC7 linear mix) and runs ``run_batch`` on them with
``encoder="gpu"``, no cache, ``--runs`` times per mode after one warm-up (pipeline compile),
the modes alternating: ``shared`` (one GpuBatcher, default budget, its ``on_submit`` counting
submissions) and ``alone`` (``gpu_batch=False``). Prints medians (wall s, textures/s, process
CPU s, submissions) and checks that both modes write the same bytes (exit 1 otherwise).
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def run_once(lib: Path, out: Path, mode: str, args: argparse.Namespace) -> dict[str, float]:
    from iblkit.batch import run_batch
    from iblkit.codecs.gpu_batch import GpuBatcher, Submission

    seen: list[Submission] = []
    opts = {"encoder": "gpu", "preset": args.preset}
    c0, t0 = time.process_time(), time.perf_counter()
    if mode == "shared":
        with GpuBatcher(on_submit=seen.append) as batcher:
            report = run_batch(lib, out, texture_options=opts, use_cache=False, jobs=args.jobs,
                               gpu_batch=batcher)
    else:
        report = run_batch(lib, out, texture_options=opts, use_cache=False, jobs=args.jobs,
                           gpu_batch=False)
    wall = time.perf_counter() - t0
    if report.failed:
        raise SystemExit(f"{mode}: {report.failed[0]['error']}")
    gpu = sum(r["adapter"] != "cpu" for r in report.records)
    return {"wall": wall, "cpu": time.process_time() - c0,
            "subs": len(seen) if mode == "shared" else gpu, "gpu_textures": gpu}


def _bytes(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "textures").iterdir())}


def main(argv: list[str] | None = None) -> int:
    from batch_data import make_library
    from iblkit.gpu import get_context

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=24)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--preset", default="fast", choices=("fast", "default", "best"))
    ap.add_argument("--jobs", type=int, default=None, help="texture threads (default as iblkit)")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    logging.getLogger("iblkit").setLevel(logging.ERROR)  # the sources' per-file notes
    print(f"adapter: {get_context().info.label}")
    with tempfile.TemporaryDirectory(prefix="iblkit-bench-batch-tex-") as tmp:
        root = Path(tmp)
        lib = make_library(root / "lib", 0, args.count, args.size)
        warm = make_library(root / "warm", 0, 4, 16)
        print(f"{args.count} textures of {args.size}², preset {args.preset}, "
              f"jobs {args.jobs or 'default'}")
        for mode in ("shared", "alone"):  # warm-up: compile, worker start
            run_once(warm, root / f"warm-{mode}", mode, args)
        rows: dict[str, list[dict[str, float]]] = {"shared": [], "alone": []}
        for r in range(args.runs):
            for mode in (("shared", "alone") if r % 2 == 0 else ("alone", "shared")):
                rows[mode].append(run_once(lib, root / f"{mode}{r}", mode, args))
        same = all(_bytes(root / f"shared{r}") == _bytes(root / f"alone{r}")
                   for r in range(args.runs))
    print(f"same bytes shared and alone: {same}")
    print("| mode | textures/s | wall s | CPU s | GPU textures | submissions |")
    print("|---|---|---|---|---|---|")
    for mode, runs in rows.items():
        def med(key: str, runs: list[dict[str, float]] = runs) -> float:
            return statistics.median(x[key] for x in runs)
        print(f"| {mode} | {args.count / med('wall'):.2f} | {med('wall'):.2f} | "
              f"{med('cpu'):.2f} | {med('gpu_textures'):.0f} | {med('subs'):.0f} |")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
