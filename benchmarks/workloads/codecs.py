"""Block compression: BC6H on cube faces (iblkit GPU vs ispc-texcomp) and the PBR set to
BC7/BC5 (iblkit's pipeline, and the raw encoders side by side; every image and encoder: the
``texture-encoders`` workload).

The encoder calls, decoders and quality measures are benchmarks/bc6h_measures.py's and
texture_measures.py's (shared with bc6h.py and materials.py); this module only picks the
cases and turns them into rows.
"""

from __future__ import annotations

import os
import tempfile
import time
from typing import Any

import numpy as np

from benchmarks.api import Options, data_dir, require, row

SMOKE_SIZE = 64
#: (iblkit row, peer row, quality key) pairs compared in the summary.
TEXTURE_PAIRS = (
    ("BC7 basecolor: iblkit default (ispc basic)", "BC7 basecolor: ispc-texcomp basic",
     "psnr_rgb"),
    ("BC5 normal: iblkit default (quicktex, strips)", "BC5 normal: quicktex bc5", "psnr_rg"),
)


def run_bc6h(opts: Options) -> dict[str, Any]:
    from benchmarks import bc6h_measures as b
    from iblkit.gpu import get_context

    ctx = get_context()
    face = 16 if opts.smoke else 64 if opts.quick else 256
    tex, ref = b.make_cube(ctx, require(data_dir() / "hdri" / "blender_sunrise.exr"), face)
    ref = np.clip(np.nan_to_num(ref.astype(np.float32)), 0, 65504)
    texels = 6 * face * face
    moved = texels * 8 + texels  # rgba16float read, 1 byte per texel (16 B / 4×4) written
    rows = []
    qualities = ("fast",) if opts.smoke else ("fast", "default") if opts.quick else (
        "fast", "default", "best")
    for q in qualities:
        t0 = time.perf_counter()
        b.iblkit_encode(ctx, tex, q)  # compiles this quality's pipeline
        cold = time.perf_counter() - t0
        blob, wall, gpu = b.iblkit_encode(ctx, tex, q)
        got = b.decode_faces(blob, face)
        rows.append(row(f"iblkit {q}", "iblkit", wall, gpu_ms={"bc6h": gpu * 1e3} if gpu else None,
                        cold_s=cold, rmsle=b.rmsle(ref, got), psnr=b.psnr(ref, got),
                        mtexel_per_s=texels / wall / 1e6, bytes_moved=moved))
    rgba = np.concatenate([ref, np.ones_like(ref[..., :1])], axis=-1)
    from benchmarks.peers import ispc_bc6h

    for p in ("basic",) if opts.quick else ("basic", "slow"):
        blob, wall = ispc_bc6h(rgba, p)
        got = b.decode_faces(blob, face)
        rows.append(row(f"ispc-texcomp {p}", "ispc-texcomp", wall, threads=1,
                        rmsle=b.rmsle(ref, got), psnr=b.psnr(ref, got),
                        mtexel_per_s=texels / wall / 1e6))
    return {"rows": rows, "info": {"face": face, "adapter": ctx.info.label,
                                   "decoder": "imagecodecs.bcn_decode"}}


def _system(method: str) -> str:
    return "iblkit" if method.startswith("iblkit") else method.split()[0]


def run_textures(opts: Options) -> dict[str, Any]:
    from benchmarks import texture_measures as bt
    from iblkit.texture.batch import folder_items, process_textures
    from iblkit.texture.options import TextureOptions

    pbr = require(data_dir() / "pbr" / "ceramic_small_diamond")
    items, notes = folder_items(pbr)
    rows = []
    # --smoke: every map at 64² at most, and the raw encoders on a 64² corner
    settings = TextureOptions(max_size=SMOKE_SIZE if opts.smoke else None)
    with tempfile.TemporaryDirectory(dir=opts.work) as out:
        t0 = time.perf_counter()
        results = process_textures(items, options=settings, output_dir=out, use_cache=False)
        wall = time.perf_counter() - t0
    mpix = sum(r.width * r.height for r in results) / 1e6
    psnrs = [v for r in results for k, v in r.quality.items()
             if k in ("psnr_rgb", "psnr_rg") and isinstance(v, float) and v != float("inf")]
    rows.append(row(f"iblkit batch: {len(results)} maps, default preset, full mips", "iblkit",
                    wall, e2e_s=opts.since_launch(), threads=os.cpu_count(),
                    base_mpix=mpix, min_base_psnr=min(psnrs) if psnrs else None))
    cases = [("BC7 basecolor", "bc7", pbr / "ceramic_small_diamond_basecolor.png",
              bt.bc7_methods(opts.quick), 3),
             ("BC5 normal", "bc5", pbr / "ceramic_small_diamond_normal.png", bt.bc5_methods(), 2)]
    for label, kind, path, methods, channels in cases:
        img = bt.load_u8(path)
        if opts.smoke:
            img = np.ascontiguousarray(img[:SMOKE_SIZE, :SMOKE_SIZE])
        h, w = img.shape[:2]
        key = "psnr_rgb" if channels == 3 else "psnr_rg"
        for method, threads, fn in methods:
            data, secs = bt.timed(lambda fn=fn, img=img: fn(img), 1)
            dec = bt.t2d(data, w, h, kind)
            rows.append(row(f"{label}: {method}", _system(method), secs, threads=threads,
                            mpix_per_s=w * h / secs / 1e6,
                            **{key: bt.psnr(img[..., :channels], dec[..., :channels])}))
    return {"rows": rows, "info": {"notes": notes, "decoder": "texture2ddecoder"}}
