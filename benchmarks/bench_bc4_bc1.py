"""BC4 (mask role) and BC1 (--format bc1) quality and speed against the CPU encoders on PyPI.

    python benchmarks/bench_bc4_bc1.py [--runs N] [--json OUT]

Corpus: the shared PBR set (roughness and ambient occlusion for BC4, 1024²; its metallic map
is a 16² constant and is left out; the base colour for BC1) and generated 256² cases that
stress the formats: smooth gradient, uniform noise, sharp two-level edges, smooth field plus
noise, near-flat, the extremes 0/1/254/255, a 16-bit ramp rounded to 8 bits, and for BC1
saturated hues and a colour gradient. Quality: PSNR of the decoded base level against the 8-bit
input (texture2ddecoder; R for BC4, RGB for BC1). Time: median wall time of ``--runs`` runs of
the encoder alone on one level (iblkit's encoders use their strip thread pool).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import etcpak
import ispc_texcomp
import numpy as np
import quicktex
import texture2ddecoder
from PIL import Image
from quicktex.s3tc.bc1 import BC1Encoder
from quicktex.s3tc.bc4 import BC4Encoder

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script
from benchmarks.shared_data import PBR
from iblkit.codecs.bc1 import QuicktexBc1Encoder
from iblkit.codecs.bc4 import Bc4Encoder
from iblkit.codecs.bc7 import bc7_encoder


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255**2 / mse)


def grey_corpus() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:256, 0:256]
    out = {}
    for name in ("roughness", "ambient_occlusion"):
        path = PBR / f"ceramic_small_diamond_{name}.png"
        if path.is_file():
            a = np.asarray(Image.open(path))
            a = a[..., 0] if a.ndim == 3 else a
            out[name] = (np.round(a / 257.0) if a.dtype == np.uint16 else a).astype(np.uint8)
    out["gradient"] = np.round(60 + x * 0.3 + y * 0.1).astype(np.uint8)
    out["noise"] = rng.integers(0, 256, (256, 256)).astype(np.uint8)
    out["edges"] = np.where((x // 13 + y // 7) % 2, 30, 220).astype(np.uint8)
    out["smooth+noise"] = np.clip(128 + 60 * np.sin(x / 9) * np.cos(y / 13)
                                  + rng.normal(0, 4, x.shape), 0, 255).astype(np.uint8)
    out["near-flat"] = (128 + rng.integers(-2, 3, x.shape)).astype(np.uint8)
    out["extremes"] = rng.choice([0, 1, 254, 255], x.shape).astype(np.uint8)
    out["16-bit ramp"] = np.round((x * 256 + y) / 65535 * 255).astype(np.uint8)
    return out


def colour_corpus() -> dict[str, np.ndarray]:
    y, x = np.mgrid[0:256, 0:256]
    out = {}
    path = PBR / "ceramic_small_diamond_basecolor.png"
    if path.is_file():
        a = np.asarray(Image.open(path).convert("RGB"))
        out["basecolor"] = np.ascontiguousarray(a)
    hue = (x / 256 * 6).astype(int) % 6
    table = np.array([[255, 0, 0], [255, 255, 0], [0, 255, 0], [0, 255, 255], [0, 0, 255],
                      [255, 0, 255]], np.uint8)
    out["saturated hues"] = table[hue]
    out["colour gradient"] = np.stack([x, y, 255 - (x + y) // 2], axis=2).astype(np.uint8)
    rng = np.random.default_rng(1)
    out["noise"] = rng.integers(0, 256, (256, 256, 3)).astype(np.uint8)
    return out


def rgba_of(a: np.ndarray) -> np.ndarray:
    if a.ndim == 2:
        return np.ascontiguousarray(np.repeat(a[..., None], 4, axis=2))
    return np.ascontiguousarray(np.concatenate([a, np.full((*a.shape[:2], 1), 255, np.uint8)], 2))


def bc4_encoders() -> dict[str, Callable[[np.ndarray], bytes]]:
    def qt(g):
        h, w = g.shape
        raw = quicktex.RawTexture.frombytes(rgba_of(g).tobytes(), w, h)
        return BC4Encoder(0).encode(raw).tobytes()

    def ispc(g):
        h, w = g.shape
        px = g.tobytes()
        return ispc_texcomp.compress_blocks_bc4(ispc_texcomp.RGBASurface(px, w, h, w))

    def etc(g):
        return etcpak.compress_bc4(rgba_of(g).tobytes(), g.shape[1], g.shape[0])

    enc = Bc4Encoder()
    return {"quicktex": qt, "ispc-texcomp": ispc, "etcpak": etc,
            "iblkit": lambda g: enc.encode(rgba_of(g))}


def bc1_encoders() -> dict[str, Callable[[np.ndarray], bytes]]:
    def qt(level):
        enc = BC1Encoder(level, BC1Encoder.ColorMode.ThreeColor)
        return lambda a: enc.encode(quicktex.RawTexture.frombytes(
            rgba_of(a).tobytes(), a.shape[1], a.shape[0])).tobytes()

    def ispc(a):
        px = rgba_of(a).tobytes()
        h, w = a.shape[:2]
        return ispc_texcomp.compress_blocks_bc1(ispc_texcomp.RGBASurface(px, w, h, 4 * w))

    ours = QuicktexBc1Encoder()
    return {"quicktex l5": qt(5), "quicktex l18": qt(18), "ispc-texcomp": ispc,
            "etcpak": lambda a: etcpak.compress_bc1(rgba_of(a).tobytes(), a.shape[1], a.shape[0]),
            "iblkit (quicktex l10)": lambda a: ours.encode(rgba_of(a))}


def decode(kind: str, data: bytes, w: int, h: int) -> np.ndarray:
    fn = texture2ddecoder.decode_bc4 if kind == "bc4" else texture2ddecoder.decode_bc1
    bgra = np.frombuffer(fn(data, w, h), np.uint8).reshape(h, w, 4)
    return bgra[..., 2] if kind == "bc4" else bgra[..., [2, 1, 0]]


def timed(fn: Callable[[], bytes], runs: int) -> tuple[bytes, float]:
    times, out = [], b""
    for _ in range(runs):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, statistics.median(times)


def run(runs: int) -> dict:
    rows: dict[str, list] = {"bc4": [], "bc1": []}
    for kind, corpus, encoders in (("bc4", grey_corpus(), bc4_encoders()),
                                   ("bc1", colour_corpus(), bc1_encoders())):
        for name, img in corpus.items():
            h, w = img.shape[:2]
            entry = {"image": name, "size": f"{w}x{h}", "encoders": {}}
            for enc_name, fn in encoders.items():
                data, sec = timed(lambda fn=fn, img=img: fn(img), runs)
                entry["encoders"][enc_name] = {"psnr": psnr(img, decode(kind, data, w, h)),
                                               "seconds": sec}
            if kind == "bc1":
                bc7 = bc7_encoder("default", alpha=False)
                data, sec = timed(lambda img=img, bc7=bc7: bc7.encode(rgba_of(img)), runs)
                bgra = np.frombuffer(texture2ddecoder.decode_bc7(data, w, h), np.uint8)
                got = bgra.reshape(h, w, 4)[..., [2, 1, 0]]
                entry["encoders"]["BC7 (iblkit default)"] = {"psnr": psnr(img, got),
                                                             "seconds": sec}
            rows[kind].append(entry)
            print(kind, name, {k: round(v["psnr"], 2) for k, v in entry["encoders"].items()},
                  file=sys.stderr)
    return {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                        "quicktex": quicktex.__version__,
                        "ispc_texcomp": ispc_texcomp.__version__},
            "runs": runs, **rows}


def markdown(result: dict) -> str:
    lines = []
    for kind in ("bc4", "bc1"):
        names = list(result[kind][0]["encoders"])
        lines.append(f"| {kind.upper()} image | size | " + " | ".join(names) + " |")
        lines.append("|---|---|" + "---|" * len(names))
        for row in result[kind]:
            cells = []
            for n in names:
                q, sec = row["encoders"][n]["psnr"], row["encoders"][n]["seconds"]
                cells.append(f"{q:.2f} dB, {sec * 1e3:.0f} ms" if np.isfinite(q)
                             else f"exact, {sec * 1e3:.0f} ms")
            lines.append(f"| {row['image']} | {row['size']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result = run(args.runs)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2, default=str))
    print(markdown(result))


if __name__ == "__main__":
    main()
