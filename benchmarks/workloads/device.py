"""Opening the GPU and sharing its queue (issue 32's host levers).

``device-open`` (was bench_device_open.py; ``--runs N`` -> ``--repeat N``, ``--time-limit S``
-> ``--budget S`` with ``--timeout`` per repetition): what opening the GPU costs, per step and
per optional feature. Each measure runs in its own fresh process (the instance, adapters and
device are per process), the measures alternating repetition by repetition:

- ``request``: wgpu's ``request_adapter`` ("high-performance"), which ``get_context`` takes
  when the answer is a GPU, against ``enumerate``: every adapter's Python object (what it did
  before, and still does for an adapter name or a CPU answer). Both include the instance's
  creation; the backend import is before the clock.
- ``device: <feature>``: ``request_device`` with that one optional feature (``none``: without
  any, ``iblkit``: the set iblkit asks for, ``+shader-f16``: that set and the unused
  ``shader-f16``), the limits raised as iblkit raises them.

``measures=`` picks some of them (``--smoke``: request, enumerate, none).

``queue-lock`` (was bench_queue_lock.py; ``--runs`` -> ``runs=``, ``--seconds`` ->
``seconds=``): whether one thread's wait for the GPU stalls another thread's upload and
submission. On one wgpu device: a compute job of about ``seconds`` of GPU time is submitted
and a second thread waits for it (a buffer map, as every iblkit read-back and wait does);
meanwhile this thread times a 512 KB ``queue.write_texture`` and an empty ``queue.submit``.
Each is also timed alone. The job's size is calibrated once per process, then ``runs``
rounds on that device (each harness repetition a fresh process doing its own). If the wait
holds the device's lock (wgpu-native's blocking poll), the calls take about as long as the
job: then two bakes on one device cannot overlap an upload with the other's GPU work, which
bounds what bakes in flight can gain (docs/benchmarks.md, issue 32). The verdict is in the
result's info; a stall is a finding, not a failure.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

from benchmarks.api import Options, Param, row

# --- device-open ------------------------------------------------------------------------------

_OPEN_CHILD = r"""
import json, sys, time
from iblkit.gpu import device
mode = sys.argv[1]
gpu = device._wgpu(None, False, {})
t0 = time.perf_counter()
if mode == "request":
    gpu.request_adapter_sync(power_preference="high-performance")
    print(json.dumps({"ms": (time.perf_counter() - t0) * 1e3})); sys.exit()
adapters = gpu.enumerate_adapters_sync()
ms = (time.perf_counter() - t0) * 1e3
if mode == "enumerate":
    print(json.dumps({"ms": ms, "adapters": len(adapters)})); sys.exit()
a = device._pick(adapters, None)
have = set(a.features)
wanted = {"none": [], "iblkit": list(device.OPTIONAL_FEATURES),
          "+shader-f16": [*device.OPTIONAL_FEATURES, "shader-f16"]}.get(mode, [mode])
feats = sorted(f for f in wanted if f in have)
limits = dict(a.limits)
req = {k: limits[k] for k in device._RAISED_LIMITS if k in limits}
t1 = time.perf_counter()
a.request_device_sync(required_features=feats, required_limits=req)
print(json.dumps({"ms": (time.perf_counter() - t1) * 1e3, "features": feats,
                  "adapter": device._info_of(a).label}))
