"""BC6H beyond the ``bc6h`` workload's sunrise faces: every shared map, speed alone, the
hard-block corpus, the CPU stand-ins and the bytes across two trees.

``bc6h-maps`` (was bench_bc6h.py): every shared map resampled to a cube (``face``², face 256)
and encoded by iblkit's GPU encoder (fast/default/best) and ispc-texcomp (basic/slow/veryslow;
``all-ispc=yes`` adds veryfast and fast); both decoded by imagecodecs (independent of both).
RMSLE over texels and RGB; PSNR of the Reinhard tonemap, sRGB, 8 bits; Mtexel/s of the wall
time (iblkit after a warm-up that compiles the pipelines; ispc on one thread) and of iblkit's
GPU time. A row per map and encoder, and a mean over the maps per encoder.

``bc6h-speed`` (was ``bench_bc6h.py --speed-only``): one ``size``² cube (synthetic smooth HDR
content, or a shared ``map``'s cube: its sun edges are the encoder's costly blocks), mip 0
encoded at ``quality``: wall (record, submit, wait) and GPU time, each repetition after a
compile run.

``bc6h-hashes`` (was bc6h_hashes.py): XXH3 of the BC6H blocks of real faces at every quality
(each map's 256² source cube with its mips and a 128² 8-mip prefiltered cube, encoded whole and
mip 0 alone), in a fresh process of this tree and, with ``--base SRC``, of that tree; fails
when the trees' bytes differ.

``bc6h-stress`` (was ``python -m benchmarks.bc6h_stress``): the stress corpus of
benchmarks/bc6h_stress.py (synthetic high-range blocks and every map's real ones), per quality
the worst per-block MSLE ratio to ispc-texcomp slow.

``bc6h-cpu-profiles`` (was bc6h_cpu_profiles.py): which ispc-texcomp profile stands in for
each GPU quality: RMSLE on bake products (a skybox cube and a prefiltered chain per map), every
profile timed by process CPU time on one thread; the pick per quality is the fastest profile
within ``margin`` of that quality's mean RMSLE.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.api import Options, Param, SkipWorkload, data_dir, require, row

ROOT = Path(__file__).resolve().parents[2]


def _maps(opts: Options, count: int | None = None) -> list[Path]:
    hdri = require(data_dir() / "hdri")
    maps = sorted(hdri.glob("*.exr"))
    if not maps:
        raise SkipWorkload(f"no .exr maps in {hdri} (shared data)")
    return maps[:count] if count else maps


# --- bc6h-maps ------------------------------------------------------------------------------

MAPS_PARAMS = (
    Param("face", "256", "cube face size per map", smoke="16", quick="64"),
    Param("all-ispc", "no", "also ispc-texcomp veryfast and fast"),
)


def run_maps(opts: Options) -> dict[str, Any]:
    from benchmarks import bc6h_measures as b
    from iblkit.codecs.bc6h import upload_half
    from iblkit.gpu import get_context

    ctx = get_context()
    face = int(opts.param("face"))
    maps = _maps(opts, 1 if opts.smoke else 2 if opts.quick else None)
    ours = ("fast",) if opts.smoke else b.OURS
    ispc = (("basic",) if opts.smoke else
            (("veryfast", "fast") if opts.flag("all-ispc") else ()) + b.ISPC)
    tiny = upload_half(ctx, np.ones((1, 4, 4, 3), np.float16))
    for q in ours:  # the pipelines compiled outside the timing
        b.iblkit_encode(ctx, tiny, q)
    rows, per_encoder = [], {}
    for path in maps:
        tex, ref = b.make_cube(ctx, path, face)
        ref = np.clip(np.nan_to_num(ref.astype(np.float32)), 0, 65504)
        texels = ref.shape[0] * ref.shape[1] * ref.shape[2]
        cases = [(f"iblkit {q}", "iblkit", lambda q=q, tex=tex: b.iblkit_encode(ctx, tex, q))
                 for q in ours]
        rgba = np.concatenate([ref, np.ones_like(ref[..., :1])], -1)
        cases += [(f"ispc-texcomp {p}", "ispc-texcomp",
                   lambda p=p, rgba=rgba: (*b.ispc_encode(rgba, p), None)) for p in ispc]
        for name, system, encode in cases:
            blob, wall, gpu = encode()
            got = b.decode_faces(blob, face)
            figures = {"rmsle": b.rmsle(ref, got), "psnr": b.psnr(ref, got),
                       "mtexel_per_s": texels / wall / 1e6}
            if gpu:
                figures["mtexel_per_gpu_s"] = texels / gpu / 1e6
            per_encoder.setdefault((name, system), []).append(figures)
            rows.append(row(f"{path.stem}: {name}", system, wall,
                            gpu_ms={"bc6h": gpu * 1e3} if gpu else None, **figures))
    for (name, system), figs in per_encoder.items():
        rs = [f["rmsle"] for f in figs]
        rows.append(row(f"mean of {len(figs)} maps: {name}", system, None,
                        mean_rmsle=float(np.mean(rs)), worst_map_rmsle=max(rs),
                        mean_psnr=float(np.mean([f["psnr"] for f in figs]))))
    return {"rows": rows, "info": {"face": face, "maps": [p.stem for p in maps],
                                   "adapter": ctx.info.label,
                                   "decoder": "imagecodecs.bcn_decode"}}


# --- bc6h-speed -----------------------------------------------------------------------------

SPEED_PARAMS = (
    Param("size", "2048", "cube face size", smoke="32", quick="512"),
    Param("quality", "default", "iblkit BC6H quality: fast, default or best"),
    Param("map", "", "a shared map's stem (e.g. blender_forest) instead of synthetic content"),
    Param("encodes", "5", "timed encodes per repetition (median)", smoke="2"),
)


def _synthetic_cube(ctx: Any, n: int) -> Any:
    """Smooth HDR content: a few octaves of value noise spanning about 6 stops."""
    from iblkit.gpu.textures import create_cube, write_level

    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:n, 0:n] / n
    faces = []
    for _ in range(6):
        ph = rng.random(6) * 6.283
        base = np.sin(7 * x + ph[0]) * np.cos(5 * y + ph[1]) + 0.3 * np.sin(41 * x * y + ph[2])
        rgb = np.stack([np.exp2(3 * base + k) for k in (0.0, 0.3, -0.4)], -1)
        faces.append(np.concatenate([rgb, np.ones_like(rgb[..., :1])], -1))
    cube = create_cube(ctx, n, mips=1)
    write_level(ctx, cube, np.stack(faces).astype(np.float16), 0)
    return cube


def run_speed(opts: Options) -> dict[str, Any]:
    from benchmarks import bc6h_measures as b
    from iblkit.gpu import get_context

    ctx = get_context()
    n, quality, name = int(opts.param("size")), opts.param("quality"), opts.param("map")
    if quality not in b.OURS:
        raise ValueError(f"quality={quality!r}: one of {', '.join(b.OURS)}")
    cube = (b.make_cube(ctx, require(data_dir() / "hdri" / f"{name}.exr"), n)[0] if name
            else _synthetic_cube(ctx, n))
    b.iblkit_encode(ctx, cube, quality)  # compiles the pipeline
    walls, gpus = [], []
    for _ in range(max(1, int(opts.param("encodes")))):
        _, wall, gpu = b.iblkit_encode(ctx, cube, quality)
        walls.append(wall)
        gpus.append(gpu)
    wall, gpu = statistics.median(walls), statistics.median(gpus)
    texels = 6 * n * n
    figures = {"gtexel_per_s": texels / wall / 1e9, "encodes": len(walls)}
    if gpu > 0:
        figures["gtexel_per_gpu_s"] = texels / gpu / 1e9
    return {"rows": [row(f"{n}² × 6, {quality}, {name or 'synthetic'}", "iblkit", wall,
                         gpu_ms={"bc6h": gpu * 1e3} if gpu > 0 else None, **figures)],
            "info": {"adapter": ctx.info.label}}


# --- bc6h-hashes ----------------------------------------------------------------------------

HASH_PARAMS = (
    Param("maps", "blender_courtyard,blender_interior,blender_studio", "shared maps' stems",
          smoke="blender_courtyard"),
    Param("face", "256", "source cube face (the prefiltered cube is half of it)", smoke="32"),
)

#: The hashing child: only the API both trees have.
_HASH_CHILD = r"""
import json, sys
from pathlib import Path
import xxhash
from iblkit.codecs.bc6h import QUALITY, encode_bc6h
from iblkit.gpu import get_context
from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
from iblkit.ibl.prefilter import PrefilterConfig, prefilter
from iblkit.io.hdr import load_hdr
ctx = get_context()
face = int(sys.argv[2])
out = {}
for path in sys.argv[3:]:
    cube = equirect_to_cube(ctx, load_hdr(Path(path)).pixels, face).texture
    generate_cube_mips(ctx, cube)
    size = face // 2  # 8 mips from the default 128 (fewer for a smaller smoke cube)
    spec = prefilter(ctx, cube, PrefilterConfig(size=size, mip_count=min(8, size.bit_length()),
                                                samples=256))
    for kind, tex in (("cube", cube), ("prefiltered", spec)):
        for quality in QUALITY:
            whole = xxhash.xxh3_64()
            for level in encode_bc6h(ctx, tex, quality=quality).read_levels(ctx):
                whole.update(level)
            mip0 = encode_bc6h(ctx, tex, quality=quality, mips=[0]).read_levels(ctx)[0]
            out[f"{Path(path).stem} {kind} {quality}"] = [whole.hexdigest(),
                                                           xxhash.xxh3_64(mip0).hexdigest()]
