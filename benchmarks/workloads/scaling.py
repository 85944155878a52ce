"""``batch-scaling`` (was batch_scaling.py): items/s of ``iblkit batch``, the local executor
and then Ray with each pool size of ``actors``, every run in a fresh output folder and a cold
cache (issue 17). Per-item costs (median seconds of bakes and of textures, input and output
bytes) feed the model in docs/scaling.md.

``gpu-textures=yes``: every run passes ``--encoder gpu --preset P``, so the local executor
shares one GpuBatcher and Ray sends the textures to its actor pool in chunks (one batcher per
actor); with ``envs=0`` the runs are textures alone, and each run reports the chunks and the
GPU submissions their records name.

Ray runs on a cluster started here with only loopback networking: the workload runs its
measurement in a private network + PID namespace (root, ``unshare``), starts a head with the
machine's CPUs (and GPUs: ``num-gpus``, else Ray's detection) per pool size, and stops it.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.api import Options, Param, SkipWorkload, row

ROOT = Path(__file__).resolve().parents[2]
PORT = 6398
PARAMS = (
    Param("envs", "8", "environment maps in the library", smoke="1"),
    Param("textures", "24", "textures in the library", smoke="2"),
    Param("size", "256", "texture side (px)", smoke="16"),
    Param("actors", "1,2", "Ray actor pool sizes", smoke="1"),
    Param("gpus-per-actor", "", "Ray GPUs per actor (empty: iblkit's default)"),
    Param("num-gpus", "", "GPUs the Ray head offers (empty: Ray's detection; 0: lavapipe)"),
    Param("full-bake", "no", "the default bake recipe (else a small one)"),
    Param("gpu-textures", "no", "textures on the GPU encoders (--encoder gpu)"),
    Param("preset", "default", "BC7 effort with gpu-textures"),
)


def _batch(lib: Path, out: Path, cache: Path, flags: list[str], extra: list[str]) -> dict:
    env = {**os.environ, "IBLKIT_CACHE_DIR": str(cache)}
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "iblkit", "batch", str(lib), "-o", str(out), "-q",
                        "--json", *flags, *extra], capture_output=True, text=True, env=env,
                       timeout=3600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"batch failed ({p.returncode}): {p.stderr[-2000:]}")
    items = json.loads(p.stdout)["items"]
    sec = {k: [r["seconds"] for r in items if r["kind"] == k] for k in ("env", "texture")}
    size = {k: sum(f.stat().st_size for r in items if r["kind"] == k
                   for f in (out / o for o in r["outputs"])) for k in ("env", "texture")}
    chunks = {r["chunk"]["id"]: r["chunk"] for r in items if r.get("chunk")}
    subs = [c["gpu_submissions"] for c in chunks.values() if c["gpu_submissions"] is not None]
    gpu_textures = [r for r in items if r["kind"] == "texture"
                    and r["adapter"] not in (None, "cpu")]
    return {"items": len(items), "wall_s": wall, "items_per_s": len(items) / wall,
            "median_env_s": statistics.median(sec["env"]) if sec["env"] else None,
            "median_texture_s": statistics.median(sec["texture"]) if sec["texture"] else None,
            "env_output_bytes": size["env"], "texture_output_bytes": size["texture"],
            "adapter": next((r["adapter"] for r in items if r["kind"] == "env"), None),
            "gpu_textures": len(gpu_textures), "chunks": len(chunks),
            "chunk_gpu_submissions": sum(subs) if subs else None}


def _loopback_up() -> None:
    """``ip link set lo up`` without iproute2 (the GPU host's image may lack it)."""
    import fcntl
    import socket
    import struct

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        flags = struct.unpack("16sH", fcntl.ioctl(s, 0x8913, struct.pack("16sH", b"lo", 0))
                              [:18])[1]  # SIOCGIFFLAGS
        fcntl.ioctl(s, 0x8914, struct.pack("16sH", b"lo", flags | 1))  # SIOCSIFFLAGS, IFF_UP


def inside(params: dict[str, str], work: Path) -> dict[str, Any]:
    """The measurement, in the private namespaces: the library, the local run, Ray's runs."""
    _loopback_up()
    tests = str(ROOT / "tests")
    if tests not in sys.path:
        sys.path.insert(0, tests)
    from batch_data import make_library

    lib = make_library(work / "lib", int(params["envs"]), int(params["textures"]),
                       int(params["size"]))
    flags = [] if params["full-bake"] == "yes" else [
        "--samples", "64", "--prefilter-size", "64", "--prefilter-mips", "7"]
    if params["gpu-textures"] == "yes":
        flags += ["--encoder", "gpu", "--preset", params["preset"]]
    runs = {"local": _batch(lib, work / "o-local", work / "c-local", flags, [])}
    os.environ.update(RAY_AUTH_TOKEN=secrets.token_hex(32), RAY_USAGE_STATS_ENABLED="0")
    # as modules, not console scripts: the GPU host installs wheels with --target, no venv
    ray_cli = [sys.executable, "-m", "ray.scripts.scripts"]
    for n in [int(a) for a in params["actors"].split(",") if a.strip()]:
        # a cluster per pool size: its workers take IBLKIT_CACHE_DIR (a cold one) at start
        cache = work / f"c-ray{n}"
        start = [*ray_cli, "start", "--head", f"--port={PORT}", f"--num-cpus={os.cpu_count()}",
                 "--include-dashboard=false", "--disable-usage-stats",
                 f"--temp-dir={work / 'ray'}",
                 *([f"--num-gpus={params['num-gpus']}"] if params["num-gpus"] else [])]
        try:
            started = subprocess.run(start, capture_output=True, text=True, timeout=120,
                                     env={**os.environ, "IBLKIT_CACHE_DIR": str(cache)})
            if started.returncode != 0:
                last = (started.stderr.strip().splitlines() or ["no output"])[-1]
                raise RuntimeError(f"ray start failed ({started.returncode}): {last}")
            extra = ["--executor", "ray", "--address", f"127.0.0.1:{PORT}", "--actors", str(n)]
            if params["gpus-per-actor"]:
                extra += ["--gpus-per-actor", params["gpus-per-actor"]]
            runs[f"ray, {n} actors"] = _batch(lib, work / f"o-ray{n}", cache, flags, extra)
        finally:
            subprocess.run([*ray_cli, "stop", "--force"], capture_output=True, timeout=120)
    inputs = {k: sum(f.stat().st_size for f in lib.glob(g))
              for k, g in (("env", "*.exr"), ("texture", "*.png"))}
    return {"runs": runs, "inputs_bytes": inputs, "flags": flags}


_INSIDE = ("import json, sys; from pathlib import Path; "
           "from benchmarks.workloads.scaling import inside; "
           "work = Path(sys.argv[2]); "
           "(work / 'result.json').write_text(json.dumps(inside(json.loads(sys.argv[1]), work)))")


def run(opts: Options) -> dict[str, Any]:
    import ray  # noqa: F401  (the optional executor: a missing module is a skip)

    if os.geteuid() != 0 or shutil.which("unshare") is None:
        raise SkipWorkload("the private network namespace needs root and unshare (util-linux "
                           "not installed or not root)")
    params = {p.name: opts.param(p.name) for p in PARAMS}
    for key in ("full-bake", "gpu-textures"):
        params[key] = "yes" if opts.flag(key) else "no"
    # a short path in the system's temp folder: Ray's sockets live under it (AF_UNIX paths
    # are limited to 107 bytes; the harness's work folder is too deep)
    work = Path(tempfile.mkdtemp(prefix="iblkit-scaling-"))
    try:
        done = subprocess.run(["unshare", "-n", "-p", "-m", "-f", "--mount-proc", "--kill-child",
                               sys.executable, "-c", _INSIDE, json.dumps(params), str(work)],
                              cwd=ROOT, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                  p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)},
                              capture_output=True, text=True, timeout=3600)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"the namespaced run failed (exit {done.returncode}): {last}")
        result = json.loads((work / "result.json").read_text())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    rows = [row(f"{name}: {r['items']} items", "iblkit", r["wall_s"],
                **{k: v for k, v in r.items() if k != "wall_s"})
            for name, r in result["runs"].items()]
    return {"rows": rows, "info": {"inputs_bytes": result["inputs_bytes"],
                                   "flags": result["flags"], "cpus": os.cpu_count()}}