"""
FEATURES = ("texture-compression-bc", "timestamp-query", "shader-f16", "float32-filterable",
            "texture-format16bit-norm")
MEASURES = ("request", "enumerate", "none", "iblkit", "+shader-f16", *FEATURES)
#: one measure's process (import, instance, adapter, device): far more is a hang
MEASURE_TIMEOUT_S = 120.0

OPEN_PARAMS = (
    Param("measures", ",".join(MEASURES), "which measures, in this order (request, enumerate, "
          "none, iblkit, +shader-f16 or one feature)", smoke="request,enumerate,none"),
)


def run_device_open(opts: Options) -> dict[str, Any]:
    modes = opts.words("measures")
    unknown = [m for m in modes if m not in MEASURES]
    if unknown:
        raise ValueError(f"measures={','.join(unknown)}: not one of {', '.join(MEASURES)}")
    rows, info = [], {}
    for mode in modes:
        try:
            done = subprocess.run([sys.executable, "-c", _OPEN_CHILD, mode], capture_output=True,
                                  text=True, timeout=MEASURE_TIMEOUT_S, check=False)
        except subprocess.TimeoutExpired as exc:
            raise RuntimeError(f"{mode}: timed out after {MEASURE_TIMEOUT_S:g} s") from exc
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"{mode}: failed (exit {done.returncode}): {last}")
        rec = json.loads(done.stdout.strip().splitlines()[-1])
        if "adapter" in rec:
            info["adapter"] = rec["adapter"]
        if mode == "enumerate":
            info["adapters listed"] = rec["adapters"]
        label = mode if mode in ("request", "enumerate") else f"device: {mode}"
        figures: dict[str, Any] = {}  # the features asked for, as the script's table
        if mode in FEATURES:
            figures["features"] = mode
        elif rec.get("features") is not None:
            figures["features"] = ",".join(rec["features"]) or "-"
        rows.append(row(label, "wgpu", rec["ms"] / 1e3, ms=rec["ms"], **figures))
    return {"rows": rows, "info": info}


# --- queue-lock -------------------------------------------------------------------------------

_KERNEL = """
struct P { iters: u32 }
@group(0) @binding(0) var<storage, read_write> out: array<f32>;
@group(0) @binding(1) var<uniform> p: P;
@compute @workgroup_size(64) fn main(@builtin(global_invocation_id) id: vec3<u32>) {
  var x = f32(id.x);
  for (var i = 0u; i < p.iters; i++) { x = sin(x) * 1.0001 + 0.5; }
  out[id.x] = x;
}"""

LOCK_PARAMS = (
    Param("runs", "3", "rounds on the one device after the job's calibration", smoke="1"),
    Param("seconds", "0.5", "GPU time of the job to aim at", smoke="0.05"),
)
LOCK_CALLS = ("job", "write alone", "submit alone", "write during a wait",
              "submit during a wait")


def run_queue_lock(opts: Options) -> dict[str, Any]:
    import numpy as np
    import wgpu

    from iblkit.gpu import get_context
    from iblkit.gpu.resources import wait_idle
    from iblkit.gpu.textures import create_2d

    runs, seconds = int(opts.param("runs")), opts.number("seconds")
    ctx = get_context()
    dev, queue = ctx.device, ctx.queue
    pipe = dev.create_compute_pipeline(layout="auto", compute={
        "module": dev.create_shader_module(code=_KERNEL), "entry_point": "main"})
    groups = 4096
    out = dev.create_buffer(size=4 * 64 * groups, usage=wgpu.BufferUsage.STORAGE)
    params = dev.create_buffer(size=16, usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
    group = dev.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": {"buffer": out}},
        {"binding": 1, "resource": {"buffer": params}}])
    tex = create_2d(ctx, 256, 256, "rgba16float",
                    usage=wgpu.TextureUsage.COPY_DST | wgpu.TextureUsage.TEXTURE_BINDING)
    data = np.zeros((256, 256, 4), np.float16)

    def job(iters: int) -> None:
        queue.write_buffer(params, 0, np.array([iters, 0, 0, 0], np.uint32))
        enc = dev.create_command_encoder()
        cp = enc.begin_compute_pass()
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, group)
        cp.dispatch_workgroups(groups)
        cp.end()
        queue.submit([enc.finish()])

    def timed(fn) -> float:
        t0 = time.perf_counter()
        fn()
        return (time.perf_counter() - t0) * 1e3

    def write() -> None:
        queue.write_texture({"texture": tex}, data, {"bytes_per_row": 256 * 8,
                                                     "rows_per_image": 256}, (256, 256, 1))

    def submit() -> None:
        queue.submit([dev.create_command_encoder().finish()])

    iters = 64  # grown until the job takes about ``seconds``
    while True:
        ms = timed(lambda n=iters: (job(n), wait_idle(ctx)))
        if ms >= 1e3 * seconds or iters >= 1 << 24:
            break
        iters *= 2 if ms < 250 * seconds else 1.3
        iters = int(iters)
    got: dict[str, list[float]] = {k: [] for k in LOCK_CALLS}
    for _ in range(runs):
        got["job"].append(timed(lambda: (job(iters), wait_idle(ctx))))
        got["write alone"].append(timed(write))
        got["submit alone"].append(timed(submit))
        for name, fn in (("write during a wait", write), ("submit during a wait", submit)):
            job(iters)
            waiter = threading.Thread(target=wait_idle, args=(ctx,))
            waiter.start()
            time.sleep(min(0.05, seconds / 10))  # the waiter is in its map's poll by now
            got[name].append(timed(fn))
            waiter.join()
    stalled = statistics.median(got["write during a wait"]) > 0.5 * statistics.median(got["job"])
    verdict = ("a wait " + ("STALLS" if stalled else "does not stall")
               + " other threads' uploads on this device")
    print(f"adapter: {ctx.info.label}; job: {iters} iterations × {groups * 64} invocations; "
          f"verdict: {verdict}")
    return {"rows": [row(name, "wgpu", ms / 1e3, ms=ms) for name, v in got.items() for ms in v],
            "info": {"adapter": ctx.info.label, "iterations": iters,
                     "invocations": groups * 64, "stalls": stalled, "verdict": verdict}}