print(json.dumps({"adapter": ctx.info.label, "hashes": out}))
"""


def _tree_env(src: Path) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(src), os.environ.get("PYTHONPATH")) if p))


def run_hashes(opts: Options) -> dict[str, Any]:
    hdri = require(data_dir() / "hdri")
    maps = [require(hdri / f"{m}.exr") for m in opts.words("maps")]
    trees = [("this tree", ROOT / "src")]
    if opts.base is not None:
        if not (Path(opts.base) / "iblkit").is_dir():
            raise RuntimeError(f"--base {opts.base}: no iblkit package in it (give a src folder)")
        trees.append(("base", Path(opts.base)))
    face = opts.param("face")
    got: dict[str, dict[str, list[str]]] = {}
    rows, adapter = [], None
    for label, src in trees:
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", _HASH_CHILD, "-", face, *map(str, maps)],
                              env=_tree_env(src), capture_output=True, text=True, timeout=900)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"the hashing child of {label} failed: {last}")
        out = json.loads(done.stdout.strip().splitlines()[-1])
        got[label], adapter = out["hashes"], out["adapter"]
        rows.append(row(f"hash every case ({label})", "iblkit", time.perf_counter() - t0,
                        cases=len(out["hashes"])))
    for case, (whole, mip0) in got["this tree"].items():
        figures: dict[str, Any] = {"whole": whole, "mip0": mip0}
        if "base" in got:
            figures["same_as_base"] = got["base"].get(case) == [whole, mip0]
        rows.append(row(case, "iblkit", None, **figures))
    if "base" in got:
        differ = [c for c, h in got["this tree"].items() if got["base"].get(c) != h]
        if differ:
            raise RuntimeError(f"BC6H bytes differ from --base in {len(differ)} of "
                               f"{len(got['this tree'])} cases: {', '.join(differ[:4])}")
    return {"rows": rows, "info": {"adapter": adapter, "trees": [t for t, _ in trees]}}


# --- bc6h-stress ----------------------------------------------------------------------------

STRESS_PARAMS = (Param("face", "128", "face size of the maps' cubes (real blocks)",
                       smoke="16"),)


def run_stress(opts: Options) -> dict[str, Any]:
    from benchmarks.bc6h_stress import compare, real_blocks, synthetic_blocks
    from iblkit.gpu import get_context

    ctx = get_context()
    face = int(opts.param("face"))
    hdri = require(data_dir() / "hdri")
    corpora = [("synthetic", synthetic_blocks()), (f"real ({face}² faces)",
                                                   real_blocks(ctx, hdri, face))]
    rows = []
    for name, blocks in corpora:
        for q in ("fast",) if opts.smoke else ("fast", "default", "best"):
            t0 = time.perf_counter()
            r = compare(ctx, blocks, q)
            rows.append(row(f"{name}, {q}", "iblkit", time.perf_counter() - t0,
                            blocks=len(blocks), worst_ratio_to_ispc_slow=float(r["ratio"].max()),
                            blocks_over_1_5x=int((r["ratio"] > 1.5).sum()),
                            mean_msle=float(r["ours"].mean()),
                            ispc_slow_mean_msle=float(r["ispc"].mean())))
    return {"rows": rows, "info": {"adapter": ctx.info.label}}


# --- bc6h-cpu-profiles ----------------------------------------------------------------------

GPU_QUALITIES = ("fast", "default", "best")
ISPC_PROFILES = ("veryfast", "fast", "basic", "slow", "veryslow")
PROFILE_PARAMS = (
    Param("face", "128", "skybox face and prefiltered size (6 mips: at least 32)", smoke="32"),
    Param("margin", "0.10", "how much higher a CPU profile's mean RMSLE may be (0.10: 10 %)"),
)


def _decode_level(blob: bytes, level: np.ndarray) -> np.ndarray:
    """(layers, h, w, 3) float32 from one level's blocks, layers back to back (imagecodecs)."""
    import imagecodecs

    layers, h, w = level.shape[:3]
    per = len(blob) // layers
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    out = [imagecodecs.bcn_decode(blob[f * per:(f + 1) * per], 6, shape=(ph, pw, 3))[:h, :w]
           for f in range(layers)]
    return np.stack(out).astype(np.float32)


