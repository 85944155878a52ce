"""Accuracy of the GGX prefilter on the shared HDRIs, with and without source-mip selection.

For every map in shared/data/hdri: box-downsample to a 256 x 128 equirect, build a 64-texel
source cube from it in numpy (bilinear lookups, 2x2 box mips), prefilter to 64^2 x 6 mips
with at least 1024 taps on the GPU, and compare mips 1..5 against the float64 direct
summation over all 256 x 128 equirect pixels (tests/reference/specular_ref.py). Prints a
markdown table of mean / p95 relative error (luminance) per mip. ``--budget 0 --alpha-bias 0``
is the earlier tap rule; ``--quick`` runs sunrise and studio only.

    python benchmarks/bench_prefilter_accuracy.py [--quick] [--bias B] [--alpha-bias A]
        [--budget S] [--samples N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import OpenEXR

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from iblkit.gpu import get_context  # noqa: E402
from iblkit.gpu.textures import read_level  # noqa: E402
from iblkit.ibl.prefilter import (  # noqa: E402
    DEFAULT_ALPHA_BIAS,
    DEFAULT_MIP_BIAS,
    DEFAULT_TAP_BUDGET,
    mip_roughness,
    prefilter,
)
from reference import specular_ref as ref  # noqa: E402

HDRI = ROOT.parent / "shared" / "data" / "hdri"
LUMA = np.array([0.2126, 0.7152, 0.0722])


def load_equirect(path: Path, width: int = 256) -> np.ndarray:
    rgb = OpenEXR.File(str(path)).channels()["RGB"].pixels.astype(np.float64)
    h, w = rgb.shape[:2]
    f = w // width
    return rgb[: h - h % f, : w - w % f].reshape(h // f, f, w // f, f, 3).mean(axis=(1, 3))


def errors(ctx, out, env, size, mips) -> list[np.ndarray]:
    res = []
    for m in range(1, mips):
        got = read_level(ctx, out, m)[..., :3].astype(np.float64) @ LUMA
        want = ref.prefilter_direct(env, ref.cube_face_dirs(max(1, size >> m)),
                                    mip_roughness(m, mips) ** 2) @ LUMA
        res.append(np.abs(got - want) / np.maximum(want, 1e-6))
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bias", type=float, default=DEFAULT_MIP_BIAS)
    ap.add_argument("--alpha-bias", type=float, default=DEFAULT_ALPHA_BIAS)
    ap.add_argument("--budget", type=int, default=DEFAULT_TAP_BUDGET)
    ap.add_argument("--quick", action="store_true", help="sunrise and studio only")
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
    print(f"| map | mip select | {head} |")
    print("|---|---|" + "---|" * (mips - 1))
    paths = sorted(HDRI.glob("*.exr"))
    if args.quick:
        paths = [p for p in paths if p.stem in ("blender_sunrise", "blender_studio")]
    for path in paths:
        env = load_equirect(path)
        src = ref.upload_cube(ctx, ref.box_mips(ref.equirect_bilinear(env,
                                                                       ref.cube_face_dirs(64))))
        for sel in (True, False):
            out = prefilter(ctx, src, size=size, mip_count=mips, samples=args.samples,
                            mip_bias=args.bias, alpha_bias=args.alpha_bias,
                            budget=args.budget, mip_select=sel)
            cells = " | ".join(f"{e.mean():.2e} / {np.percentile(e, 95):.2e}"
                               for e in errors(ctx, out, env, size, mips))
            print(f"| {path.stem} | {'yes' if sel else 'no (lod 0)'} | {cells} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
