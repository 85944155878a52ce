"""Textures in worker processes, for batches on a real GPU.

There the GPU encodes a 1024² chain in milliseconds and the host's share of a texture (load,
mip levels, quality figures, file: about 0.2 s of CPU) decides the rate; much of it holds the
GIL, so threads of one process stopped near 20 textures/s on a 16-core H100 host however many
ran, while the same textures spread over worker processes ran twice as fast
(docs/benchmarks.md, *textures in worker processes*). Each worker is a fresh interpreter
(:mod:`iblkit.codecs.workers`: nothing of the caller's ``__main__`` is imported) that opens
the GPU on its first texture and then takes one texture at a time, in the caller's working
folder, until the workers have had none for :data:`IDLE_S`; the calling threads keep the
order, the progress calls, the log notes and the memory bound (each reserves its texture's
modelled peak from ``io.memory.TEXTURES`` while its worker runs it). A worker that dies or
cannot start makes the texture run on the calling thread instead, as the CPU encoders'
strips do.
"""

from __future__ import annotations

import atexit
import logging
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from iblkit.codecs.workers import WorkerError, WorkerPool
from iblkit.errors import GpuError, IblkitError, UsageError
from iblkit.io import memory

log = logging.getLogger(__name__)
T = TypeVar("T")

#: Most worker processes by default: one per core up to this (each holds a GPU device).
MAX_PROCESSES = 16


def default_processes() -> int:
    """Textures in flight in worker processes when the caller does not say: one per core, at
    most :data:`MAX_PROCESSES`."""
    return min(MAX_PROCESSES, os.cpu_count() or 1)


#: Base-level texels of a batch from which the automatic choice starts workers: starting 16
#: took about 3.5 s (their interpreters, GPU devices and kernels; 48 textures of 1024² on a
#: 16-core H200 host, 2026-12-25), and each 1024² texture then took 26 ms less than on
#: threads (45.2 against 21.1 textures/s on the H100 host): even from about 130 such textures.
#: Workers still running from an earlier batch cost nothing to start: they are used for any.
MIN_TEXELS = 128 * 2**20


def use_processes(choice: bool | None, processor: str, texels: Sequence[int],
                  jobs: int | None, batcher: bool = False) -> bool:
    """Whether textures of ``texels`` base-level texels each go to worker processes:
    ``choice`` when given (True: whenever more than one runs at once), else (``None``,
    automatic) when their block encoders run on a GPU that is not a CPU driver (a CPU driver
    already uses every core for the encode), more than one runs at once, the caller gave no
    GPU batcher to share (``batcher``: it lives in this process, so its textures stay on
    threads here), and the batch is large enough to pay for the workers' start
    (:data:`MIN_TEXELS`) or they are running already."""
    if choice and batcher:
        raise UsageError("processes", "a GpuBatcher is shared by threads of this process; "
                         "give gpu_batch=True or False with processes")
    if len(texels) < 2 or jobs == 1 or batcher:
        return False
    if choice is not None:
        return choice
    if processor != "gpu":
        return False
    if _no_gpu_in_workers.is_set():
        return False
    if sum(texels) < MIN_TEXELS and not _running(jobs or default_processes()):
        return False
    from iblkit.texture.encoders import real_gpu

    return real_gpu()


#: Host time of a texture per base-level texel by role, relative to colour (1024² maps with
#: mips on a 16-core H100 host, 2026-12-25: normal maps 396-571 ms, colour 229-288, linear
#: data 250-289, masks 87-180): the order in which a batch's textures start.
HOST_COST = {"color": 1.0, "linear": 1.0, "normal": 1.75, "mask": 0.4}


@dataclass(frozen=True)
class TextureSize:
    """What a texture's header says: the bytes its pipeline peaks at (``io.memory``'s model),
    its base level's texels and its modelled host time (texels weighted by
    :data:`HOST_COST`); all 0 when the header cannot tell or the texture is over the limit
    (the texture itself then reports why)."""

    need: int
    texels: int
    cost: float = 0.0


def texture_size(path: str | os.PathLike[str], role: str, fmt: str) -> TextureSize:
    """:class:`TextureSize` of one texture, from one read of its header."""
    from iblkit.io.ldr import probe_ldr

    try:
        w, h = probe_ldr(path)
        need = memory.texture(Path(path), role, w, h, fmt)
        memory.check(path, need)
    except IblkitError:
        return TextureSize(0, 0)
    return TextureSize(need.bytes, w * h, w * h * HOST_COST.get(role, 1.0))


@dataclass(frozen=True)
class TexturePlan:
    """Where a batch's textures run and in which order: their :class:`TextureSize` by index,
    whether in worker processes, and how many at once."""

    sizes: dict[int, TextureSize]
    in_processes: bool
    at_once: int

    def order(self) -> list[int]:
        """The indices in the order they start: the longest modelled host time first (then
        the largest peak, then as given), so that a long one does not start last while the
        other workers run out of textures (48 mixed 1024² maps on 16 workers: about 16 % less
        time than by peak alone, in a list-scheduling model of the measured times)."""
        return sorted(self.sizes, key=lambda i: (-self.sizes[i].cost, -self.sizes[i].need))

    def run(self, i: int, fn: Callable[..., T], *args: object, here: Callable[[], T]) -> T:
        """Texture ``i``: ``fn(*args)`` in a worker process (:func:`run_in_worker`), or
        ``here()`` on this thread."""
        if self.in_processes:
            return run_in_worker(self.at_once, self.sizes[i].need, fn, *args, here=here)
        return here()


