"""Accuracy of the GGX prefilter on the shared HDRIs, with and without source-mip selection.

For every map in shared/data/hdri: box-downsample to a 256 x 128 equirect, build a 64-texel
source cube from it in numpy (bilinear lookups, 2x2 box mips), prefilter to 64^2 x 6 mips
with at least 1024 taps on the GPU, and compare mips 1..5 against the float64 direct
summation over all 256 x 128 equirect pixels (tests/reference/specular_ref.py). Prints a
markdown table of mean / p95 relative error (luminance) per mip. ``--budget 0 --alpha-bias 0``
is the earlier tap rule; ``--quick`` runs sunrise and studio only. ``--schedules`` compares
one thread per texel (``max_lanes=1``) with the default shared-tap schedule instead of mip
selection on and off, on every map including the Radiance .hdr, and adds the largest
relative difference between the two outputs.

    python benchmarks/bench_prefilter_accuracy.py [--quick] [--schedules] [--bias B]
        [--alpha-bias A] [--budget S] [--samples N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import OpenEXR

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script
sys.path.insert(0, str(ROOT / "tests"))

from benchmarks.shared_data import HDRI  # noqa: E402
from iblkit.gpu import get_context  # noqa: E402
from iblkit.gpu.textures import read_level  # noqa: E402
from iblkit.ibl.prefilter import (  # noqa: E402
    DEFAULT_ALPHA_BIAS,
    DEFAULT_MIP_BIAS,
    DEFAULT_TAP_BUDGET,
    GROUP_SIZE,
    PrefilterConfig,
    mip_roughness,
    prefilter,
)
from iblkit.io.hdr import load_hdr  # noqa: E402
from reference import specular_ref as ref  # noqa: E402

LUMA = np.array([0.2126, 0.7152, 0.0722])


def load_equirect(path: Path, width: int = 256) -> np.ndarray:
    if path.suffix == ".hdr":
        rgb = load_hdr(path).pixels.astype(np.float64)
    else:
        rgb = OpenEXR.File(str(path)).channels()["RGB"].pixels.astype(np.float64)
    h, w = rgb.shape[:2]
    f = w // width
    return rgb[: h - h % f, : w - w % f].reshape(h // f, f, w // f, f, 3).mean(axis=(1, 3))


def reference(env, size, mips) -> list[np.ndarray]:
    """Luminance of the float64 direct summation for mips 1..mips-1."""
    return [ref.prefilter_direct(env, ref.cube_face_dirs(max(1, size >> m)),
                                 mip_roughness(m, mips) ** 2) @ LUMA for m in range(1, mips)]


def luminance(ctx, out, mips) -> list[np.ndarray]:
    return [read_level(ctx, out, m)[..., :3].astype(np.float64) @ LUMA for m in range(1, mips)]


def errors(got, want) -> list[np.ndarray]:
    return [np.abs(g - w) / np.maximum(w, 1e-6) for g, w in zip(got, want, strict=True)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bias", type=float, default=DEFAULT_MIP_BIAS)
    ap.add_argument("--alpha-bias", type=float, default=DEFAULT_ALPHA_BIAS)
    ap.add_argument("--budget", type=int, default=DEFAULT_TAP_BUDGET)
    ap.add_argument("--quick", action="store_true", help="sunrise and studio only")
    ap.add_argument("--schedules", action="store_true",
                    help="one thread per texel vs shared taps, instead of mip selection")
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--mips", type=int, default=6)
    args = ap.parse_args()
    ctx = get_context()
    size, mips = args.size, args.mips
    t0 = time.perf_counter()
    head = " | ".join(f"r={mip_roughness(m, mips):.1f}" for m in range(1, mips))
    print(f"GGX prefilter, {size}^2 x {mips} mips, >= {args.samples} taps, budget "
          f"{args.budget}, bias {args.bias} + {args.alpha_bias} alpha, source 64^2 cube "
          f"from a 256x128 equirect; mean / p95 relative luminance error "
          f"vs direct summation over the equirect pixels ({ctx.info.label})\n")
    column = "threads per texel" if args.schedules else "mip select"
    print(f"| map | {column} | {head} |" + (" max rel. diff |" if args.schedules else ""))
    print("|---|---|" + "---|" * (mips - 1 + args.schedules))
    paths = sorted(HDRI.glob("*.exr"))
    if args.schedules:
        paths = sorted(paths + list(HDRI.glob("*.hdr")))
    if args.quick:
        paths = [p for p in paths if p.stem in ("blender_sunrise", "blender_studio")]
    # (label, mip_select, max_lanes) per row
    variants = ([("1", True, 1), (f"up to {GROUP_SIZE}", True, GROUP_SIZE)] if args.schedules
                else [("yes", True, GROUP_SIZE), ("no (lod 0)", False, GROUP_SIZE)])
    for path in paths:
        env = load_equirect(path)
        src = ref.upload_cube(ctx, ref.box_mips(ref.equirect_bilinear(env,
                                                                       ref.cube_face_dirs(64))))
        want = reference(env, size, mips)
        first = None
        for label, sel, lanes in variants:
            out = prefilter(ctx, src, PrefilterConfig(size=size, mip_count=mips,
                            samples=args.samples, mip_bias=args.bias, alpha_bias=args.alpha_bias,
                            budget=args.budget, mip_select=sel, max_lanes=lanes))
            got = luminance(ctx, out, mips)
            cells = " | ".join(f"{e.mean():.2e} / {np.percentile(e, 95):.2e}"
                               for e in errors(got, want))
            if args.schedules and first is not None:
                diff = max(float(np.max(np.abs(g - f) / np.maximum(f, 1e-6)))
                           for g, f in zip(got, first, strict=True))
                cells += f" | {diff:.2e}"
            elif args.schedules:
                cells += " | –"
            first = got
            name = path.name if path.suffix == ".hdr" else path.stem
            print(f"| {name} | {label} | {cells} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
