"""`iblkit batch` of many 1024×512 maps in one process: maps per second and GPU busy share.

The maps are the sunrise map turned about +Y by a different angle each (its columns rolled),
so every one has its own content hash and the same statistics; they are written once per run
as half-float ZIP EXRs (untimed, in a separate child). The timed part is one
:func:`iblkit.batch.run_batch` with ``use_cache=False`` (as ``iblkit batch --no-cache``), one
GPU context for the whole batch. GPU busy = the items' summed GPU timestamp time over the
batch's wall time. ``--quick`` and ``--smoke`` bake a tiny recipe (on a CPU driver the
default's GPU work would be all there is to see); the default run bakes the default recipe.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.api import Options, SkipWorkload, data_dir, require, row

#: Maps in the batch: the issue's 100 on a GPU host; fewer where each costs seconds.
COUNT, QUICK_COUNT, SMOKE_COUNT = 100, 12, 3
#: ``--smoke``: maps of this width (a quarter of the sunrise's).
SMOKE_WIDTH = 256


def _count(opts: Options) -> int:
    return SMOKE_COUNT if opts.smoke else QUICK_COUNT if opts.quick else COUNT


def _folder(opts: Options) -> Path:
    return opts.work / "maps"


def prepare(opts: Options) -> dict[str, Any]:
    import OpenEXR

    with OpenEXR.File(str(require(data_dir() / "hdri" / "blender_sunrise.exr"))) as f:
        rgb = np.asarray(f.channels()["RGB"].pixels, dtype=np.float32)
    if opts.smoke:
        k = rgb.shape[1] // SMOKE_WIDTH
        rgb = rgb.reshape(rgb.shape[0] // k, k, rgb.shape[1] // k, k, 3).mean(axis=(1, 3))
    folder = _folder(opts)
    folder.mkdir(parents=True, exist_ok=True)
    n, w = _count(opts), rgb.shape[1]
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for i in range(n):
        turned = np.ascontiguousarray(np.roll(rgb, i * w // n, axis=1).astype(np.float16))
        with OpenEXR.File(header, {"RGB": turned}) as f:
            f.write(str(folder / f"map{i:03d}.exr"))
    return {"info": {"maps": n, "size": f"{w}×{rgb.shape[0]}"}}


def run(opts: Options) -> dict[str, Any]:
    from benchmarks.workloads.bake import recipe
    from iblkit.batch import run_batch

    folder = _folder(opts)
    maps = sorted(folder.glob("*.exr"))
    if not maps:
        raise SkipWorkload(f"no maps in {folder} (the preparation did not run)")
    rec = recipe(Options(smoke=opts.quick))  # --quick and --smoke: the tiny recipe
    with tempfile.TemporaryDirectory(dir=opts.work) as out:
        t0 = time.perf_counter()
        report = run_batch(folder, out, recipe=rec, use_cache=False)
        wall = time.perf_counter() - t0
        e2e = opts.since_launch()
        if report.failed:
            raise RuntimeError(f"{len(report.failed)} of {len(maps)} maps failed: "
                               f"{report.failed[0]['error']}")
        manifests = [json.loads(p.read_text("utf-8"))
                     for p in sorted(Path(out, "env").glob("*/manifest.json"))]
    gpu_ms = [sum(m["timings_ms"].get("gpu", {}).values()) for m in manifests]
    stages: dict[str, list[float]] = {}
    for m in manifests[1:]:  # the first map also opens the GPU and compiles: steady state
        for k, v in m["timings_ms"].get("wall", {}).items():
            stages.setdefault(k, []).append(v)
    per_map = {k: statistics.median(v) for k, v in stages.items()}
    n = len(manifests)
    return {"rows": [row(
        f"iblkit batch: {n} maps ({rec.prefilter_size}²×{rec.prefilter_mips}, "
        f"{rec.samples} samples)", "iblkit", wall, e2e_s=e2e, maps_per_s=n / wall,
        gpu_busy=sum(gpu_ms) / 1e3 / wall if any(gpu_ms) else None,
        gpu_ms_per_map=statistics.median(gpu_ms) if gpu_ms else None,
        wall_stages_ms=per_map)],
        "info": {"maps": n, "adapter": manifests[0]["adapter"] if manifests else None,
                 **_pipeline()}}


def _pipeline() -> dict[str, Any]:
    """The local executor's bake threads and held-map budget (a tree before the pipeline has
    threads only)."""
    from iblkit.batch import local

    out: dict[str, Any] = {"bakes_in_flight": getattr(local, "BAKES_IN_FLIGHT", None)}
    try:
        from iblkit.ibl.bake_gates import DEFAULT_HELD_TEXELS
    except ImportError:
        return out
    return {**out, "held_texels": DEFAULT_HELD_TEXELS}

