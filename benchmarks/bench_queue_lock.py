"""Whether one thread's wait for the GPU stalls another thread's upload and submission.

    python benchmarks/bench_queue_lock.py [--runs 3] [--seconds 0.5]

On one wgpu device: a compute job of about ``--seconds`` of GPU time is submitted and a
second thread waits for it (a buffer map, as every iblkit read-back and wait does); meanwhile
this thread times a 512 KB ``queue.write_texture`` and an empty ``queue.submit``. Each is also
timed alone. If the wait holds the device's lock (wgpu-native's blocking poll), the calls take
about as long as the job: then two bakes on one device cannot overlap an upload with the
other's GPU work, which bounds what bakes in flight can gain (docs/benchmarks.md, issue 32).
Prints medians in ms; exit 0 either way (it is a measurement), 1 on an error.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time

_KERNEL = """
struct P { iters: u32 }
@group(0) @binding(0) var<storage, read_write> out: array<f32>;
@group(0) @binding(1) var<uniform> p: P;
@compute @workgroup_size(64) fn main(@builtin(global_invocation_id) id: vec3<u32>) {
  var x = f32(id.x);
  for (var i = 0u; i < p.iters; i++) { x = sin(x) * 1.0001 + 0.5; }
  out[id.x] = x;
}"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=0.5, help="GPU time of the job to aim at")
    args = ap.parse_args()
    import numpy as np
    import wgpu

    from iblkit.gpu import get_context
    from iblkit.gpu.resources import wait_idle
    from iblkit.gpu.textures import create_2d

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

    iters = 64  # grown until the job takes about --seconds
    while True:
        ms = timed(lambda n=iters: (job(n), wait_idle(ctx)))
        if ms >= 1e3 * args.seconds or iters >= 1 << 24:
            break
        iters *= 2 if ms < 250 * args.seconds else 1.3
        iters = int(iters)
    got: dict[str, list[float]] = {k: [] for k in ("job", "write alone", "submit alone",
                                                   "write during a wait", "submit during a wait")}
    for _ in range(args.runs):
        got["job"].append(timed(lambda: (job(iters), wait_idle(ctx))))
        got["write alone"].append(timed(write))
        got["submit alone"].append(timed(submit))
        for name, fn in (("write during a wait", write), ("submit during a wait", submit)):
            job(iters)
            waiter = threading.Thread(target=wait_idle, args=(ctx,))
            waiter.start()
            time.sleep(min(0.05, args.seconds / 10))  # the waiter is in its map's poll by now
            got[name].append(timed(fn))
            waiter.join()
    print(f"adapter: {ctx.info.label}; job: {iters} iterations × {groups * 64} invocations")
    print("| call | runs | median ms | (min–max) |")
    print("|---|---|---|---|")
    for name, v in got.items():
        print(f"| {name} | {len(v)} | {statistics.median(v):.2f} | ({min(v):.2f}–{max(v):.2f}) |")
    stalled = statistics.median(got["write during a wait"]) > 0.5 * statistics.median(got["job"])
    print("verdict: a wait " + ("STALLS" if stalled else "does not stall")
          + " other threads' uploads on this device")
    return 0


if __name__ == "__main__":
    sys.exit(main())
