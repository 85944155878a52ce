"""What ``--sheen`` costs: one uncached default bake with and without it, GPU ms per stage.

    python benchmarks/sheen_cost.py [MAP] [--sheen-samples N ...] [--prefilter-size S]
        [--prefilter-mips M]

Prints the adapter, then per bake the wall total and the GPU time of the GGX prefilter, the
sheen cube and each LUT (timestamp queries; absent on adapters without them).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script
from benchmarks.shared_data import HDRI  # noqa: E402

DEFAULT_MAP = HDRI / "blender_sunrise.exr"


def main() -> None:
    from iblkit.cache import Cache
    from iblkit.ibl.bake import BakeRecipe, bake_environment

    ap = argparse.ArgumentParser()
    ap.add_argument("map", nargs="?", type=Path, default=DEFAULT_MAP)
    ap.add_argument("--sheen-samples", type=int, nargs="*", default=[4096, 1024])
    ap.add_argument("--prefilter-size", type=int, default=512)
    ap.add_argument("--prefilter-mips", type=int, default=10)
    args = ap.parse_args()
    base = BakeRecipe(prefilter_size=args.prefilter_size, prefilter_mips=args.prefilter_mips)
    recipes = [("no sheen", base)] + [
        (f"--sheen-samples {n}", replace(base, sheen=True, sheen_samples=n))
        for n in args.sheen_samples]
    print("| bake | total wall s | GGX prefilter GPU ms | sheen cube GPU ms | BRDF LUT GPU ms | "
          "sheen LUT GPU ms |")
    print("|---|---|---|---|---|---|")
    adapter = ""
    for label, recipe in recipes:
        with tempfile.TemporaryDirectory() as tmp:
            bake = bake_environment(args.map, recipe=recipe, use_cache=False,
                                    cache=Cache(Path(tmp)))
        m = bake.manifest
        adapter = m["adapter"]["name"]
        gpu = m["timings_ms"]["gpu"]

        def total(prefix: str, gpu: dict = gpu) -> str:
            vals = [v for k, v in gpu.items() if k == prefix or k.startswith(prefix + "[")]
            return f"{sum(vals):.1f}" if vals else "–"

        print(f"| {label} | {m['timings_ms']['total_wall'] / 1e3:.2f} | {total('prefilter')} | "
              f"{total('sheen')} | {total('brdf_lut')} | {total('sheen_lut')} |", flush=True)
    print(f"\nadapter: {adapter}")


if __name__ == "__main__":
    main()
