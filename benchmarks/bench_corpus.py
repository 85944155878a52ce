"""The corpus table: every BC7 encoder and preset on every corpus image, in one run.

Run through ``python benchmarks/bench_textures.py --corpus``. Quality is PSNR of the decoded
image (texture2ddecoder, independent of the imagecodecs decoder iblkit uses) against the
encoder's input, over RGB and over alpha ("inf" for an exact match); for opaque images the
alpha column shows whether opaque texels stay exactly 255. Time is the median wall time of
the encoder alone over ``runs`` runs (iblkit encoders use every core; raw ones one thread).
BC5 rows (normal maps) give RG PSNR and the mean angle between the normals rebuilt from the
input and from the decoded RG.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import texture2ddecoder

from benchmarks.texture_corpus import CorpusImage, generated, normal_cases, shared_pbr
from iblkit.codecs.bc5 import IspcBc5Encoder, QuicktexBc5Encoder
from iblkit.codecs.bc7 import BC7_PRESETS, IspcBc7Encoder, bc7_encoder
from iblkit.texture.quality import angle_deg, decoded_normals

Encode = Callable[[np.ndarray], bytes]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255**2 / mse)


def decode(data: bytes, w: int, h: int, kind: str) -> np.ndarray:
    fn = texture2ddecoder.decode_bc7 if kind == "bc7" else texture2ddecoder.decode_bc5
    return np.frombuffer(fn(data, w, h), np.uint8).reshape(h, w, 4)[..., [2, 1, 0, 3]]


def timed(fn: Encode, img: np.ndarray, runs: int) -> tuple[bytes, float]:
    times, out = [], b""
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn(img)
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def bc7_methods(img: CorpusImage, gpu: bool) -> list[tuple[str, Encode]]:
    rows = [(f"iblkit {p}", bc7_encoder(p, alpha=img.alpha).encode) for p in BC7_PRESETS]
    # Raw ispc-texcomp (no opaque-alpha repair): the reference of the default rule.
    for profile in ("basic", "slow"):
        rows.append((f"ispc-texcomp {profile} (raw)",
                     IspcBc7Encoder(profile, alpha=img.alpha, opaque_exact=False).encode))
    if gpu:
        from iblkit.codecs.bc7_gpu import GPU_QUALITY, GpuBc7Encoder

        rows += [(f"iblkit gpu {q}", GpuBc7Encoder(q).encode) for q in GPU_QUALITY]
    return rows


def bc5_methods(gpu: bool) -> list[tuple[str, Encode]]:
    rows = [("quicktex", QuicktexBc5Encoder().encode), ("ispc-texcomp", IspcBc5Encoder().encode)]
    if gpu:
        from iblkit.codecs.bc5_gpu import GpuBc5Encoder

        rows.append(("iblkit gpu", GpuBc5Encoder().encode))
    return rows


def run(pbr: Path, size: int, crop: int, runs: int, gpu: bool) -> dict:
    corpus = shared_pbr(pbr, crop) + generated(size) + normal_cases(size)
    rows = []
    for img in corpus:
        h, w = img.rgba.shape[:2]
        if img.kind == "normal":
            true = decoded_normals(img.rgba)
            for method, fn in bc5_methods(gpu):
                data, secs = timed(fn, img.rgba, runs)
                got = decode(data, w, h, "bc5")
                rows.append({"image": img.name, "format": "BC5", "method": method,
                             "seconds": secs, "psnr_rg": psnr(img.rgba[..., :2], got[..., :2]),
                             "angle_mean_deg": float(np.mean(angle_deg(decoded_normals(got),
                                                                       true)))})
            continue
        for method, fn in bc7_methods(img, gpu):
            data, secs = timed(fn, img.rgba, runs)
            got = decode(data, w, h, "bc7")
            rows.append({"image": img.name, "format": "BC7", "method": method,
                         "alpha": img.alpha, "seconds": secs,
                         "psnr_rgb": psnr(img.rgba[..., :3], got[..., :3]),
                         "psnr_alpha": psnr(img.rgba[..., 3], got[..., 3])})
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    return {"rows": rows, "environment": {"cpus": os.cpu_count(), "runs": runs, "size": size,
                                          "pbr_crop": crop, "loadavg_end": load,
                                          "date": time.strftime("%Y-%m-%d %H:%M")}}


def _db(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:.2f}"


def markdown(result: dict) -> str:
    bc7 = [r for r in result["rows"] if r["format"] == "BC7"]
    methods = list(dict.fromkeys(r["method"] for r in bc7))
    images = list(dict.fromkeys(r["image"] for r in bc7))
    cell = {(r["image"], r["method"]): r for r in bc7}
    lines = ["BC7: RGB PSNR / alpha PSNR (dB), wall time (s)", "",
             "| image | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for im in images:
        cells = []
        for m in methods:
            r = cell[(im, m)]
            cells.append(f"{_db(r['psnr_rgb'])} / {_db(r['psnr_alpha'])}, {r['seconds']:.2f}")
        lines.append(f"| {im} | " + " | ".join(cells) + " |")
    mean = []
    for m in methods:
        rs = [cell[(im, m)] for im in images]
        finite = [r["psnr_rgb"] for r in rs if math.isfinite(r["psnr_rgb"])]
        mean.append(f"{np.mean(finite):.2f}, {sum(r['seconds'] for r in rs):.2f}")
    lines.append("| **mean RGB (finite), total s** | " + " | ".join(mean) + " |")
    bc5 = [r for r in result["rows"] if r["format"] == "BC5"]
    lines += ["", "BC5: RG PSNR (dB) / mean angular error (°), wall time (s)", "",
              "| image | method | RG PSNR | mean angle | time |", "|---|---|---|---|---|"]
    for r in bc5:
        lines.append(f"| {r['image']} | {r['method']} | {_db(r['psnr_rg'])} | "
                     f"{r['angle_mean_deg']:.4f} | {r['seconds']:.2f} |")
    env = result["environment"]
    lines += ["", f"{env['date']}, {env['cpus']} CPUs, median of {env['runs']} run(s), "
              f"generated {env['size']}², PBR crop {env['pbr_crop']}², load average at the end "
              f"{' '.join(env['loadavg_end'])}"]
    return "\n".join(lines)
