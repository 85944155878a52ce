"""Per-kernel compile cost: pipeline creation and the first (tiny) dispatch vs a second one.

Run in a fresh process; point the driver's shader cache at an empty folder for a cold figure::

    MESA_SHADER_CACHE_DIR=$(mktemp -d) python -m benchmarks.cold_compile [--only bc6h_default]

lavapipe compiles a compute shader to machine code at its first dispatch, not when the pipeline
is created, so each kernel is timed as create + first tiny run (cold) and a second tiny run
(warm); the difference is the compile. Prints one JSON object per kernel.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def _cases(ctx: Any) -> dict[str, Callable[[], None]]:
    from iblkit.codecs.bc6h import QUALITY, encode_bc6h, upload_half
    from iblkit.codecs.bc6h_quality import bc6h_rmsle
    from iblkit.gpu.resources import wait_idle
    from iblkit.ibl.brdf_lut import brdf_lut
    from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
    from iblkit.ibl.irradiance import irradiance
    from iblkit.ibl.prefilter import PrefilterConfig, prefilter

    rng = np.random.default_rng(1)
    rgb = rng.random((8, 16, 3), np.float32) * 4
    state: dict[str, Any] = {}

    def cube() -> Any:  # built by the first case that needs it (equirect_to_cube runs first)
        if "cube" not in state:
            state["cube"] = equirect_to_cube(ctx, rgb, 8).texture
        return state["cube"]

    half = (rng.random((1, 8, 8, 3)) * 4).astype(np.float16)

    def run(fn: Callable[[], Any]) -> Callable[[], None]:
        def go() -> None:
            fn()
            wait_idle(ctx)
        return go

    cases = {
        "equirect_to_cube": run(lambda: state.update(cube=equirect_to_cube(ctx, rgb, 8).texture)),
        "cube_downsample": run(lambda: generate_cube_mips(ctx, cube())),
        "irradiance": run(lambda: irradiance(ctx, cube(), size=4)),
        "prefilter": run(lambda: prefilter(ctx, cube(), PrefilterConfig(size=4, mip_count=1,
                                           samples=16))),
        "brdf_lut": run(lambda: brdf_lut(ctx, size=8, samples=64)),
    }
    tex = upload_half(ctx, half)
    for q in QUALITY:
        cases[f"bc6h_{q}"] = run(lambda q=q: encode_bc6h(ctx, tex, quality=q))
    blocks = bytes(8 * 16)  # 2x2 blocks of zeros: any valid BC6H data will do
    cases["bc6h_rmsle"] = run(lambda: bc6h_rmsle(ctx, tex, [blocks], [0]))
    return cases


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated case names")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    from iblkit.gpu import get_context

    ctx = get_context()
    print(json.dumps({"case": "context", "s": round(time.perf_counter() - t0, 3),
                      "adapter": ctx.info.label}), flush=True)
    t0 = time.perf_counter()
    cases = _cases(ctx)
    print(json.dumps({"case": "setup",
                      "s": round(time.perf_counter() - t0, 3)}), flush=True)
    wanted = [c for c in args.only.split(",") if c] or list(cases)
    for name in wanted:
        t0 = time.perf_counter()
        cases[name]()
        t1 = time.perf_counter()
        cases[name]()
        t2 = time.perf_counter()
        print(json.dumps({"case": name, "first_s": round(t1 - t0, 3),
                          "second_s": round(t2 - t1, 3)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
