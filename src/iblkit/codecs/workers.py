"""Worker processes for encoders that hold the GIL, started as ``python -m`` this module.

multiprocessing's "spawn" re-imports the caller's ``__main__`` in every worker, so a script
without an ``if __name__ == "__main__":`` guard re-ran its own work there (and "fork" is
unsafe once wgpu and pool threads run). These workers import nothing of the caller: each is
a fresh interpreter that reads pickled ``(function, args)`` frames on stdin and writes
``(ok, result or exception)`` frames back. Functions must be importable module-level ones.
A worker exits when its stdin closes, so it never outlives the process that started it.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import pickle
import queue
import signal
import struct
import subprocess
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import IO, Any

_HEADER = struct.Struct("<Q")


class WorkerError(OSError):
    """A worker process could not start or died before answering."""


def _write_frame(fh: IO[bytes], payload: bytes) -> None:
    fh.write(_HEADER.pack(len(payload)))
    fh.write(payload)
    fh.flush()


def _read_exact(fh: IO[bytes], n: int) -> bytes | None:
    chunks, left = [], n
    while left:
        chunk = fh.read(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _read_frame(fh: IO[bytes]) -> bytes | None:
    head = _read_exact(fh, _HEADER.size)
    if head is None:
        return None
    return _read_exact(fh, _HEADER.unpack(head)[0])


class WorkerPool:
    """``n`` worker processes fed from one queue; safe to share between threads."""

    def __init__(self, n: int) -> None:
        self._n = max(1, n)
        self._jobs: queue.SimpleQueue[tuple[Future, bytes] | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._procs: list[subprocess.Popen] = []
        self._closed = False
        self._broken: WorkerError | None = None

    def submit(self, fn: Callable[..., Any], *args: object) -> Future:
        """Run ``fn(*args)`` in a worker; the future raises WorkerError if none can run it."""
        fut: Future = Future()
        payload = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            if self._closed:
                raise WorkerError("worker pool is shut down")
            if self._broken is not None:
                raise self._broken
            if not self._threads:
                for i in range(self._n):
                    t = threading.Thread(target=self._serve, name=f"iblkit-worker-{i}",
                                         daemon=True)
                    t.start()
                    self._threads.append(t)
            # under the lock: a job queued before the pool breaks is failed by _fail_all
            self._jobs.put((fut, payload))
        return fut

    def _start(self) -> subprocess.Popen:
        import iblkit

        # cwd = the folder holding the iblkit package: ``-m`` puts it first on sys.path, so
        # the worker imports this very iblkit and nothing from the caller's folder.
        home = Path(iblkit.__file__).resolve().parents[1]
        proc = subprocess.Popen(
            [sys.executable, "-m", "iblkit.codecs.workers"], cwd=home,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=None,
        )
        with self._lock:
            self._procs.append(proc)
        return proc

    def _serve(self) -> None:
        try:
            proc = self._start()
        except OSError as exc:
            self._fail_all(WorkerError(f"cannot start a worker process: {exc}"))
            return
        assert proc.stdin is not None and proc.stdout is not None
        while True:
            job = self._jobs.get()
            if job is None:
                break
            fut, payload = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                _write_frame(proc.stdin, payload)
                answer = _read_frame(proc.stdout)
            except OSError:
                answer = None
            if answer is None:
                fut.set_exception(WorkerError(f"worker process exited ({proc.poll()})"))
                self._fail_all(WorkerError("a worker process exited"))
                break
            ok, value = pickle.loads(answer)
            if ok:
                fut.set_result(value)
            else:
                fut.set_exception(value)
        with contextlib.suppress(OSError):
            proc.stdin.close()

    def _fail_all(self, exc: WorkerError) -> None:
        """Mark the pool broken and fail the queued jobs: once one worker is gone, callers
        fall back to in-process encoding (like ProcessPoolExecutor's BrokenProcessPool)."""
        with self._lock:
            self._broken = self._broken or exc
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                return
            if job is None:
                self._jobs.put(None)
                return
            if job[0].set_running_or_notify_cancel():
                job[0].set_exception(exc)

    def shutdown(self) -> None:
        """Stop every worker (queued jobs still run first)."""
        with self._lock:
            self._closed = True
            threads, procs = list(self._threads), list(self._procs)
        for _ in threads:
            self._jobs.put(None)
        for t in threads:
            t.join(timeout=5)
        for p in procs:
            with contextlib.suppress(OSError, subprocess.TimeoutExpired):
                if p.stdin:
                    p.stdin.close()
                p.wait(timeout=5)


_pool_lock = threading.Lock()
_pool: WorkerPool | None = None


def shared_pool() -> WorkerPool:
    """The process-wide pool, one worker per core, started on first use."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = WorkerPool(os.cpu_count() or 1)
            atexit.register(_pool.shutdown)
        return _pool


def discard_shared_pool() -> None:
    """Drop the shared pool (after a failure) so the next use starts fresh workers."""
    global _pool
    with _pool_lock:
        pool, _pool = _pool, None
    if pool is not None:
        threading.Thread(target=pool.shutdown, daemon=True).start()


def main() -> None:
    """Worker loop: answer frames from stdin until it closes."""
    inp = sys.stdin.buffer
    # Ctrl-C reaches the whole process group: the caller decides what stops, and a worker
    # ends when its stdin closes (no traceback from each worker).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Answers go to a private copy of stdout; anything a library prints goes to stderr.
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    while (frame := _read_frame(inp)) is not None:
        try:
            fn, args = pickle.loads(frame)
            answer = (True, fn(*args))
        except Exception as exc:
            answer = (False, exc)
        try:
            payload = pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL)
            if not answer[0]:
                pickle.loads(payload)  # an exception must also unpickle on the other side
        except Exception as exc:  # an unpicklable exception: send its text
            payload = pickle.dumps((False, RuntimeError(repr(exc) if answer[0]
                                                        else f"{answer[1]!r}")))
        _write_frame(out, payload)


if __name__ == "__main__":
    main()
