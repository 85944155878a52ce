"""Items/s of ``iblkit batch``: the local executor, then Ray with 1..N bake actors, each in a
fresh output folder and a cold cache (issue 17).

    python -m benchmarks.batch_scaling [--envs 8] [--textures 24] [--size 256] [--actors 1,2]
        [--gpus-per-actor F] [--num-gpus N] [--full-bake] [--gpu-textures [--preset P]]
        [--json FILE]

``--gpu-textures``: every run passes ``--encoder gpu --preset P`` (default ``default``), so
the local executor shares one GpuBatcher and Ray sends the textures to its actor pool in
chunks (one batcher per actor); with ``--envs 0`` the runs are textures alone. Each run
then also reports the chunks and the GPU submissions their records name.

Ray runs on a cluster started here with only loopback networking: the script re-runs itself
in a private network + PID namespace (root, `unshare`), starts a head with the machine's
CPUs (and GPUs: --num-gpus, else Ray's detection), and stops it. Per-item costs (median
seconds of bakes and of textures, input and output bytes) feed the model in docs/scaling.md.
"""

from __future__ import annotations

import argparse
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
PORT = 6398


def _library(work: Path, envs: int, textures: int, size: int) -> Path:
    from batch_data import make_library

    return make_library(work / "lib", envs, textures, size)


def _batch(lib: Path, out: Path, cache: Path, flags: list[str], extra: list[str]) -> dict:
    env = {**os.environ, "IBLKIT_CACHE_DIR": str(cache)}
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "iblkit", "batch", str(lib), "-o",
                        str(out), "-q", "--json", *flags, *extra], capture_output=True,
                       text=True, env=env, timeout=3600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"batch failed ({p.returncode}): {p.stderr[-2000:]}")
    report = json.loads(p.stdout)
    items = report["items"]
    sec = {k: [r["seconds"] for r in items if r["kind"] == k] for k in ("env", "texture")}
    size = {k: sum(f.stat().st_size for r in items if r["kind"] == k for f in
                   (out / o for o in r["outputs"])) for k in ("env", "texture")}
    chunks = {r["chunk"]["id"]: r["chunk"] for r in items if r.get("chunk")}
    subs = [c["gpu_submissions"] for c in chunks.values() if c["gpu_submissions"] is not None]
    gpu_textures = [r for r in items if r["kind"] == "texture" and r["adapter"] not in
                    (None, "cpu")]
    return {"items": len(items), "wall_s": round(wall, 2),
            "items_per_s": round(len(items) / wall, 3),
            "median_env_s": round(statistics.median(sec["env"]), 3) if sec["env"] else None,
            "median_texture_s": (round(statistics.median(sec["texture"]), 3)
                                 if sec["texture"] else None),
            "output_bytes": size, "adapter": next((r["adapter"] for r in items
                                                   if r["kind"] == "env"), None),
            "gpu_textures": len(gpu_textures),
            "texture_adapter": next((r["adapter"] for r in gpu_textures), None),
            "chunks": len(chunks), "chunk_gpu_submissions": sum(subs) if subs else None}


def _loopback_up() -> None:
    """``ip link set lo up`` without iproute2 (the GPU host's image may lack it)."""
    import fcntl
    import socket
    import struct

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        flags = struct.unpack("16sH", fcntl.ioctl(s, 0x8913, struct.pack("16sH", b"lo", 0))
                              [:18])[1]  # SIOCGIFFLAGS
        fcntl.ioctl(s, 0x8914, struct.pack("16sH", b"lo", flags | 1))  # SIOCSIFFLAGS, IFF_UP


def inside(args: argparse.Namespace, work: Path) -> dict:
    _loopback_up()
    lib = _library(work, args.envs, args.textures, args.size)
    flags = [] if args.full_bake else ["--samples", "64", "--prefilter-size", "64",
                                       "--prefilter-mips", "7"]
    if args.gpu_textures:
        flags += ["--encoder", "gpu", "--preset", args.preset]
    inputs = {k: sum(f.stat().st_size for f in lib.glob(g)) for k, g in
              (("env", "*.exr"), ("texture", "*.png"))}
    results = {"inputs_bytes": inputs, "cpus": os.cpu_count(), "flags": flags, "runs": {}}
    results["runs"]["local"] = _batch(lib, work / "o-local", work / "c-local", flags, [])
    os.environ.update(RAY_AUTH_TOKEN=secrets.token_hex(32), RAY_USAGE_STATS_ENABLED="0")
    # as modules, not console scripts: the GPU host installs wheels with --target, no venv
    ray_cli = [sys.executable, "-m", "ray.scripts.scripts"]
    for n in args.actors:
        # a cluster per pool size: its workers take IBLKIT_CACHE_DIR (a cold one) at start
        cache = work / f"c-ray{n}"
        start = [*ray_cli, "start", "--head", f"--port={PORT}", f"--num-cpus={os.cpu_count()}",
                 "--include-dashboard=false", "--disable-usage-stats",
                 f"--temp-dir={work / 'ray'}",
                 *([f"--num-gpus={args.num_gpus}"] if args.num_gpus is not None else [])]
        try:
            subprocess.run(start, check=True, capture_output=True, timeout=120,
                           env={**os.environ, "IBLKIT_CACHE_DIR": str(cache)})
            extra = ["--executor", "ray", "--address", f"127.0.0.1:{PORT}", "--actors", str(n)]
            if args.gpus_per_actor is not None:
                extra += ["--gpus-per-actor", str(args.gpus_per_actor)]
            results["runs"][f"ray-{n}-actors"] = _batch(lib, work / f"o-ray{n}", cache, flags,
                                                        extra)
        finally:
            subprocess.run([*ray_cli, "stop", "--force"], capture_output=True, timeout=120)
    return results


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--textures", type=int, default=24)
    p.add_argument("--size", type=int, default=256, help="texture side (px)")
    p.add_argument("--actors", default="1,2", help="comma-separated Ray actor pool sizes")
    p.add_argument("--gpus-per-actor", type=float)
    p.add_argument("--num-gpus", type=int,
                   help="GPUs the Ray head offers (default: Ray's detection; 0: lavapipe)")
    p.add_argument("--full-bake", action="store_true", help="default bake recipe")
    p.add_argument("--gpu-textures", action="store_true",
                   help="textures on the GPU encoders (--encoder gpu): Ray's GPU actor chunks")
    p.add_argument("--preset", default="default", choices=("fast", "default", "best"),
                   help="BC7 effort with --gpu-textures")
    p.add_argument("--json", type=Path)
    p.add_argument("--inside", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    args.actors = [int(a) for a in args.actors.split(",")]
    if args.inside:
        (args.inside / "result.json").write_text(json.dumps(inside(args, args.inside)))
        return
    work = Path(tempfile.mkdtemp(prefix="iblkit-batch-bench-"))
    try:
        argv = sys.argv[1:]
        subprocess.run(["unshare", "-n", "-p", "-m", "-f", "--mount-proc", "--kill-child",
                        sys.executable, "-m", "benchmarks.batch_scaling", *argv,
                        "--inside", str(work)],
                       check=True, cwd=ROOT, timeout=3600)
        result = json.loads((work / "result.json").read_text())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")


if __name__ == "__main__":
    main()
