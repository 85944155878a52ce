"""The local executor: bakes on this process's one GPU context, :data:`BAKES_IN_FLIGHT` at
a time (while one waits for the GPU, the other loads its map or writes its products), the maps
they hold within the texel budget of one :class:`~iblkit.ibl.bake_gates.BakeGates`; textures
on a thread pool (the block encoders release the GIL), both at once. On the GPU block
encoders the textures share submissions through one
:class:`~iblkit.codecs.gpu_batch.GpuBatcher` (its texel budget bounds what is held for the
GPU), as in ``iblkit textures``."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any

from iblkit.batch.work import Task, run_task, textures_on_gpu
from iblkit.codecs.gpu_batch import GpuBatcher
from iblkit.texture.batch import default_jobs
from iblkit.texture.processes import plan_textures

#: Bakes at once on the GPU context. More do not help: with wgpu-native a thread's upload and
#: submission wait while another waits for the GPU (``iblkit.ibl.bake_gates``), so two already
#: overlap what can be overlapped (a load, read-backs' host side, encoding and writes).
BAKES_IN_FLIGHT = 2


def run_local(tasks: Sequence[Task], done: Callable[[int, dict[str, Any]], None],
              jobs: int | None = None, gpu_batch: GpuBatcher | bool = True,
              processes: bool | None = None) -> None:
    """Run every task; ``done(index, record)`` is called as each finishes (from threads).

    ``processes``, ``jobs`` and ``gpu_batch`` as in
    :func:`iblkit.texture.batch.process_textures`: the textures in worker processes (by
    default when they encode on a real GPU) or on threads, where ``gpu_batch`` ``True`` shares
    their GPU submissions (a new batcher, when their encoder resolves to the GPU), ``False``
    gives each its own, a :class:`GpuBatcher` is used as it is (left open)."""
    env = [i for i, t in enumerate(tasks) if t.item.kind == "env"]
    tex = [i for i, t in enumerate(tasks) if t.item.kind != "env"]

    def bakes() -> None:
        if not env:
            return
        from iblkit.ibl.bake_gates import BakeGates

        gates = BakeGates()
        with ThreadPoolExecutor(max_workers=min(BAKES_IN_FLIGHT, len(env)),
                                thread_name_prefix="iblkit-batch-bake") as pool:
            for f in [pool.submit(lambda i=i: done(i, run_task(tasks[i], gates=gates)["record"]))
                      for i in env]:
                f.result()

    gpu = threading.Thread(target=bakes, name="iblkit-batch-gpu")
    gpu.start()
    try:
        on_gpu = bool(tex) and textures_on_gpu(tasks[tex[0]].texture_options)
        plan = plan_textures({i: (tasks[i].item.path, tasks[i].item.role or "",
                                  tasks[i].texture_options.format) for i in tex}, processes,
                             "gpu" if on_gpu else "cpu", jobs,
                             isinstance(gpu_batch, GpuBatcher), default_jobs())
        with _texture_batcher([tasks[i] for i in tex],
                              not plan.in_processes and gpu_batch) as batcher:

            def finish(i: int) -> None:
                here = partial(run_task, tasks[i], batcher=batcher)
                done(i, plan.run(i, run_task, tasks[i], here=here)["record"])

            workers = max(1, min(plan.at_once, len(tex) or 1))
            with ThreadPoolExecutor(max_workers=workers,
                                    thread_name_prefix="iblkit-batch") as pool:
                for f in [pool.submit(finish, i) for i in plan.order()]:
                    f.result()
    finally:
        gpu.join()


@contextlib.contextmanager
def _texture_batcher(tasks: Sequence[Task], gpu_batch: GpuBatcher | bool
                     ) -> Iterator[GpuBatcher | None]:
    """The batcher the texture tasks share (every task of a batch has the same options)."""
    if isinstance(gpu_batch, GpuBatcher):
        yield gpu_batch
        return
    # the CPU encoders need no batcher
    if not tasks or not gpu_batch or not textures_on_gpu(tasks[0].texture_options):
        yield None
        return
    with GpuBatcher() as batcher:
        yield batcher
