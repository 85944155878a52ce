"""``texture-host``: the host's share of one texture, stage by stage (issue 29 item 3).

A batch of textures on a GPU host runs as fast as its slower side: the GPU's encode, or the
host's load, mip levels, quality figures and file per texture spread over the host's cores.
This workload measures the host side: the shared 1024² PBR maps (base colour as ``color``,
normal as ``normal``, roughness as ``linear``, ambient occlusion as ``mask``), cropped to
``size``, each processed ``runs`` times by ``process_texture`` (no cache) in a fresh child per
tree, this one and ``--base``'s, alternated per repetition. Per map: the calling thread's CPU
time for the whole call, and per stage (``TextureResult.stages_cpu_ms``, where the tree has
it) the thread CPU of ``lookup``, ``load``, ``levels``, ``encode``, ``quality``, ``write``;
``host_cpu_ms`` is the call's thread CPU without ``encode`` and the GPU pipeline wait (the
block encode is the GPU's share with ``encoder=gpu``; with ``cpu`` the strip threads do it
off this thread), only for a tree with stages: compare trees by ``call_cpu_ms``, which both
have. ``host_textures_per_core_s`` = 1000 / host_cpu_ms: what one core sustains (a host of N
cores: at most N times that, less where the GIL or memory bandwidth binds).
Medians over the runs; thread CPU, so a GPU wait or another process's load costs nothing.
"""

from __future__ import annotations

import json
import statistics
from typing import Any

from benchmarks.api import Options, Param, data_dir, require, row
from benchmarks.workloads.host import _env, _python, _trees

PARAMS = (
    Param("size", "1024", "crop of the shared maps (px)", smoke="32"),
    Param("runs", "3", "calls per map and tree (medians)", smoke="1"),
    Param("encoder", "cpu", "block encoders: cpu or gpu (lavapipe's GPU encode is slow)"),
    Param("preset", "fast", "BC7 effort"),
)

MAPS = (("basecolor", "color"), ("normal", "normal"), ("roughness", "linear"),
        ("ambient_occlusion", "mask"))
#: stages that are not the host's share: the block encode and the GPU pipeline compile wait
NOT_HOST = ("encode", "pipelines")

_CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path
import imagecodecs
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import process_texture

job = json.loads(sys.argv[1])
opts = TextureOptions(preset=job["preset"], encoder=job["encoder"])
with tempfile.TemporaryDirectory(dir=job["work"]) as d:
    tmp = Path(d)
    for name, role, src in job["maps"]:
        px = imagecodecs.imread(src)
        s = job["size"]
        path = tmp / f"{name}.png"
        imagecodecs.imwrite(path, px[:s, :s])
        process_texture(path, role, opts, output_dir=tmp / "warm", use_cache=False)  # compile
        for r in range(job["runs"]):
            c, t = time.thread_time(), time.perf_counter()
            res = process_texture(path, role, opts, output_dir=tmp / f"o{r}", use_cache=False)
            cpu, wall = (time.thread_time() - c) * 1e3, (time.perf_counter() - t) * 1e3
            print(json.dumps({"map": name, "role": role, "cpu_ms": cpu, "wall_ms": wall,
                              "stages_cpu_ms": getattr(res, "stages_cpu_ms", None) or {}}),
                  flush=True)
"""


def _median(values: list[float]) -> float:
    return round(statistics.median(values), 1)


def run(opts: Options) -> dict[str, Any]:
    pbr = require(data_dir() / "pbr" / "ceramic_small_diamond")
    maps = [(n, role, str(require(pbr / f"ceramic_small_diamond_{n}.png"))) for n, role in MAPS]
    job = {"maps": maps, "size": int(opts.param("size")), "runs": int(opts.param("runs")),
           "encoder": opts.param("encoder"), "preset": opts.param("preset"),
           "work": str(opts.work)}
    trees = _trees(opts)
    rows = []
    for label, tree in trees if opts.rep % 2 == 0 else trees[::-1]:
        out = _python(["-c", _CHILD, json.dumps(job)], _env(tree), f"the child of {label}")
        calls = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        calls_cpu, hosts = [], []
        for name, role, _ in maps:
            mine = [c for c in calls if c["map"] == name]
            call_cpu = statistics.median(c["cpu_ms"] for c in mine)
            calls_cpu.append(call_cpu)
            stages = {k: _median([c["stages_cpu_ms"].get(k, 0.0) for c in mine])
                      for k in mine[0]["stages_cpu_ms"]}
            extra: dict[str, Any] = {}
            if stages:  # a tree without stages has no host share apart from the encode's
                host = statistics.median(
                    c["cpu_ms"] - sum(v for k, v in c["stages_cpu_ms"].items() if k in NOT_HOST)
                    for c in mine)
                hosts.append(host)
                extra = {"host_cpu_ms": round(host, 1), "stages_cpu_ms": stages,
                         "host_textures_per_core_s": round(1e3 / host, 2)}
            rows.append(row(f"{name} as {role}, {job['size']}² + mips ({label})", "iblkit",
                            _median([c["wall_ms"] for c in mine]) / 1e3,
                            call_cpu_ms=round(call_cpu, 1), **extra))
        means: dict[str, Any] = {"call_cpu_ms": round(statistics.mean(calls_cpu), 1)}
        if hosts:
            mean = statistics.mean(hosts)
            means |= {"host_cpu_ms": round(mean, 1),
                      "host_textures_per_core_s": round(1e3 / mean, 2)}
        rows.append(row(f"the four maps, mean per texture ({label})", "iblkit", None, **means))
    return {"rows": rows, "info": {**{k: job[k] for k in ("size", "runs", "encoder", "preset")},
                                   "maps": [m[:2] for m in maps], "trees": [t[0] for t in trees]}}

