"""GPU time per mip of the GGX prefilter: one thread per texel against shared taps.

The sunrise EXR is resampled to a cube with its mip chain, as in the harness's ``prefilter``
workload; then the prefilter runs at 256² × 8 and 512² × 10 mips (1024 samples), once with
``max_lanes=1`` (one thread per texel: the earlier schedule, same taps and lods) and once
with the default (up to 256 threads share a texel's taps, ``lanes_per_texel``). Each case
runs once to compile and warm up, then ``--repeat`` times; the table gives the median GPU
ms per mip from timestamp queries (wall ms of submit-and-read-back if the adapter has no
timestamps), threads per texel and taps per thread, and the largest relative difference
between the two schedules' outputs (float16 rounding of different summation orders).

    python benchmarks/bench_prefilter_speed.py [--repeat 5] [--sizes 256x8,512x10]

The map is read from the shared data (``benchmarks/shared_data.py`` says where).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script
from benchmarks.shared_data import HDRI
from iblkit.gpu import PassTimer, get_context
from iblkit.gpu.resources import wait_idle
from iblkit.gpu.textures import read_level
from iblkit.ibl.cubemap import equirect_to_cube, face_size_for, generate_cube_mips
from iblkit.ibl.prefilter import (
    GROUP_SIZE,
    PrefilterConfig,
    lanes_per_texel,
    mip_roughness,
    prefilter,
    prefilter_taps,
)
from iblkit.io.hdr import load_hdr

ROOT = Path(__file__).resolve().parents[1]
SUNRISE = HDRI / "blender_sunrise.exr"
SAMPLES = 1024
SCHEDULES = (("1 thread/texel", 1), ("shared taps", GROUP_SIZE))


def timed_run(ctx, source, size: int, mips: int, max_lanes: int) -> tuple[list[float], float]:
    """Per-mip GPU ms (or one wall figure in mip 0's place) and the wall ms of one run."""
    timer = PassTimer(ctx)
    t0 = time.perf_counter()
    prefilter(ctx, source, PrefilterConfig(size=size, mip_count=mips, samples=SAMPLES,
              max_lanes=max_lanes), timer=timer)
    wait_idle(ctx)
    wall = (time.perf_counter() - t0) * 1e3
    got = timer.results()
    per_mip = [got.get(f"prefilter[{m}]", 0.0) for m in range(mips)] if got else [wall]
    return per_mip, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sizes", default="256x8,512x10", help="face x mips, comma-separated")
    args = ap.parse_args()
    ctx = get_context()
    img = load_hdr(SUNRISE)
    cube = equirect_to_cube(ctx, img.pixels, face_size_for(img.pixels.shape[1]))
    generate_cube_mips(ctx, cube.texture)
    wait_idle(ctx)
    src = cube.texture
    timed = PassTimer(ctx).gpu_timed
    print(f"GGX prefilter, sunrise, source {src.width}² × {src.mip_level_count} mips, "
          f"{SAMPLES} samples; median of {args.repeat}; "
          f"{'GPU ms (timestamps)' if timed else 'wall ms (no timestamps)'}; {ctx.info.label}")
    for spec in args.sizes.split(","):
        size, mips = (int(v) for v in spec.split("x"))
        taps = [len(prefilter_taps(mip_roughness(m, mips), SAMPLES, src.width,
                                   src.mip_level_count, max(1, size >> m)))
                for m in range(mips)]
        texels = [6 * max(1, size >> m) ** 2 for m in range(mips)]
        samples = sum(t * n for t, n in zip(taps, texels, strict=True))
        outputs, runs = {}, {name: [] for name, _ in SCHEDULES}
        for name, max_lanes in SCHEDULES:
            out = prefilter(ctx, src, PrefilterConfig(size=size, mip_count=mips, samples=SAMPLES,
                            max_lanes=max_lanes))
            outputs[name] = [read_level(ctx, out, m)[..., :3].astype(np.float64)
                             for m in range(mips)]
        for _ in range(args.repeat):  # alternate, so drifting clocks or load hit both alike
            for name, max_lanes in SCHEDULES:
                runs[name].append(timed_run(ctx, src, size, mips, max_lanes))
        medians = {name: ([statistics.median(r[0][m] for r in rs) for m in range(len(rs[0][0]))],
                          statistics.median(r[1] for r in rs)) for name, rs in runs.items()}
        diff = max(float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-6)))
                   for a, b in zip(*outputs.values(), strict=True))
        print(f"\n{size}² × {mips} mips: {samples / 1e6:.1f} M texture samples; largest "
              f"relative difference between the schedules {diff:.2e}")
        print("| mip | face | taps | threads/texel | taps/thread | "
              + " | ".join(f"{n} ms" for n, _ in SCHEDULES) + " |")
        print("|---|---|---|---|---|" + "---|" * len(SCHEDULES))
        if timed:
            for m in range(mips):
                lanes = lanes_per_texel(texels[m], taps[m])
                cells = " | ".join(f"{medians[n][0][m]:.3f}" for n, _ in SCHEDULES)
                print(f"| {m} | {max(1, size >> m)} | {taps[m]} | {lanes} | "
                      f"{-(-taps[m] // lanes)} | {cells} |")
        totals = " | ".join(f"**{sum(medians[n][0]):.3f}**" for n, _ in SCHEDULES)
        print(f"| all | | | | | {totals} |")
        walls = ", ".join(f"{n} {medians[n][1]:.1f}" for n, _ in SCHEDULES)
        rate = ", ".join(f"{n} {samples / sum(medians[n][0]) / 1e6:.3g}" for n, _ in SCHEDULES)
        print(f"wall ms (submit to idle): {walls}; G samples/s: {rate}")


if __name__ == "__main__":
    main()
