"""Wall-clock stages of one call on one thread, each counted once.

A :class:`StageClock` is made current for the calling thread with :meth:`StageClock.active`;
code deep below (a pipeline wait, an upload) then adds its time with :func:`section` without
being handed the clock. Stages nest: a stage's figure excludes the sections inside it, so the
figures add up to the time they cover instead of counting it twice. Work on other threads is
not a stage of this thread; callers report it separately.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from iblkit import _IMPORTED_AT as IMPORTED_AT  # perf_counter() at iblkit's first import

_local = threading.local()


class StageClock:
    """Exclusive milliseconds per stage name (wall in ``ms``, the calling thread's CPU in
    ``cpu_ms``: the host work of a stage without its waits on the GPU or on other threads),
    and the total since the clock was made."""

    def __init__(self, notify: Callable[[str, str], None] | None = None) -> None:
        self.start = time.perf_counter()
        self.ms: dict[str, float] = {}
        self.cpu_ms: dict[str, float] = {}
        self._notify = notify
        self._inner: list[list[float]] = []  # per open stage: wall, CPU of its nested stages

    @contextmanager
    def stage(self, name: str, *, announce: bool = False) -> Iterator[None]:
        """Time ``name``; ``announce`` sends ("name", "start"/"done") to the notify callback."""
        if announce and self._notify:
            self._notify(name, "start")
        t0, c0 = time.perf_counter(), time.thread_time()
        self._inner.append([0.0, 0.0])
        ok = False
        try:
            yield
            ok = True
        finally:
            wall = (time.perf_counter() - t0) * 1e3
            cpu = (time.thread_time() - c0) * 1e3
            inner_wall, inner_cpu = self._inner.pop()
            self.ms[name] = self.ms.get(name, 0.0) + wall - inner_wall
            self.cpu_ms[name] = self.cpu_ms.get(name, 0.0) + cpu - inner_cpu
            if self._inner:
                self._inner[-1][0] += wall
                self._inner[-1][1] += cpu
        if ok and announce and self._notify:
            self._notify(name, "done")

    def elapsed_ms(self) -> float:
        return (time.perf_counter() - self.start) * 1e3

    @contextmanager
    def active(self) -> Iterator[StageClock]:
        """Make this the clock :func:`section` reports to on the calling thread."""
        previous = getattr(_local, "clock", None)
        _local.clock = self
        try:
            yield self
        finally:
            _local.clock = previous


def current() -> StageClock | None:
    """The calling thread's active clock, if any."""
    return getattr(_local, "clock", None)


@contextmanager
def section(name: str) -> Iterator[None]:
    """A stage of the calling thread's active clock; does nothing without one."""
    clock = current()
    if clock is None:
        yield
        return
    with clock.stage(name):
        yield


def process_age_ms() -> float | None:
    """Milliseconds since this process started (Linux /proc; None elsewhere or on error)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        with open("/proc/self/stat", "rb") as f:
            # field 22 (starttime, clock ticks after boot) follows the ")" that ends the name
            start_ticks = int(f.read().rsplit(b")", 1)[1].split()[19])
        with open("/proc/uptime", "rb") as f:
            uptime_s = float(f.read().split()[0])
        return (uptime_s - start_ticks / os.sysconf("SC_CLK_TCK")) * 1e3
    except (OSError, ValueError, IndexError):
        return None


def startup_ms(call_start: float) -> dict[str, Any]:
    """Time before a call that started at perf_counter() ``call_start``.

    ``process_to_call`` is the process's age then (10 ms resolution: clock ticks), and
    ``import_to_call`` the time since iblkit was first imported.
    """
    age = process_age_ms()
    before = (time.perf_counter() - call_start) * 1e3
    return {
        "process_to_call": None if age is None else round(max(0.0, age - before), 1),
        "import_to_call": round((call_start - IMPORTED_AT) * 1e3, 3),
    }


def peak_rss_mib() -> float:
    """This process's peak resident memory so far (VmHWM; getrusage where /proc is absent)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB, bytes on macOS
    return peak / (1 << 20) if sys.platform == "darwin" else peak / 1024
