"""The local executor: GPU bakes one at a time on this process's device, textures on a
thread pool (the block encoders release the GIL), both at once."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from iblkit.batch.work import Task, run_task

#: Default parallel textures, as ``iblkit textures``: each large job holds a lot of memory.
MAX_DEFAULT_JOBS = 4


def run_local(tasks: Sequence[Task], done: Callable[[int, dict[str, Any]], None],
              jobs: int | None = None) -> None:
    """Run every task; ``done(index, record)`` is called as each finishes (from threads)."""
    env = [i for i, t in enumerate(tasks) if t.item.kind == "env"]
    tex = [i for i, t in enumerate(tasks) if t.item.kind != "env"]

    def finish(i: int) -> None:
        done(i, run_task(tasks[i])["record"])

    def bakes() -> None:
        for i in env:
            finish(i)

    gpu = threading.Thread(target=bakes, name="iblkit-batch-gpu")
    gpu.start()
    try:
        workers = max(1, min(jobs or min(MAX_DEFAULT_JOBS, os.cpu_count() or 1), len(tex) or 1))
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="iblkit-batch") as pool:
            for f in [pool.submit(finish, i) for i in tex]:
                f.result()
    finally:
        gpu.join()
