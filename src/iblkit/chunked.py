"""One shared host thread pool and chunked loops for numpy work that is split-independent.

numpy releases the GIL inside elementwise ops, gathers/scatters, ``searchsorted`` and
``nonzero``, so chunks of such work run truly in parallel on threads. Callers only hand in
work whose result bytes do not depend on where the chunks are cut (no float reductions whose
rounding follows the split); the split then only changes speed and temporary memory.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from typing import TypeVar

T = TypeVar("T")

#: Most threads used: a cap until a host with more cores than 16 shows they still help.
MAX_THREADS = 16


def _usable_cpus() -> int:
    # the CPUs this process may run on (a container or taskset can allow fewer than exist)
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):  # not on Linux
        return os.cpu_count() or 1


#: Threads the loops use (tests and benchmarks set it; the pool follows it).
threads = max(1, min(MAX_THREADS, _usable_cpus()))
#: Chunks per thread: a few, so a slow (shared) core does not hold the whole pass back.
CHUNKS_PER_THREAD = 4

_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()


def _shared_pool(size: int) -> ThreadPoolExecutor:
    # Created lazily and shared by every caller in the process. ThreadPoolExecutor cannot be
    # resized, so a new ``threads`` value (tests, benchmarks) replaces it; the old pool
    # finishes what it was given.
    global _pool, _pool_size
    with _pool_lock:
        if _pool is None or _pool_size != size:
            old, _pool, _pool_size = _pool, ThreadPoolExecutor(size, "iblkit-host"), size
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def _forget_pool() -> None:
    # a forked child has the pool object but none of its threads (work sent there would
    # wait forever): the child starts a pool of its own
    global _pool, _pool_size, _pool_lock
    _pool, _pool_size, _pool_lock = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def spans(n: int, grain: int) -> list[tuple[int, int]]:
    """Cut ``range(n)`` into contiguous (start, stop) spans, in order.

    Every span but the last has at least ``grain`` items; at most ``CHUNKS_PER_THREAD ×
    threads`` spans, and one when n < 2 × grain.
    """
    if n <= 0:
        return []
    pieces = max(1, min(n // max(1, grain), CHUNKS_PER_THREAD * threads))
    step = -(-n // pieces)
    return [(a, min(n, a + step)) for a in range(0, n, step)]


def run(fn: Callable[[int, int], T], parts: list[tuple[int, int]]) -> list[T]:
    """``[fn(a, b) for a, b in parts]``, on the shared pool when there is more than one part.

    A part's exception is re-raised here, after every part has finished.
    """
    if threads <= 1 or len(parts) <= 1:
        return [fn(a, b) for a, b in parts]
    pool = _shared_pool(threads)
    futures = [pool.submit(fn, a, b) for a, b in parts]
    wait(futures)  # no part still writes into the caller's arrays when one has failed
    return [f.result() for f in futures]


def for_spans(fn: Callable[[int, int], T], n: int, grain: int) -> list[T]:
    """``run(fn, spans(n, grain))``."""
    return run(fn, spans(n, grain))
