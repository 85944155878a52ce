"""Issue 14's bar for the CPU BC7 default: never more than 0.05 dB below raw ispc-texcomp
``basic`` (RGB), never below it in alpha, and no slower, on every corpus texture.

    python benchmarks/bench_bc7_default.py [--runs N] [--size N] [--pbr-crop N] [--json OUT]

Both encoders run through ``IspcBc7Encoder`` (the same parallel strips on every core; raw is
``opaque_exact=False``: ispc-texcomp's own blocks), timed alternately run by run so that
load changes hit both alike: the median wall time and the median process CPU time of each.
Quality: PSNR of the texture2ddecoder decode against the input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import texture2ddecoder

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script
from benchmarks.shared_data import PBR
from benchmarks.texture_corpus import generated, shared_pbr
from iblkit.codecs.bc7 import IspcBc7Encoder, bc7_encoder


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255**2 / mse)


def decode(data: bytes, w: int, h: int) -> np.ndarray:
    out = np.frombuffer(texture2ddecoder.decode_bc7(data, w, h), np.uint8)
    return out.reshape(h, w, 4)[..., [2, 1, 0, 3]]


def opaque_exact(src: np.ndarray, dec: np.ndarray) -> bool:
    """Whether every 4×4 block that is opaque in ``src`` decodes with alpha 255 only."""
    h, w = src.shape[:2]
    blocks = lambda a: a[..., 3].reshape(h // 4, 4, w // 4, 4).transpose(0, 2, 1, 3)  # noqa: E731
    opaque = np.all(blocks(src) == 255, axis=(2, 3))
    return bool(np.all(blocks(dec)[opaque] == 255))


def run(runs: int, size: int, crop: int) -> dict:
    images = [c for c in shared_pbr(PBR, crop) + generated(size) if c.kind == "color"]
    rows = []
    for img in images:
        h, w = img.rgba.shape[:2]
        encoders = {"raw basic": IspcBc7Encoder("basic", alpha=img.alpha, opaque_exact=False),
                    "default": bc7_encoder("default", alpha=img.alpha)}
        wall: dict[str, list[float]] = {k: [] for k in encoders}
        cpu: dict[str, list[float]] = {k: [] for k in encoders}
        out: dict[str, bytes] = {}
        for _ in range(runs):
            for k, enc in encoders.items():
                t0, c0 = time.perf_counter(), time.process_time()
                out[k] = enc.encode(img.rgba)
                wall[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
        row: dict = {"image": img.name}
        for k in encoders:
            dec = decode(out[k], w, h)
            row[k] = {"psnr_rgb": psnr(img.rgba[..., :3], dec[..., :3]),
                      "psnr_alpha": psnr(img.rgba[..., 3], dec[..., 3]),
                      "opaque_exact": opaque_exact(img.rgba, dec),
                      "wall_s": statistics.median(wall[k]), "cpu_s": statistics.median(cpu[k])}
        rows.append(row)
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    return {"rows": rows, "encoder": bc7_encoder("default", alpha=False).name,
            "environment": {"cpus": os.cpu_count(), "runs": runs, "size": size, "crop": crop,
                            "loadavg_end": load, "date": time.strftime("%Y-%m-%d %H:%M")}}


def _db(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:.2f}"


def markdown(result: dict) -> str:
    lines = ["| image | raw basic RGB / α | default RGB / α | Δ RGB | wall raw → default (s) "
             "| wall ratio | CPU raw → default (s) | CPU ratio | bar |",
             "|---|---|---|---|---|---|---|---|---|"]
    totals = {"raw basic": [0.0, 0.0], "default": [0.0, 0.0]}
    for r in result["rows"]:
        a, b = r["raw basic"], r["default"]
        both_inf = math.isinf(a["psnr_rgb"]) and math.isinf(b["psnr_rgb"])
        delta = 0.0 if both_inf else b["psnr_rgb"] - a["psnr_rgb"]
        ok = delta >= -0.05 and b["psnr_alpha"] >= a["psnr_alpha"] and b["opaque_exact"]
        for k in totals:
            totals[k][0] += r[k]["wall_s"]
            totals[k][1] += r[k]["cpu_s"]
        lines.append(f"| {r['image']} | {_db(a['psnr_rgb'])} / {_db(a['psnr_alpha'])} | "
                     f"{_db(b['psnr_rgb'])} / {_db(b['psnr_alpha'])} | {delta:+.3f} | "
                     f"{a['wall_s']:.3f} → {b['wall_s']:.3f} | {b['wall_s'] / a['wall_s']:.3f}× | "
                     f"{a['cpu_s']:.3f} → {b['cpu_s']:.3f} | {b['cpu_s'] / a['cpu_s']:.3f}× | "
                     f"{'ok' if ok else 'FAIL'} |")
    worst = {}
    for key in ("wall_s", "cpu_s"):
        ratios = [(r["default"][key] / r["raw basic"][key], r["image"]) for r in result["rows"]]
        slower = sum(q > 1 for q, _ in ratios)
        q, name = max(ratios)
        worst[key] = f"{slower} of {len(ratios)} images slower, worst {q:.3f}× ({name})"
    (rw, rc), (dw, dc) = totals["raw basic"], totals["default"]
    env = result["environment"]
    lines += ["", f"total wall {rw:.2f} → {dw:.2f} s ({dw / rw:.3f}×), CPU {rc:.2f} → {dc:.2f} s "
              f"({dc / rc:.3f}×); {result['encoder']}; {env['date']}, {env['cpus']} CPUs, "
              f"median of {env['runs']}, load average at the end {' '.join(env['loadavg_end'])}",
              f"per image: wall {worst['wall_s']}; CPU {worst['cpu_s']}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="alternating runs per encoder (median)")
    ap.add_argument("--size", type=int, default=256, help="generated corpus images, N² texels")
    ap.add_argument("--pbr-crop", type=int, default=256, help="central N² crop of the PBR maps")
    ap.add_argument("--json", type=Path, metavar="OUT", help="also write the results as JSON")
    args = ap.parse_args(argv)
    if not PBR.is_dir():
        print(f"shared data not found at {PBR}", file=sys.stderr)
        return 1
    result = run(max(1, args.runs), args.size, args.pbr_crop)
    print(markdown(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
