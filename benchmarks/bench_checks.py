"""Times that used to be test assertions: a tests' wall-clock limit fails on a busy machine
and says nothing on a fast one, so they are measured here instead.

    python benchmarks/bench_checks.py [--repeat N]

- absurd EXR: how long `load_hdr` + `probe_hdr` take to reject a header claiming
  100000×100000 pixels (the test checks it allocates under 4 MB; this was `< 1 s`);
- demo pictures: `write_demo_pictures` (preview.png + compare.png, 480×240) over a small bake
  of a synthetic map (this was `< 20 s` in tests/test_preview.py).

Prints a markdown table: median (min–max) seconds of N repetitions.
"""

from __future__ import annotations

import argparse
import statistics
import struct
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def _write_exr(path: Path, rgb: np.ndarray) -> Path:
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}).write(str(path))
    return path


def _absurd_exr(work: Path) -> Callable[[], None]:
    from iblkit.errors import InputError
    from iblkit.io.hdr import load_hdr, probe_hdr

    path = _write_exr(work / "big.exr", np.ones((8, 8, 3), np.float32))
    data = bytearray(path.read_bytes())
    tag = b"dataWindow\x00box2i\x00"
    at = data.find(tag) + len(tag) + 4
    data[at + 8 : at + 16] = struct.pack("<ii", 99999, 99999)  # xMax, yMax
    path.write_bytes(bytes(data))

    def run() -> None:
        for fn in (load_hdr, probe_hdr):
            try:
                fn(path)
            except InputError:
                continue
            raise SystemExit("bench_checks: the absurd EXR was accepted")

    return run


def _demo_pictures(work: Path) -> Callable[[], None]:
    from iblkit.ibl.bake import BakeRecipe, bake_environment
    from iblkit.preview.compare import write_demo_pictures

    rng = np.random.default_rng(3)
    rgb = rng.gamma(0.5, 2.0, (64, 128, 3)).astype(np.float32)
    src = _write_exr(work / "env.exr", rgb)
    folder = work / "bake"
    recipe = BakeRecipe(face_size=32, irradiance_size=8, prefilter_size=32, prefilter_mips=6,
                        samples=64, lut_size=32, compress=False)
    bake_environment(src, output_dir=folder, recipe=recipe, use_cache=False)
    return lambda: write_demo_pictures(folder, work / "demo")


def _times(fn: Callable[[], None], repeat: int) -> list[float]:
    fn()  # warm-up: pipelines compiled, files in the page cache
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rows = ["| check | former test limit (s) | median (s) | min–max (s) |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="iblkit-bench-checks-") as tmp:
        work = Path(tmp)
        for name, limit, make in (("absurd EXR rejected", 1.0, _absurd_exr),
                                  ("demo pictures", 20.0, _demo_pictures)):
            t = _times(make(work), args.repeat)
            rows.append(f"| {name} | {limit:g} | {statistics.median(t):.4f} | "
                        f"{min(t):.4f}–{max(t):.4f} |")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
