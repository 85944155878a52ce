"""Which BC6H encoder ``--encoder auto`` picks on this machine, and that it changes no GPU bytes.

    python -m benchmarks.encoder_check [ENV]     # default: the bundled 512×256 sample

Bakes ENV three times in fresh processes with fresh iblkit caches (``--encoder auto``, ``gpu``
and ``cpu``) and prints one JSON object: the adapter and its type, what ``auto`` resolved to,
each bake's skybox and prefiltered XXH3-128 and wall time. Exits 1 when ``auto`` is not the GPU
kernel on a real GPU (or not ispc-texcomp on a CPU driver), or when ``auto``'s products differ
from those of the encoder it resolved to. Compare the printed ``gpu`` hashes with a bake of
the main branch to confirm the GPU bytes are unchanged.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "src" / "iblkit" / "data" / "sample_sunrise_512.exr"


def bake(env: Path, encoder: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="iblkit-enc-") as tmp:
        environ = {**os.environ, "IBLKIT_CACHE_DIR": str(Path(tmp) / "cache")}
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "iblkit", "bake", str(env), "-o",
                               str(Path(tmp) / "out"), "--json", "-q", "--encoder", encoder],
                              env=environ, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"{env}: bake --encoder {encoder} failed: {proc.stderr.strip()}")
        m = json.loads((Path(tmp) / "out" / "manifest.json").read_text())
    return {"resolved": m["recipe"]["bc6h_encoder"], "name": m["recipe"]["bc6h_encoder_name"],
            "adapter": m["adapter"]["name"], "adapter_type": m["adapter"]["adapter_type"],
            "hashes": {p: m["products"][p]["xxh3_128"] for p in ("skybox", "prefiltered")},
            "wall_s": round(wall, 2)}


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m benchmarks.encoder_check",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("env", nargs="?", type=Path, default=SAMPLE,
                        help="environment map to bake (default: the bundled sample)")
    env = parser.parse_args(argv).env
    if not env.is_file():
        parser.error(f"{env}: no such file")
    runs = {enc: bake(env, enc) for enc in ("auto", "gpu", "cpu")}
    auto = runs["auto"]
    expected = "cpu" if auto["adapter_type"] == "CPU" else "gpu"
    ok = auto["resolved"] == expected and auto["hashes"] == runs[expected]["hashes"]
    print(json.dumps({"ok": ok, "expected": expected, **runs}, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