def _score(levels: list[np.ndarray], blobs: list[bytes]) -> float:
    from benchmarks.bc6h_measures import rmsle

    num, count = 0.0, 0
    for ref, blob in zip(levels, blobs, strict=True):
        want = np.clip(ref[..., :3].astype(np.float64), 0, 65504)
        r = rmsle(want, _decode_level(blob, ref))
        num += r * r * want.size
        count += want.size
    return float(np.sqrt(num / count))


def _products(ctx: Any, path: Path, face: int) -> dict[str, tuple[Any, list[np.ndarray]]]:
    from iblkit.gpu.textures import read_level
    from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
    from iblkit.ibl.prefilter import PrefilterConfig, prefilter
    from iblkit.io.hdr import load_hdr

    cube = equirect_to_cube(ctx, load_hdr(path).pixels, face).texture
    generate_cube_mips(ctx, cube)
    spec = prefilter(ctx, cube, PrefilterConfig(size=face, mip_count=6, samples=64))
    return {"skybox": (cube, [read_level(ctx, cube, 0)]),
            "prefiltered": (spec, [read_level(ctx, spec, m) for m in range(6)])}


def run_cpu_profiles(opts: Options) -> dict[str, Any]:
    from iblkit.codecs import bc6h_cpu
    from iblkit.codecs.bc6h import encode_bc6h
    from iblkit.gpu import get_context

    ctx = get_context()
    face, margin = int(opts.param("face")), opts.number("margin")
    maps = _maps(opts, 1 if opts.smoke else 2 if opts.quick else None)
    gpu_q = GPU_QUALITIES[:2] if opts.quick else GPU_QUALITIES
    profiles = ISPC_PROFILES[:2] if opts.smoke else ISPC_PROFILES
    scores: dict[str, dict[str, list[float]]] = {}  # encoder -> product -> per map
    speed: dict[str, list[float]] = {}
    rows = []
    saved = bc6h_cpu.PROFILES["default"]
    try:
        for path in maps:
            for product, (tex, levels) in _products(ctx, path, face).items():
                for q in gpu_q:
                    blobs = encode_bc6h(ctx, tex, quality=q,
                                        mips=range(len(levels))).read_levels(ctx)
                    scores.setdefault(f"gpu {q}", {}).setdefault(product, []).append(
                        _score(levels, blobs))
                texels = sum(lv.shape[0] * lv.shape[1] * lv.shape[2] for lv in levels)
                for p in profiles:
                    bc6h_cpu.PROFILES["default"] = p  # type: ignore[index]
                    c0 = time.process_time()
                    blobs = bc6h_cpu.encode_levels(levels, "default", threads=1)
                    cpu = max(time.process_time() - c0, 1e-9)
                    scores.setdefault(f"ispc {p}", {}).setdefault(product, []).append(
                        _score(levels, blobs))
                    if product == "prefiltered":
                        speed.setdefault(f"ispc {p}", []).append(texels / cpu / 1e6)
    finally:
        bc6h_cpu.PROFILES["default"] = saved  # type: ignore[index]
    ref = scores["gpu default"]
    for name, per in scores.items():
        rel = [o / r for prod in per for o, r in zip(per[prod], ref[prod], strict=True)]
        figures: dict[str, Any] = {f"{prod}_mean_rmsle": float(np.mean(v))
                                   for prod, v in per.items()}
        figures.update(mean_over_gpu_default=float(np.mean(rel)),
                       worst_over_gpu_default=max(rel))
        if name in speed:
            figures["mtexel_per_cpu_s"] = float(np.median(speed[name]))
        rows.append(row(name, "iblkit" if name.startswith("gpu") else "ispc-texcomp", None,
                        **figures))
    for q in gpu_q:
        ratios = {p: float(np.mean([o / g for prod in scores[f"gpu {q}"] for o, g in zip(
            scores[f"ispc {p}"][prod], scores[f"gpu {q}"][prod], strict=True)]))
            for p in profiles}
        ok = [p for p in profiles if ratios[p] <= 1 + margin]
        pick = ok[0] if ok else profiles[-1]
        rows.append(row(f"stand-in for GPU {q}", "ispc-texcomp", None, profile=pick,
                        within_margin=bool(ok), mean_rmsle_over_gpu=ratios[pick]))
    return {"rows": rows, "info": {"face": face, "margin": margin,
                                   "maps": [p.stem for p in maps], "adapter": ctx.info.label}}