def plan_textures(textures: dict[int, tuple[str | os.PathLike[str], str, str]],
                  choice: bool | None, processor: str, jobs: int | None, batcher: bool,
                  threads: int) -> TexturePlan:
    """The :class:`TexturePlan` of ``textures`` (index: path, role, format), each header read
    once: in processes as :func:`use_processes` decides, ``jobs`` at once (default: one per
    core up to :data:`MAX_PROCESSES` in processes, else ``threads``)."""
    sizes = {i: texture_size(*t) for i, t in textures.items()}
    in_processes = use_processes(choice, processor, [z.texels for z in sizes.values()], jobs,
                                 batcher)
    return TexturePlan(sizes, in_processes,
                       jobs or (default_processes() if in_processes else threads))


#: Set once a worker could not open or use a GPU device: from then on this process' own runs
#: its textures (and the automatic choice stays on threads).
_no_gpu_in_workers = threading.Event()

#: Seconds without a texture after which the workers stop (their GPU devices with them); the
#: next texture starts new ones.
IDLE_S = 30.0

_lock = threading.Lock()
_pool: WorkerPool | None = None
_size = 0
_busy = 0  # textures in the workers' hands or waiting for them
_idle: threading.Timer | None = None


def _running(n: int) -> bool:
    """Whether ``n`` workers are running (started by an earlier batch, not yet idle long)."""
    with _lock:
        return _pool is not None and _size == n


def _acquire(n: int) -> WorkerPool:
    """The process-wide texture workers for one more texture: kept between calls (their GPU
    devices and compiled kernels with them) until :data:`IDLE_S` without one, started again
    at another size."""
    global _pool, _size, _busy
    with _lock:
        if _idle is not None:
            _idle.cancel()
        if _pool is None or _size != n:
            old, _pool, _size = _pool, WorkerPool(n), n
            if old is not None:
                threading.Thread(target=old.shutdown, daemon=True).start()
        _busy += 1
        return _pool


def _release() -> None:
    global _busy, _idle
    with _lock:
        _busy -= 1
        if _busy == 0 and _pool is not None:
            _idle = threading.Timer(IDLE_S, _drop, (_pool, True))
            _idle.daemon = True
            _idle.start()


def _drop(pool: WorkerPool, only_idle: bool = False) -> None:
    """Stop ``pool`` and forget it where it is the current one; ``only_idle``: not while a
    texture is in the workers' hands or another pool has taken its place."""
    global _pool
    with _lock:
        if only_idle and (_busy or _pool is not pool):
            return
        if _pool is pool:
            _pool = None
    pool.shutdown()


def shutdown() -> None:
    """Stop the texture workers (at exit; a later batch starts new ones)."""
    with _lock:
        pool = _pool
    if pool is not None:
        _drop(pool)


atexit.register(shutdown)


def _discard(pool: WorkerPool) -> None:
    """Forget a failed ``pool`` now (the next texture starts new workers) and stop it
    without waiting for its workers."""
    global _pool
    with _lock:
        if _pool is pool:
            _pool = None
    threading.Thread(target=pool.shutdown, daemon=True).start()


def run_in_worker(processes: int, need: int, fn: Callable[..., T], *args: object,
                  here: Callable[[], T]) -> T:
    """``fn(*args)`` (a picklable module-level function) in one of ``processes`` texture
    workers, holding ``need`` bytes of ``io.memory.TEXTURES`` meanwhile; the log records it
    made are logged here. If no worker can run it, ``here()`` runs it on this thread."""
    if _no_gpu_in_workers.is_set():
        return here()
    pool = _acquire(processes)
    try:
        with memory.TEXTURES.reserve(need):
            value, records = pool.submit(_logged, os.getcwd(), fn, args).result()
    except WorkerError as exc:  # not the texture's own errors: those are raised
        log.warning("texture worker processes unavailable, processing here (%s)", exc)
        _discard(pool)
        return here()
    except GpuError as exc:
        # A worker could not open or use its own device (e.g. a small GPU's memory taken by
        # the other workers' devices): this process' one device does the rest.
        if not _no_gpu_in_workers.is_set():
            _no_gpu_in_workers.set()
            log.warning("texture worker processes have no usable GPU device, processing on "
                        "this process' (%s)", exc)
        _discard(pool)
        return here()
    finally:
        _release()
    for name, level, message in records:
        logging.getLogger(name).log(level, "%s", message)
    return value


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.records: list[tuple[str, int, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append((record.name, record.levelno, record.getMessage()))


def _logged(cwd: str, fn: Callable[..., Any], args: tuple[object, ...]
            ) -> tuple[Any, list[tuple[str, int, str]]]:
    """In the worker: ``fn(*args)`` in the caller's working folder (relative inputs, outputs
    and cache roots mean what they mean there; the worker starts in iblkit's own) and the
    iblkit log records it made (for the caller's handlers: a worker has none)."""
    os.chdir(cwd)
    root = logging.getLogger("iblkit")
    handler = _Records()
    root.addHandler(handler)
    level = root.level
    root.setLevel(logging.INFO)
    try:
        return fn(*args), handler.records
    finally:
        root.removeHandler(handler)
        root.setLevel(level)
