"""Sheen (Charlie) products: iblkit and glTF-IBL-Sampler against float64 references.

Both systems filter the sunrise map at the same face size, mip count and sample count, with
roughness m / (M − 1) per mip and alpha = r² (benchmarks/peers.py). iblkit reads the EXR into
its bake's source cube (``equirect_to_cube`` at the bake's face size, box mips), the peer the
shared Radiance copy (``blender_sunrise_rgbe.hdr``). Mips 1.. are compared with a float64
direct summation of L·D(h)·(n·l)⁺·dω / Σ D(h)·(n·l)⁺·dω over the EXR (pixel blocks as in
benchmarks/workloads/prefilter.py) at a fixed random subset of texels; mip 0 (r = 0) is a
zero-width ring that iblkit filters at r = 1/32 and is only described. The sheen LUT of each
(the peer's at its cube size, 8-bit, blue channel) is compared with the float64 quadrature of
tests/reference/sheen_ref.py at the texel centres.

    python benchmarks/bench_sheen.py [--size 64] [--mips 6] [--samples 1024]

iblkit runs at ``--samples`` (the peer's count) and at the bake's default ``sheen_samples``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from benchmarks.shared_data import HDRI  # noqa: E402
from benchmarks.workloads.prefilter import (  # noqa: E402
    TEXELS_PER_MIP,
    _errors,
    reference_points,
)
from reference.sheen_ref import charlie_d, sheen_albedo  # noqa: E402


def charlie_reference(samples, normals: np.ndarray, alpha: float, chunk: int = 16
                      ) -> np.ndarray:
    dirs, omega, rad = samples
    out = np.empty((len(normals), 3))
    for s in range(0, len(normals), chunk):
        c = normals[s:s + chunk] @ dirs.T
        wgt = charlie_d((1 - c) / 2, alpha) * np.maximum(c, 0) * omega
        out[s:s + chunk] = (wgt @ rad) / wgt.sum(axis=1, keepdims=True)
    return out


def iblkit_sheen(path: Path, size: int, mips: int, counts: tuple[int, ...]):
    from iblkit.gpu import get_context
    from iblkit.gpu.resources import wait_idle
    from iblkit.gpu.textures import read_level
    from iblkit.ibl.cubemap import equirect_to_cube, face_size_for, generate_cube_mips
    from iblkit.ibl.prefilter import PrefilterConfig
    from iblkit.ibl.sheen import sheen_lut, sheen_prefilter
    from iblkit.io.hdr import load_hdr

    ctx = get_context()
    img = load_hdr(path)
    cube = equirect_to_cube(ctx, img.pixels, face_size_for(img.pixels.shape[1]))
    generate_cube_mips(ctx, cube.texture)
    wait_idle(ctx)
    runs = {}
    for n in counts:
        t0 = time.perf_counter()
        out = sheen_prefilter(ctx, cube.texture, PrefilterConfig(size=size, mip_count=mips,
                                                                 samples=n))
        levels = [read_level(ctx, out, m)[..., :3].astype(np.float64) for m in range(mips)]
        runs[n] = (levels, time.perf_counter() - t0)
    lut = read_level(ctx, sheen_lut(ctx, size=size), 0)[0][..., 0].astype(np.float16)
    return runs, lut.astype(np.float64), ctx.info.label


def peer_sheen(hdr: Path, size: int, mips: int, samples: int):
    from PIL import Image

    from benchmarks.peers import GltfIblSampler, read_cube_levels

    peer = GltfIblSampler.find()
    with tempfile.TemporaryDirectory() as tmp:
        out, lut = Path(tmp) / "charlie.ktx2", Path(tmp) / "lut.png"
        run = peer.charlie(hdr, out, size=size, mips=mips, samples=samples, lut=lut)
        levels = [lv.astype(np.float64) for lv in read_cube_levels(out)]
        png = np.asarray(Image.open(lut).convert("RGB"), np.float64)[..., 2] / 255.0
    return levels, png, run.wall_s, peer.version()


def lut_reference(size: int) -> np.ndarray:
    c = (np.arange(size) + 0.5) / size
    return np.array([[sheen_albedo(x, y) for x in c] for y in c])


def main() -> None:
    from benchmarks.api import SkipWorkload
    from iblkit.io.hdr import load_hdr

    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--mips", type=int, default=6)
    ap.add_argument("--samples", type=int, default=1024)
    args = ap.parse_args()
    size, mips, n = args.size, args.mips, args.samples
    exr, hdr = HDRI / "blender_sunrise.exr", HDRI / "blender_sunrise_rgbe.hdr"
    from iblkit.ibl.recipe import BakeRecipe

    default = BakeRecipe().sheen_samples
    runs, our_lut, adapter = iblkit_sheen(exr, size, mips, tuple(dict.fromkeys((n, default))))
    try:
        theirs, their_lut, their_wall, version = peer_sheen(hdr, size, mips, n)
    except (SkipWorkload, RuntimeError) as exc:
        print(f"glTF-IBL-Sampler skipped: {exc}")
        theirs = their_lut = None
    env = load_hdr(exr).pixels.astype(np.float64)
    rows: dict[str, list[dict[str, float]]] = {f"iblkit, {k} taps": [] for k in runs}
    rows[f"glTF-IBL-Sampler, {n} samples"] = []
    t0 = time.perf_counter()
    for m, pick, dirs, alpha, samples, _ in reference_points(env, size, mips):
        want = charlie_reference(samples, dirs, alpha)
        for k, (levels, _) in runs.items():
            rows[f"iblkit, {k} taps"].append(_errors(levels[m][pick], want))
        if theirs is not None:
            rows[f"glTF-IBL-Sampler, {n} samples"].append(_errors(theirs[m][pick], want))
    ref_s = time.perf_counter() - t0
    head = " | ".join(f"mip {m} (r={m / (mips - 1):.1f})" for m in range(1, mips))
    print(f"Charlie cube, sunrise, {size}² × {mips} mips; RMSLE / mean rel. "
          f"luminance error vs float64 direct summation at {TEXELS_PER_MIP} random texels per "
          f"mip ({adapter}; reference {ref_s:.0f} s)\n")
    print(f"| system | mean RMSLE | mean rel. lum. | {head} |")
    print("|---|---|---|" + "---|" * (mips - 1))
    for system, errs in rows.items():
        if not errs:
            continue
        cells = " | ".join(f"{e['rmsle']:.4f} / {e['rel_lum']:.3f}" for e in errs)
        print(f"| {system} | {np.mean([e['rmsle'] for e in errs]):.4f} | "
              f"{np.mean([e['rel_lum'] for e in errs]):.4f} | {cells} |")
    lum = np.array([0.2126, 0.7152, 0.0722])
    ours = runs[default][0]
    print(f"\nmip 0: iblkit (r = 1/32) mean luminance {float((ours[0] @ lum).mean()):.3f}", end="")
    if theirs is not None:
        t0_lum = theirs[0] @ lum
        print(f"; glTF-IBL-Sampler (r = 0) mean {float(np.nanmean(t0_lum)):.3f}, "
              f"{float(np.mean(~np.isfinite(t0_lum) | (t0_lum == 0))):.0%} texels zero or "
              "non-finite")
    else:
        print()
    want = lut_reference(size)
    print(f"\nSheen LUT {size}², error vs float64 quadrature (max(E) = {want.max():.1f}):\n")
    print("| system | storage | mean abs. error | max abs. error where E ≤ 1 | "
          "max rel. error where E > 1 |")
    print("|---|---|---|---|---|")
    over = want > 1
    for system, lut, storage in (("iblkit", our_lut, "R16_SFLOAT"),
                                 ("glTF-IBL-Sampler", their_lut, "RGB8 PNG (blue)")):
        if lut is None:
            continue
        d = np.abs(lut - want)
        print(f"| {system} | {storage} | {d.mean():.2e} | {d[~over].max():.2e} | "
              f"{(d[over] / want[over]).max() if over.any() else 0:.2e} |")
    walls = ", ".join(f"{k} taps {w:.2f} s" for k, (_, w) in runs.items())
    print(f"\nwall: iblkit sheen cube {walls} (GPU work and readback)", end="")
    print(f", glTF-IBL-Sampler {their_wall:.2f} s (whole run, v{version})"
          if theirs is not None else "")


if __name__ == "__main__":
    main()
