"""``sheen-accuracy`` (was bench_sheen.py): the sheen (Charlie) products of iblkit and
glTF-IBL-Sampler against float64 references.

Both filter the sunrise map at the same face size, mip count and sample count, with roughness
m / (M − 1) per mip and alpha = r² (benchmarks/peers.py). iblkit reads the EXR into its bake's
source cube (``equirect_to_cube`` at the bake's face size, box mips), the peer the shared
Radiance copy (``blender_sunrise_rgbe.hdr``). Mips 1.. are compared with a float64 direct
summation of L·D(h)·(n·l)⁺·dω / Σ D(h)·(n·l)⁺·dω over the EXR (pixel blocks as in
workloads/prefilter.py) at a fixed random subset of texels; mip 0 (r = 0) is a zero-width ring
that iblkit filters at r = 1/32 and is only described (mean luminance). The sheen LUT of each
(the peer's at its cube size, 8-bit, blue channel) is compared with the float64 quadrature of
tests/reference/sheen_ref.py at the texel centres. iblkit runs at ``samples`` (the peer's
count) and at the bake's default ``sheen_samples``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.api import Options, Param, SkipWorkload, data_dir, require, row

ROOT = Path(__file__).resolve().parents[2]
PARAMS = (
    Param("size", "64", "cube face size", smoke="16"),
    Param("mips", "6", "mip count", smoke="3"),
    Param("samples", "1024", "the peer's sample count (and iblkit's first run)", smoke="64"),
)
LUM = np.array([0.2126, 0.7152, 0.0722])


def _sheen_ref() -> Any:
    tests = str(ROOT / "tests")
    if tests not in sys.path:
        sys.path.insert(0, tests)
    from reference import sheen_ref

    return sheen_ref


def charlie_reference(samples: Any, normals: np.ndarray, alpha: float,
                      chunk: int = 16) -> np.ndarray:
    charlie_d = _sheen_ref().charlie_d
    dirs, omega, rad = samples
    out = np.empty((len(normals), 3))
    for s in range(0, len(normals), chunk):
        c = normals[s:s + chunk] @ dirs.T
        wgt = charlie_d((1 - c) / 2, alpha) * np.maximum(c, 0) * omega
        out[s:s + chunk] = (wgt @ rad) / wgt.sum(axis=1, keepdims=True)
    return out


def _iblkit_sheen(path: Path, size: int, mips: int, counts: tuple[int, ...]) -> Any:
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


def _peer_sheen(hdr: Path, size: int, mips: int, samples: int) -> Any:
    from PIL import Image

    from benchmarks.peers import GltfIblSampler, read_cube_levels

    peer = GltfIblSampler.find()
    with tempfile.TemporaryDirectory() as tmp:
        out, lut = Path(tmp) / "charlie.ktx2", Path(tmp) / "lut.png"
        run = peer.charlie(hdr, out, size=size, mips=mips, samples=samples, lut=lut)
        levels = [lv.astype(np.float64) for lv in read_cube_levels(out)]
        png = np.asarray(Image.open(lut).convert("RGB"), np.float64)[..., 2] / 255.0
    return levels, png, run.wall_s, peer.version()


def run(opts: Options) -> dict[str, Any]:
    from benchmarks.workloads.prefilter import TEXELS_PER_MIP, _errors, reference_points
    from iblkit.ibl.recipe import BakeRecipe
    from iblkit.io.hdr import load_hdr

    size, mips, n = (int(opts.param(k)) for k in ("size", "mips", "samples"))
    hdri = data_dir() / "hdri"
    exr, hdr = require(hdri / "blender_sunrise.exr"), hdri / "blender_sunrise_rgbe.hdr"
    default = BakeRecipe().sheen_samples
    runs, our_lut, adapter = _iblkit_sheen(exr, size, mips, tuple(dict.fromkeys((n, default))))
    peer_note = None
    try:
        theirs, their_lut, their_wall, version = _peer_sheen(require(hdr), size, mips, n)
    except (SkipWorkload, RuntimeError) as exc:  # the peer is optional here: say why not
        peer_note, theirs, their_lut, their_wall, version = str(exc), None, None, None, None
    env = load_hdr(exr).pixels.astype(np.float64)
    errs: dict[str, list[dict[str, float]]] = {f"iblkit, {k} taps": [] for k in runs}
    peer_name = f"glTF-IBL-Sampler, {n} samples"
    errs[peer_name] = []
    for m, pick, dirs, alpha, samples, _ in reference_points(env, size, mips):
        want = charlie_reference(samples, dirs, alpha)
        for k, (levels, _) in runs.items():
            errs[f"iblkit, {k} taps"].append(_errors(levels[m][pick], want))
        if theirs is not None:
            errs[peer_name].append(_errors(theirs[m][pick], want))
    walls = {f"iblkit, {k} taps": w for k, (_, w) in runs.items()}
    walls[peer_name] = their_wall
    mip0 = {f"iblkit, {k} taps": float((lv[0] @ LUM).mean()) for k, (lv, _) in runs.items()}
    if theirs is not None:
        t0_lum = theirs[0] @ LUM
        mip0[peer_name] = float(np.nanmean(t0_lum))
    rows = []
    for system, e in errs.items():
        if not e:
            continue
        per_mip = {f"mip {m}": e[m - 1]["rmsle"] for m in range(1, mips)}
        rows.append(row(f"Charlie cube {size}²×{mips}: {system}",
                        "iblkit" if system.startswith("iblkit") else "glTF-IBL-Sampler",
                        walls[system], mean_rmsle=float(np.mean([x["rmsle"] for x in e])),
                        mean_rel_lum=float(np.mean([x["rel_lum"] for x in e])),
                        mip0_mean_luminance=mip0[system], rmsle_per_mip=per_mip))
    sheen_ref = _sheen_ref()
    c = (np.arange(size) + 0.5) / size
    want = np.array([[sheen_ref.sheen_albedo(x, y) for x in c] for y in c])
    over = want > 1
    for system, lut, storage in (("iblkit", our_lut, "R16_SFLOAT"),
                                 ("glTF-IBL-Sampler", their_lut, "RGB8 PNG (blue)")):
        if lut is None:
            continue
        d = np.abs(lut - want)
        rows.append(row(f"sheen LUT {size}²: {system}", system, None, storage=storage,
                        mean_abs_error=float(d.mean()),
                        max_abs_error_e_le_1=float(d[~over].max()),
                        max_rel_error_e_gt_1=float((d[over] / want[over]).max())
                        if over.any() else 0.0))
    return {"rows": rows, "info": {"adapter": adapter, "texels_per_mip": TEXELS_PER_MIP,
                                   "peer": version or peer_note, "lut_max": float(want.max())}}
