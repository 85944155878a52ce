"""Textures on the GPU encoders: BC7/BC5 chains per size and quality, several textures per
submission against one per texture, and ``iblkit batch``'s shared batcher.

Each repetition is a fresh process (the harness'), so ``--repeat`` is the number of runs and
``--timeout``/``--budget`` the time limits (a repetition that runs out is a failure).

``bc7-gpu`` (was bench_bc7_gpu.py; its options are parameters: ``--sizes`` -> ``sizes=``,
``--quality`` -> ``quality=``, ``--no-bc5`` -> ``bc5=no``, ``--threads`` -> ``threads=``,
``--runs`` -> ``--repeat``, ``--base`` -> ``--base``, ``--time-limit`` -> ``--budget``): the
shared PBR base colour tiled to size², its chain built by iblkit's colour filter (all levels
down to 1×1; ``bc5-normal=yes``: BC5 also on the shared normal map, its normal filter's
chain). Each tree (this one and ``--base SRC``'s, alternated repetition by repetition)
runs in a child process that compiles and warms the kernels on the chain's last levels, then
encodes each whole chain once: GPU ms (timestamp queries around each pass, summed; the call's
wall time where the adapter has none), Gtexel/s over all levels, the call's wall time
(upload, passes, read-back), GPU busy (GPU over wall), compute passes (dispatches),
submissions and the child's peak RSS. ``passes=20``: every dispatch recorded 20 times in
its submission, the figure the median repeat after the first quarter (``repeats`` in the
row; a short kernel between idle gaps runs at a lower clock); the default ``auto`` repeats a
chain whose dispatches took under 25 ms enough times for about 50 ms of GPU work.
``threads=32,64``: this tree's BC7 also with those threads per block (``quality@N`` rows;
the bytes are the same for every N). Checks (this tree; a miss fails the repetition): every
chain gives the bytes of the first repetition, a
256² crop encodes to the same bytes with 16 and the default threads per block; the base
level's RGB PSNR on a 512² crop beside ispc-texcomp slow's.

``gpu-batch`` (was bench_gpu_batch.py): ``count`` PNG sources (sizes cycled from ``sizes``,
roles cycled colour with alpha / linear / normal: BC7_SRGB, BC7_UNORM and BC5 kernels mix) run
through ``process_textures`` with the GPU encoders, no cache, after a warm-up, the ``modes``
rotated each repetition: ``batched`` (threads sharing one GpuBatcher, ``budget`` Mtexel per
submission), ``alone`` (threads, ``gpu_batch=False``: each chain its own submission) and
``processes`` (texture worker processes, texture/processes.py; warmed up on every source so
that each worker has opened its GPU). Textures/s, wall, CPU (this process and its worker
processes), GPU ms (timestamp queries over every submission; the threads' modes only), GPU
busy, submissions and textures per submission, the workers' busy fraction (``processes``:
the textures' own seconds over wall × workers; their GPU time is the workers', not timed),
the GPU's busy fraction by nvidia-smi where it exists (``gpu_busy_smi``, every mode: the mean
of utilization.gpu sampled every 100 ms, at the resolution of the driver's sample period),
peak RSS (this process plus its workers'), and this process' CPU per thread
(``cpu_s_by_thread``: the texture threads, which end with their pool, as ``ended threads``;
the wgpu poll thread; the driver's native threads by name). Fails unless every mode writes
the same bytes.

``batch-textures`` (was bench_batch_textures.py): ``run_batch``'s local executor on a library
of ``count`` textures (tests/batch_data.py: basecolor / normal / roughness / orm, so BC7 sRGB,
BC5, BC4 and BC7 linear mix) with ``encoder="gpu"``: ``shared`` (threads, one GpuBatcher),
``alone`` (threads, ``gpu_batch=False``) and ``processes`` (worker processes), with the same
figures; ``processes, first call`` is the warm-up run on the same library, the workers
starting (interpreter, imports, GPU device, kernels) within it. Fails unless every mode
writes the same bytes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.api import Options, Param, data_dir, require, row, same_each_repetition

ROOT = Path(__file__).resolve().parents[2]


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _thread_cpu() -> dict[int, tuple[str, float]]:
    """CPU seconds of each live thread of this process by native id, with a label: the
    Python thread's name (digits dropped) or, for a native thread (a driver's), its comm
    (Linux /proc; empty elsewhere)."""
    names = {t.native_id: "".join(c for c in t.name if not c.isdigit()).strip("-_ ")
             for t in threading.enumerate()}
    names.update({t.native_id: "wgpu poll" for t in threading.enumerate()
                  if type(t).__name__ == "PollThread"})
    tick, out = os.sysconf("SC_CLK_TCK"), {}
    with contextlib.suppress(OSError):
        for task in Path("/proc/self/task").iterdir():
            with contextlib.suppress(OSError, ValueError, IndexError):
                stat = (task / "stat").read_text()
                fields = stat[stat.rindex(")") + 2:].split()  # from field 3, the state
                tid = int(task.name)
                label = names.get(tid) or f"native {(task / 'comm').read_text().strip()}"
                out[tid] = (label, (int(fields[11]) + int(fields[12])) / tick)  # utime+stime
    return out


@contextlib.contextmanager
def _cpu_by_thread(into: dict[str, float]) -> Iterator[None]:
    """Fill ``into`` with the process CPU seconds spent in the block per thread label; the
    threads that ended within it (a pool's workers) together as ``ended threads``. Where
    a batch's CPU goes: its texture threads, the wgpu poll thread, the driver's threads."""
    before, c0 = _thread_cpu(), time.process_time()
    yield
    after, total = _thread_cpu(), time.process_time() - c0
    for tid, (label, cpu) in after.items():
        delta = cpu - before.get(tid, (label, 0.0))[1]
        if delta > 0:
            into[label] = round(into.get(label, 0.0) + delta, 2)
    live = sum(into.values())
    into["ended threads"] = round(max(0.0, total - live), 2)


def _alternated(modes: tuple[str, ...], rep: int) -> tuple[str, ...]:
    """``modes`` in a different order each repetition (rotated), so none always runs first."""
    k = rep % len(modes)
    return modes[k:] + modes[:k]


def _modes(opts: Options, known: tuple[str, ...]) -> tuple[str, ...]:
    """The ``modes`` parameter's modes, in ``known``'s order."""
    asked = [m for m in str(opts.param("modes")).split(",") if m]
    if not asked or not set(asked) <= set(known):
        raise ValueError(f"modes={opts.param('modes')}: one or more of {', '.join(known)}")
    return tuple(m for m in known if m in asked)


def _peak_rss(mode: str) -> float:
    """Peak RSS in MB: this process', plus its worker processes' in the ``processes`` mode."""
    return _peak_rss_mb() + (_children_peak_rss_mb() if mode == "processes" else 0.0)


def _children() -> list[int]:
    """Process ids of this process' children (the texture workers; Linux /proc)."""
    me, out = os.getpid(), []
    for d in Path("/proc").iterdir():
        with contextlib.suppress(OSError, ValueError, IndexError):
            stat = (d / "stat").read_text()
            if d.name.isdigit() and int(stat[stat.rindex(")") + 2:].split()[1]) == me:
                out.append(int(d.name))
    return out


def _children_cpu() -> dict[int, float]:
    """CPU seconds (user + system) of each live child process by pid."""
    tick, out = os.sysconf("SC_CLK_TCK"), {}
    for pid in _children():
        with contextlib.suppress(OSError, ValueError, IndexError):
            stat = Path(f"/proc/{pid}/stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            out[pid] = (int(fields[11]) + int(fields[12])) / tick
    return out


def _children_peak_rss_mb() -> float:
    """The live children's peak resident sets together (VmHWM), MB."""
    total = 0.0
    for pid in _children():
        with contextlib.suppress(OSError, ValueError):
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    total += int(line.split()[1]) / 1024
    return total


@contextlib.contextmanager
def _workers_cpu(into: dict[str, float]) -> Iterator[None]:
    """``into["cpu"]``: the CPU seconds this process and its child processes (the texture
    workers) spent in the block."""
    c0, k0 = time.process_time(), _children_cpu()
    yield
    k1 = _children_cpu()
    into["cpu"] = time.process_time() - c0 + sum(v - k0.get(pid, 0.0) for pid, v in k1.items())


#: nvidia-smi's sampling interval for the GPU's own busy fraction, ms.
SMI_MS = 100


@contextlib.contextmanager
def _smi_busy(into: dict[str, float | None]) -> Iterator[None]:
    """``into["smi_busy"]``: the mean of nvidia-smi's utilization.gpu (the share of its last
    sample period in which a kernel ran, any process's) over the block, as a fraction; None
    without nvidia-smi (other vendors, CPU drivers) or with no sample in the block. The worker
    processes' own devices are not timed by timestamp queries here, so this is their GPU's
    busy fraction."""
    into["smi_busy"] = None
    smi = shutil.which("nvidia-smi")
    if smi is None:
        yield
        return
    proc = subprocess.Popen([smi, "--query-gpu=utilization.gpu", "--format=csv,noheader,nounits",
                             f"--loop-ms={SMI_MS}"], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    samples: list[float] = []

    def read() -> None:
        for line in proc.stdout or ():
            with contextlib.suppress(ValueError):
                samples.append(float(line.split(",")[0]))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        yield
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        reader.join(timeout=10)
        into["smi_busy"] = sum(samples) / len(samples) / 100 if samples else None


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# --- gpu-batch ------------------------------------------------------------------------------

BATCH_PARAMS = (
    Param("count", "24", "textures", smoke="3"),
    Param("sizes", "64,128", "texture sizes, cycled", smoke="16,32"),
    Param("preset", "fast", "BC7 effort: fast, default or best"),
    Param("jobs", "", "textures at once (empty: as iblkit)"),
    Param("budget", "", "Mtexel per submission in batched mode (empty: gpu_batch.py's)"),
    Param("modes", "batched,alone,processes", "modes to run"),
)

ROLES = ("color", "linear", "normal")


def write_sources(folder: Path, count: int, sizes: list[int]) -> list[Any]:
    """``count`` PNGs: a gradient plus seeded noise each, sizes and roles cycled."""
    from PIL import Image

    from iblkit.texture.batch import TextureItem
    from iblkit.texture.process import Role

    items = []
    for i in range(count):
        n, role = sizes[i % len(sizes)], Role(ROLES[i % len(ROLES)])
        rng = np.random.default_rng(i)
        y, x = np.mgrid[0:n, 0:n] / n
        px = np.stack([x, y, 1 - x * y, 0.5 + 0.5 * np.sin(9 * x)], -1) * 200
        px = px + rng.integers(0, 56, px.shape)
        channels = 4 if role is Role.COLOR else 3
        path = folder / f"t{i:03d}_{role.value}.png"
        Image.fromarray(np.clip(px[..., :channels], 0, 255).astype(np.uint8)).save(path)
        items.append(TextureItem(path, role))
    return items


@contextlib.contextmanager
def _timed_alone(total: list[float], quality: str) -> Iterator[None]:
    """The one-texture-per-submission path (what ``encode_bc7_levels``/``encode_bc5_levels``
    do: record one chain, submit, read back) with a PassTimer span over each submission, so
    both modes measure GPU time the same way."""
    from iblkit.codecs import bc5_gpu, bc7_gpu
    from iblkit.codecs.gpu_levels import Recorded, encode_in_batches, submit_recorded
    from iblkit.gpu import PassTimer

    lock = threading.Lock()
    bc7, bc5 = bc7_gpu.encode_bc7_levels, bc5_gpu.encode_bc5_levels

    def timed(record: Callable[..., Recorded]) -> Callable[..., list[bytes]]:
        def one(c: Any, levels: list[np.ndarray]) -> list[bytes]:
            enc = c.device.create_command_encoder()
            span = PassTimer(c, capacity=1)
            span.begin_span(enc, "submission")
            rec = record(c, enc, levels)
            span.end_span(enc)
            (blocks,) = submit_recorded(c, enc, [rec], span).wait()
            with lock:
                total.append(span.results().get("submission", 0.0))
            return blocks

        def run(c: Any, levels: list[np.ndarray], **kw: Any) -> list[bytes]:
            return encode_in_batches(c, levels, one)
        return run

    bc7_gpu.encode_bc7_levels = timed(  # type: ignore[assignment]
        lambda c, e, lv: bc7_gpu.record_bc7(c, e, lv, quality=quality))
    bc5_gpu.encode_bc5_levels = timed(bc5_gpu.record_bc5)  # type: ignore[assignment]
    try:
        yield
    finally:
        bc7_gpu.encode_bc7_levels, bc5_gpu.encode_bc5_levels = bc7, bc5


def _batch_once(items: list[Any], out: Path, mode: str, opts: Options,
                ctx: Any) -> dict[str, float]:
    from iblkit.codecs.gpu_batch import DEFAULT_BUDGET, GpuBatcher, Submission
    from iblkit.texture.batch import process_textures
    from iblkit.texture.options import TextureOptions

    gpu_ms: list[float] = []
    seen: list[Submission] = []
    preset, jobs = opts.param("preset"), int(opts.param("jobs") or 0) or None
    budget = float(opts.param("budget") or DEFAULT_BUDGET / 2**20)
    kw = {"options": TextureOptions(preset=preset, encoder="gpu"), "use_cache": False,
          "output_dir": out}
    threads: dict[str, float] = {}
    cpu: dict[str, float] = {}
    smi: dict[str, float | None] = {}
    t0 = time.perf_counter()
    with _cpu_by_thread(threads), _workers_cpu(cpu), _smi_busy(smi):
        if mode == "batched":
            with GpuBatcher(int(budget * 2**20), ctx=ctx, on_submit=seen.append,
                            timed=True) as batcher:
                process_textures(items, jobs, gpu_batch=batcher, processes=False, **kw)
            gpu_ms = [s.gpu_ms or 0.0 for s in seen]
        elif mode == "alone":
            with _timed_alone(gpu_ms, preset):  # the GPU presets are the GPU qualities
                process_textures(items, jobs, gpu_batch=False, processes=False, **kw)
        else:  # the workers' GPU time is theirs: not timed
            done = process_textures(items, jobs, processes=True, **kw)
    wall = time.perf_counter() - t0
    busy = None
    if mode == "processes":  # the textures' own time (their stages) over the workers' time
        busy = _busy([sum(r.stages_ms.values()) / 1e3 for r in done], wall, jobs)
    return {"wall": wall, "cpu": cpu["cpu"], "gpu_ms": sum(gpu_ms) if gpu_ms else None,
            "cpu_by_thread": threads, "busy": busy, "smi_busy": smi["smi_busy"],
            "subs": len(seen) if mode == "batched" else len(gpu_ms) or None,
            "per": statistics.mean(s.textures for s in seen) if seen else 1.0}


def _busy(texture_s: list[float], wall: float, jobs: int | None) -> float:
    """Worker processes' busy fraction: the textures' own seconds over wall x workers (what
    the start, the end's stragglers and the hand-offs leave idle is the rest)."""
    from iblkit.texture.processes import default_processes

    workers = min(jobs or default_processes(), len(texture_s))
    return sum(texture_s) / (wall * max(workers, 1))


def _warm(mode: str, items: list[Any]) -> list[Any]:
    """What a mode warms up on: the worker processes all of them (each opens its GPU and
    compiles the kernels on its first texture), the threads' kernels a few."""
    return items if mode == "processes" else items[:3]


def run_gpu_batch(opts: Options) -> dict[str, Any]:
    from iblkit.gpu import get_context

    ctx = get_context()
    count = int(opts.param("count"))
    rows, outs = [], {}
    with tempfile.TemporaryDirectory(dir=opts.work) as tmp:
        root = Path(tmp)
        (root / "src").mkdir()
        items = write_sources(root / "src", count, opts.ints("sizes"))
        modes = _modes(opts, ("batched", "alone", "processes"))
        for mode in modes:  # warm-up: compile, worker start
            _batch_once(_warm(mode, items), root / f"warm-{mode}", mode, opts, ctx)
        for mode in _alternated(modes, opts.rep):
            r = _batch_once(items, root / mode, mode, opts, ctx)
            timed = {} if r["gpu_ms"] is None else {
                "gpu_ms": {"encode": r["gpu_ms"]}, "gpu_busy": r["gpu_ms"] / 1e3 / r["wall"],
                "submissions": r["subs"], "textures_per_submission": r["per"]}
            if r["busy"] is not None:
                timed["workers_busy"] = r["busy"]
            if r["smi_busy"] is not None:
                timed["gpu_busy_smi"] = r["smi_busy"]
            rows.append(row(f"{count} textures, {mode}", "iblkit", r["wall"],
                            textures_per_s=count / r["wall"], cpu_s=r["cpu"],
                            peak_rss_mb=_peak_rss(mode),
                            cpu_s_by_thread=r["cpu_by_thread"], **timed))
            outs[mode] = _digests(root / mode)
    _same_bytes(outs)
    same_each_repetition(opts, "gpu-batch", outs[modes[0]])
    return {"rows": rows, "info": {"adapter": ctx.info.label, "sizes": opts.param("sizes"),
                                   "preset": opts.param("preset")}}


def _same_bytes(outs: dict[str, dict[str, str]]) -> None:
    """Every mode wrote the same files with the same bytes, or the repetition fails."""
    (first, ref), *rest = outs.items()
    for mode, got in rest:
        if got != ref:
            raise RuntimeError(f"{first} and {mode} wrote different bytes")


# --- batch-textures -------------------------------------------------------------------------

BATCH_TEXTURE_PARAMS = (
    Param("count", "24", "textures", smoke="4"),
    Param("size", "256", "texture side (px)", smoke="16"),
    Param("preset", "fast", "BC7 effort: fast, default or best"),
    Param("jobs", "", "textures at once (empty: as iblkit)"),
    Param("modes", "shared,alone,processes", "modes to run"),
)


def _library(folder: Path, count: int, size: int) -> Path:
    tests = str(ROOT / "tests")
    if tests not in sys.path:
        sys.path.insert(0, tests)
    from batch_data import make_library

    return make_library(folder, 0, count, size)


def _batch_textures_once(lib: Path, out: Path, mode: str, opts: Options) -> dict[str, Any]:
    from iblkit.batch import run_batch
    from iblkit.codecs.gpu_batch import GpuBatcher, Submission

    seen: list[Submission] = []
    kw: dict[str, Any] = {"texture_options": {"encoder": "gpu", "preset": opts.param("preset")},
                          "use_cache": False, "jobs": int(opts.param("jobs") or 0) or None}
    threads: dict[str, float] = {}
    cpu: dict[str, float] = {}
    smi: dict[str, float | None] = {}
    t0 = time.perf_counter()
    with _cpu_by_thread(threads), _workers_cpu(cpu), _smi_busy(smi):
        if mode == "shared":
            with GpuBatcher(on_submit=seen.append, timed=True) as batcher:
                report = run_batch(lib, out, gpu_batch=batcher, processes=False, **kw)
        else:
            report = run_batch(lib, out, gpu_batch=False, processes=mode == "processes", **kw)
    wall = time.perf_counter() - t0
    if report.failed:
        raise RuntimeError(f"{mode}: {report.failed[0]['error']}")
    gpu = sum(r["adapter"] != "cpu" for r in report.records)
    gpu_ms = sum(s.gpu_ms or 0.0 for s in seen) if seen and seen[0].gpu_ms is not None else None
    busy = (_busy([r["seconds"] for r in report.records], wall, kw["jobs"])
            if mode == "processes" else None)
    return {"wall": wall, "cpu": cpu["cpu"], "busy": busy,
            "subs": len(seen) if mode == "shared" else gpu, "gpu_textures": gpu,
            "gpu_ms": gpu_ms, "cpu_by_thread": threads, "smi_busy": smi["smi_busy"]}


def run_batch_textures(opts: Options) -> dict[str, Any]:
    import logging

    from iblkit.gpu import get_context

    logging.getLogger("iblkit").setLevel(logging.ERROR)  # the sources' per-file notes
    adapter = get_context().info.label
    count, size = int(opts.param("count")), int(opts.param("size"))
    rows, outs = [], {}
    with tempfile.TemporaryDirectory(dir=opts.work) as tmp:
        root = Path(tmp)
        lib = _library(root / "lib", count, size)
        warm = _library(root / "warm", 4, 16)
        modes = _modes(opts, ("shared", "alone", "processes"))
        for mode in modes:  # warm-up: compile, worker start (every worker process: the lib)
            first = _batch_textures_once(lib if mode == "processes" else warm,
                                         root / f"warm-{mode}", mode, opts)
            if mode == "processes":  # what a fresh `iblkit batch` pays for its workers
                rows.append(row(f"{count} textures of {size}², processes, first call",
                                "iblkit", first["wall"],
                                textures_per_s=count / first["wall"], cpu_s=first["cpu"]))
        for mode in _alternated(modes, opts.rep):
            r = _batch_textures_once(lib, root / mode, mode, opts)
            figures: dict[str, Any] = {"textures_per_s": count / r["wall"], "cpu_s": r["cpu"],
                                       "gpu_textures": r["gpu_textures"],
                                       "submissions": r["subs"],
                                       "peak_rss_mb": _peak_rss(mode),
                                       "cpu_s_by_thread": r["cpu_by_thread"]}
            if r["gpu_ms"] is not None:  # alone: one submission per texture, not timed
                figures["gpu_busy"] = r["gpu_ms"] / 1e3 / r["wall"]
            if r["busy"] is not None:  # processes: each worker's GPU is its own, not timed
                figures["workers_busy"] = r["busy"]
            if r["smi_busy"] is not None:  # (by nvidia-smi: every mode, the workers' too)
                figures["gpu_busy_smi"] = r["smi_busy"]
            rows.append(row(f"{count} textures of {size}², {mode}", "iblkit", r["wall"],
                            gpu_ms={"encode": r["gpu_ms"]} if r["gpu_ms"] is not None
                            else None, **figures))
            outs[mode] = _digests(root / mode / "textures")
    _same_bytes(outs)
    same_each_repetition(opts, "batch-textures", outs[modes[0]])
    return {"rows": rows, "info": {"adapter": adapter, "preset": opts.param("preset")}}


# --- bc7-gpu --------------------------------------------------------------------------------

BC7_PARAMS = (
    Param("sizes", "512,1024,2048,4096", "chain sizes (bench_bc7_gpu.py --sizes)",
          smoke="32,64", quick="512,1024"),
    Param("quality", "fast,default,best", "BC7 qualities (--quality)", smoke="fast"),
    Param("bc5", "yes", "also BC5 (bench_bc7_gpu.py --no-bc5: bc5=no)"),
    Param("bc5-normal", "no", "also BC5 on the shared normal map tiled to size² (its chain by "
          "iblkit's normal filter; `bc5n` rows): the search prunes less there than on the "
          "base colour's R and G", smoke="yes"),
    Param("grey", "no", "also BC7 on the shared roughness map tiled to size² (R = G = B, as "
          "roughness, metallic and occlusion maps are; `on the grey map` rows)", smoke="yes"),
    Param("threads", "", "also this tree's BC7 (and BC5) with these threads a workgroup "
          "(--threads)"),
    Param("runs", "3", "timed encodes per chain after a warm one (median)", smoke="1"),
    Param("passes", "auto", "each timed encode records every dispatch this many times in "
          "its submission (auto: enough for about 50 ms of GPU work, 1 for long chains); the "
          "figure is the median repeat after the first quarter (a GPU keeps its clock up only "
          "under continuous work: an H100 measured BC5 at 5.9 ms between idle gaps and 4.3 ms "
          "sustained)", smoke="2"),
    Param("stages", "no", "also this tree's BC7 search cut after each stage (stages=yes): "
          "modes 6/5/4 alone, + partition ranking, + estimates; the rest is the finalists"),
)
#: The search cut after a stage (bc7-gpu stages=yes): settings that leave the later stages
#: nothing to do. "early": no partitioned candidates (modes 6, 5, 4 alone); "rank": the
#: partitions ranked, every estimate stopped at once (slack 0); "estimates": no finalists.
BC7_STAGES = ("early", "rank", "estimates")

#: The child: only the API both trees have (encode_*_levels with a PassTimer).
_BC7_CHILD = r"""
import hashlib, json, resource, shutil, statistics, subprocess, sys, time
sys.path.insert(0, sys.argv[2])
from benchmarks.workloads.gpu_textures import chain, grey_chain, normal_chain
from iblkit.codecs.bc5_gpu import encode_bc5_levels
from iblkit.codecs.bc7_gpu import encode_bc7_levels
from iblkit.gpu import PassTimer, get_context

ctx = get_context()
job = json.loads(sys.argv[1])
WARM_S = 0.5  # seconds of warm encodes before each timed case
PRIME_S = 1.5  # seconds of `default` encodes of the largest chain before the first case


def sm_clock():  # the GPU's SM clock in MHz now (NVIDIA: nvidia-smi), else None
    if shutil.which("nvidia-smi") is None:
        return None
    out = subprocess.run(["nvidia-smi", "--query-gpu=clocks.sm", "--format=csv,noheader,nounits"],
                         capture_output=True, text=True).stdout.split()
    return float(out[0]) if out and out[0].replace(".", "").isdigit() else None


class Counting:
    def __init__(self, queue):
        self.queue, self.submissions = queue, 0

    def submit(self, buffers):
        self.submissions += 1
        return self.queue.submit(buffers)

    def __getattr__(self, name):
        return getattr(self.queue, name)


def run(kind, levels, timer=None):
    # (the normal map's and the grey map's chains: the same kernels)
    kind = kind.replace("bc5n", "bc5").removesuffix("/grey")
    if kind == "bc5":
        return encode_bc5_levels(ctx, levels, timer=timer)
    if kind.startswith("bc5@"):  # bc5@threads per workgroup (this tree's kernel only)
        from iblkit.codecs.bc5_gpu import record_bc5
        from iblkit.codecs.gpu_levels import submit_recorded

        enc = ctx.device.create_command_encoder()
        rec = record_bc5(ctx, enc, levels, timer=timer, threads=int(kind[4:]))
        return submit_recorded(ctx, enc, [rec], timer).wait()[0]
    if "~" in kind:  # quality~stage: the search cut after a stage (this tree's kernel only)
        from iblkit.codecs import bc7_gpu

        q, stage = kind.split("~")
        saved = bc7_gpu.GPU_QUALITY[q]
        cut = {"early": {"parts": {m: 0 for m in saved["parts"]}}, "rank": {"slack": 0.0},
               "estimates": {"finalists": 0}}[stage]
        bc7_gpu.GPU_QUALITY[q] = {**saved, **cut}
        try:
            return encode_bc7_levels(ctx, levels, quality=q, timer=timer)
        finally:
            bc7_gpu.GPU_QUALITY[q] = saved
    if "@" in kind:  # quality@threads per block (this tree's kernel only)
        from iblkit.codecs.bc7_gpu import encode_bc7_detailed

        q, threads = kind.split("@")
        return encode_bc7_detailed(ctx, levels, quality=q, timer=timer, threads=int(threads))[0]
    return encode_bc7_levels(ctx, levels, quality=kind, timer=timer)


import iblkit.codecs.bc5_gpu as bc5_module
import iblkit.codecs.bc7_gpu as bc7_module

ONE_PASS = {m: m.record_pass for m in (bc5_module, bc7_module)}
SUSTAINED_MS = 50.0  # passes=auto: GPU work a submission should hold
TIMED = 2048  # passes a PassTimer holds (queries: twice that, the most a set holds)


def repeating(real_pass, repeats):
    # every dispatch recorded `repeats` times (the same bindings: the same bytes), each repeat
    # timed under its own name
    def record(enc, pipeline, group, workgroups, *, timer=None, name="", **kw):
        for i in range(repeats):
            real_pass(enc, pipeline, group, workgroups, timer=timer, name=f"{name}#{i}", **kw)
    return record


def repeats_for(kind, levels):
    # job["passes"], or ("auto") as many as make a submission about SUSTAINED_MS of GPU work
    # (a short dispatch between idle gaps runs at a lower clock), at most what the timer holds
    if job["passes"] != "auto":
        return int(job["passes"])
    _, _, gpu, passes, _ = timed(kind, levels, 1)
    if not gpu:
        return 1
    return max(1, min(64, TIMED // max(passes, 1), int(SUSTAINED_MS // gpu)))


def timed(kind, levels, repeats):
    timer = PassTimer(ctx, capacity=TIMED)
    real = ctx.queue
    ctx.queue = Counting(real)
    if repeats > 1:
        for m, one in ONE_PASS.items():
            m.record_pass = repeating(one, repeats)
    t0 = time.perf_counter()
    try:
        blocks = run(kind, levels, timer)
    finally:
        for m, one in ONE_PASS.items():
            m.record_pass = one
    wall = (time.perf_counter() - t0) * 1e3
    submissions = ctx.queue.submissions
    ctx.queue = real
    names = getattr(timer, "names", None) or timer._names
    gpu = None
    if timer.gpu_timed:
        by_repeat = {}  # repeat -> the chain's passes summed
        for name, ms in timer.results().items():
            i = int(name.rsplit("#", 1)[1]) if repeats > 1 else 0
            by_repeat[i] = by_repeat.get(i, 0.0) + ms
        gpu = statistics.median(v for i, v in by_repeat.items() if i >= repeats // 4)
    return blocks, wall, gpu, len(names) // repeats, submissions


# An H100's SM clock stays at 0.5-1.1 GHz under light, intermittent load (4096² `fast`:
# 54 ms at 1125 MHz, 31.5 ms at 1980) and drops while the host builds a chain: every chain is
# built first, the GPU primed with `default` encodes of the largest, and each case reports
# the clock after its timed encodes (sm_mhz).
chains = {size: chain(size) for size in job["sizes"]}
normals = {size: normal_chain(size) for size in job["sizes"]
           if any(k.startswith("bc5n") for k in job["kinds"])}
greys = {size: grey_chain(size) for size in job["sizes"]
         if any(k.endswith("/grey") for k in job["kinds"])}
prime_until = time.perf_counter() + PRIME_S
while time.perf_counter() < prime_until:
    encode_bc7_levels(ctx, chains[max(chains)], quality="default")
for size, colour in chains.items():
    for kind in job["kinds"]:
        levels = (normals[size] if kind.startswith("bc5n")
                  else greys[size] if kind.endswith("/grey") else colour)
        texels = sum(lv.shape[0] * lv.shape[1] for lv in levels)
        # compile, allocate and bring the GPU's clocks up: one cold encode measured 2-6x the
        # steady figure on an H100, and after a single warm one 4096² `fast` (30 ms) still
        # varied 30-80 ms between repetitions; so warm encodes for WARM_S at least, then the
        # median of job["runs"] encodes back to back
        warm_until = time.perf_counter() + WARM_S
        run(kind, levels)
        while time.perf_counter() < warm_until:
            run(kind, levels)
        repeats = repeats_for(kind, levels)
        runs = [timed(kind, levels, repeats) for _ in range(job["runs"])]
        blocks, _, _, passes, submissions = runs[0]
        if any(r[0] != blocks for r in runs):
            raise SystemExit(f"{size} {kind}: the encodes of one chain differ")
        wall = statistics.median(r[1] for r in runs)
        gpu = statistics.median(r[2] for r in runs) if runs[0][2] is not None else None
        digest = hashlib.sha256(b"".join(blocks)).hexdigest()
        print(json.dumps({"size": size, "kind": kind, "texels": texels, "levels": len(levels),
                          "wall_ms": wall, "gpu_ms": gpu, "passes": passes, "repeats": repeats,
                          "submissions": submissions, "hash": digest,
                          "gpu_ms_min": min(r[2] for r in runs) if gpu is not None else None,
                          "sm_mhz": sm_clock(),
                          "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}),
              flush=True)
"""


def _tiled(name: str, size: int) -> np.ndarray:
    """The shared PBR map ``name`` (RGB; a grey map's one channel as R = G = B) tiled to
    size², as floats in [0, 1]."""
    import imagecodecs

    pbr = require(data_dir() / "pbr" / "ceramic_small_diamond")
    px = imagecodecs.imread(pbr / f"ceramic_small_diamond_{name}.png")
    px = np.stack([px] * 3, axis=-1) if px.ndim == 2 else px[..., :3]
    reps = -(-size // px.shape[0])
    return np.tile(px, (reps, reps, 1))[:size, :size].astype(np.float32) / np.iinfo(px.dtype).max


def _opaque_u8(rgb: list[np.ndarray]) -> list[np.ndarray]:
    """Levels of [0, 1] RGB as uint8 RGBA with alpha 255."""
    from iblkit.texture import mips

    return [np.concatenate([mips.quantize_u8(v), np.full((*v.shape[:2], 1), 255, np.uint8)],
                           axis=2) for v in rgb]


def chain(size: int) -> list[np.ndarray]:
    """The benchmark's mip chain: the shared base colour tiled to size², as uint8 RGBA."""
    from iblkit.texture import mips

    linear = mips.srgb_to_linear(_tiled("basecolor", size))
    return _opaque_u8([mips.linear_to_srgb(rgb) for rgb, _ in mips.color_chain(linear, None)])


def grey_chain(size: int) -> list[np.ndarray]:
    """The shared roughness map tiled to size² (grey: R = G = B), its linear chain, as uint8
    RGBA."""
    from iblkit.texture import mips

    return _opaque_u8([rgb for rgb, _ in mips.color_chain(_tiled("roughness", size), None)])


def normal_chain(size: int) -> list[np.ndarray]:
    """The shared normal map tiled to size², its chain by iblkit's normal filter (unit vectors
    renormalised at every level), X and Y as R and G of uint8 RGBA."""
    from iblkit.texture import mips

    vectors = mips.decode_normals(_tiled("normal", size), has_z=True, flip_y=False)
    return _opaque_u8([v * 0.5 + 0.5 for v in mips.normal_chain(vectors)])


def _u8_psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255**2 / mse)


def _bc7_checks(size: int, qualities: tuple[str, ...]) -> dict[str, Any]:
    """Same bytes for 16 and the default threads per block; PSNR beside ispc slow's."""
    import imagecodecs

    from iblkit.codecs.bc7 import IspcBc7Encoder
    from iblkit.codecs.bc7_gpu import encode_bc7_detailed, encode_bc7_levels
    from iblkit.gpu import get_context

    ctx = get_context()
    base = chain(min(512, size))[0]
    n = min(256, base.shape[0])
    crop = np.ascontiguousarray(base[:n, :n])
    same = encode_bc7_detailed(ctx, [crop], threads=16)[0] == encode_bc7_detailed(ctx, [crop])[0]
    if not same:
        raise RuntimeError("BC7 with 16 threads per block wrote other bytes than the default")
    slow = imagecodecs.bcn_decode(IspcBc7Encoder("slow").encode(base), 7, shape=base.shape)
    out: dict[str, Any] = {"adapter": ctx.info.label, "timestamps": ctx.has("timestamp-query"),
                           "crop": base.shape[0],
                           "psnr_ispc_slow": _u8_psnr(base[..., :3], slow[..., :3])}
    for q in qualities:
        dec = imagecodecs.bcn_decode(encode_bc7_levels(ctx, [base], quality=q)[0], 7,
                                     shape=base.shape)
        out[f"psnr_gpu_{q}"] = _u8_psnr(base[..., :3], dec[..., :3])
    return out


def run_bc7_gpu(opts: Options) -> dict[str, Any]:
    sizes, qualities = opts.ints("sizes"), opts.words("quality")
    kinds = qualities + (["bc5"] if opts.flag("bc5") else []) + (
        ["bc5n"] if opts.flag("bc5-normal") else []) + (
        [f"{q}/grey" for q in qualities] if opts.flag("grey") else [])
    threads = opts.ints("threads")
    passes = opts.param("passes")
    if passes != "auto" and not (passes.isdigit() and int(passes) >= 1):
        raise ValueError(f"passes={passes}: auto or a whole number from 1")
    trees = [("this", ROOT / "src")]
    if opts.base is not None:
        if not (Path(opts.base) / "iblkit").is_dir():
            raise RuntimeError(f"--base {opts.base}: no iblkit package in it (give a src folder)")
        trees.append(("base", Path(opts.base)))
    # --smoke: the PSNR of the selected qualities only (best's first compile is slow here)
    info = _bc7_checks(max(sizes), tuple(qualities) if opts.smoke else (
        "fast", "default", "best")) if opts.rep == 0 else {}
    rows, digests = [], {}
    for name, src in trees if opts.rep % 2 == 0 else trees[::-1]:
        extra = [f"{q}@{t}" for q in kinds for t in threads] if name == "this" else []
        if name == "this" and opts.flag("stages"):
            extra += [f"{q}~{st}" for q in qualities for st in BC7_STAGES]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            p for p in (str(src), os.environ.get("PYTHONPATH")) if p))
        job = json.dumps({"sizes": sizes, "kinds": kinds + extra, "runs": int(opts.param("runs")),
                          "passes": passes})
        done = subprocess.run([sys.executable, "-c", _BC7_CHILD, job, str(ROOT)], env=env,
                              capture_output=True, text=True, timeout=3600)
        if done.returncode != 0:
            raise RuntimeError(f"the encoding child of {name} failed: "
                               f"{(done.stderr.strip().splitlines() or ['no output'])[-1]}")
        for line in done.stdout.splitlines():
            if not line.startswith("{"):
                continue
            r = json.loads(line)
            gpu = r["gpu_ms"] if r["gpu_ms"] is not None else r["wall_ms"]
            kind = r["kind"].replace("bc5n", "bc5 normal map").replace(
                "/grey", " on the grey map").replace(
                "@", ", threads ").replace("~", ", up to ")
            enc = kind if kind.startswith("bc5") else f"bc7 {kind}"
            case = f"{r['size']}² + mips, {enc} ({name})"
            digests[case] = r["hash"]
            rows.append(row(case, "iblkit", r["wall_ms"] / 1e3,
                            gpu_ms={"encode": r["gpu_ms"]} if r["gpu_ms"] is not None else None,
                            gpu_ms_min=r["gpu_ms_min"],
                            mtexel=r["texels"] / 1e6, gtexel_per_s=r["texels"] / gpu / 1e6,
                            gpu_busy=gpu * r["repeats"] / r["wall_ms"], passes=r["passes"],
                            **({"repeats": r["repeats"]} if r["repeats"] > 1 else {}),
                            submissions=r["submissions"], child_peak_rss_mb=r["rss_mb"],
                            sha256=r["hash"][:16],  # same bytes across trees and drivers
                            **({"sm_mhz": r["sm_mhz"]} if r.get("sm_mhz") else {})))
    same_each_repetition(opts, "bc7-gpu", digests)  # "same bytes each run"
    return {"rows": rows, "info": info}
