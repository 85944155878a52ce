"""One repetition in its own process, the parent's side: launch ``python -m benchmarks one
NAME --json`` with a cold cache, reap it with ``os.wait4`` (benchmarks/procs.py) so the peak
resident memory is that child's alone, kill its process group on a time-out, and read its
JSON line. The child's side is benchmarks/child.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.api import ROOT, Options
from benchmarks.procs import MARKER, reap


@dataclass
class ChildRun:
    result: dict[str, Any]
    process_s: float
    peak_rss_mb: float | None
    log_tail: str


#: Cache categories that hold machine-level start-up data rather than products: a user has them
#: after the first run on a machine (like Mesa's shader cache), so each cold cache starts with them.
MACHINE_CATEGORIES = ("wgpu-ffi",)


def _carry_machine_caches(src: Path, dst: Path) -> None:
    """Copy the machine-level cache categories of ``src`` missing from ``dst``.

    ``dst`` becomes a marked iblkit cache root (``.iblkit-cache`` and ``CACHEDIR.TAG``) as
    soon as it holds anything: iblkit refuses a non-empty folder without its marker as a
    cache, so a folder of bare categories would fail every repetition after the first.
    """
    import shutil

    from iblkit.cache import Cache  # here, not at the top: a child imports this module

    carried = [cat for cat in MACHINE_CATEGORIES
               if (src / cat).is_dir() and not (dst / cat).is_dir()]
    if not carried:
        return
    Cache(dst).open()  # creates and marks a missing or empty root; refuses a foreign one
    for cat in carried:
        shutil.copytree(src / cat, dst / cat)


def launch(name: str, opts: Options, *, timeout_s: float, prepare: bool = False,
           env_extra: dict[str, str] | None = None) -> ChildRun:
    """Run ``python -m benchmarks one NAME --json`` in a fresh process and reap it.

    The child's iblkit cache is new (no products), except for the machine-level categories
    (:data:`MACHINE_CATEGORIES`), which the first child builds and the later ones start with.
    """
    machine = Path(opts.work) / "machine-cache"
    with tempfile.TemporaryDirectory(prefix=f"iblkit-bench-{name}-") as tmp:
        env = dict(os.environ)
        cache = Path(tmp) / "cache"
        _carry_machine_caches(machine, cache)
        env.update(env_extra or {})
        env["IBLKIT_CACHE_DIR"] = str(cache)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
            os.pathsep)
        cmd = [sys.executable, "-m", "benchmarks", "one", name, "--json", "--work",
               str(opts.work), "--rep", str(opts.rep)]
        if opts.quick:
            cmd.append("--quick")
        if opts.smoke:
            cmd.append("--smoke")
        if opts.base is not None:
            cmd += ["--base", str(opts.base)]
        if opts.artifacts is not None:
            cmd += ["--artifacts", str(opts.artifacts)]
        if prepare:
            cmd.append("--prepare")
        for key, value in opts.params.items():
            cmd += ["--param", f"{key}={value}"]
        log_path = Path(tmp) / "log.txt"
        launched = time.time()
        cmd += ["--launched", repr(launched)]
        with log_path.open("wb") as log:
            t0 = time.perf_counter()
            # own session: a timeout kills the child and anything it started (the peer binary)
            proc = subprocess.Popen(cmd, cwd=tmp, env=env, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True)
            status, usage, timed_out = reap(proc, timeout_s)
            process_s = time.perf_counter() - t0
        text = log_path.read_text("utf-8", errors="replace")
        _carry_machine_caches(cache, machine)
    result = _parse_child(text, status, timed_out, timeout_s)
    peak = usage.ru_maxrss / 1024 if usage is not None else None  # kB on Linux
    tail = "\n".join(line for line in text.splitlines() if not line.startswith(MARKER))[-2000:]
    return ChildRun(result, process_s, peak, tail)


def _parse_child(text: str, status: int, timed_out: bool, timeout_s: float) -> dict[str, Any]:
    for line in reversed(text.splitlines()):
        if line.startswith(MARKER):
            return json.loads(line[len(MARKER):])
    if timed_out:
        return {"status": "failed", "error": f"timed out after {timeout_s:.0f} s"}
    last = [ln for ln in text.splitlines() if ln.strip()][-1:] or ["no output"]
    return {"status": "failed", "error": f"child exited with status {status}: {last[0][:300]}"}
