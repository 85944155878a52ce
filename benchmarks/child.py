"""One repetition in its own process, the child's side: run the workload (or its input
preparation) and print the result as one JSON line after :data:`~benchmarks.procs.MARKER`.
``python -m benchmarks one NAME --json`` runs it; the parent's side is benchmarks/children.py.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from benchmarks.api import Options, SkipWorkload
from benchmarks.procs import MARKER, json_default


def _hwm_mb() -> float | None:
    """This process's peak resident set so far (VmHWM), in MB; None off Linux.

    Not iblkit.timing.peak_rss_mib: the child must not import iblkit before the workload's
    timed part starts (it would move iblkit's import out of the "launch → call" figures)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def child_main(name: str, opts: Options, prepare: bool = False) -> int:
    """Run one repetition (or the input preparation) of ``name`` and print the JSON line."""
    from benchmarks.workloads import WORKLOADS

    out: dict[str, Any] = {"workload": name, "rep": opts.rep, "rss_start_mb": _hwm_mb()}
    load_start = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    t0 = time.perf_counter()
    try:
        wl = WORKLOADS[name]
        opts.declared = wl.params
        fn = wl.prepare if prepare else wl.run
        res = fn(opts) if fn is not None else {}
        out.update(status="ok", **(res or {}))
    except SkipWorkload as exc:
        out.update(status="skipped", reason=str(exc))
    except ImportError as exc:  # a missing package or an iblkit module not written yet
        out.update(status="skipped", reason=f"missing module: {exc}")
    except Exception as exc:
        traceback.print_exc()
        out.update(status="failed", error=f"{type(exc).__name__}: {exc}".splitlines()[0])
    out["child_s"] = time.perf_counter() - t0
    if load_start is not None:  # other work on the machine skews the timings: record it
        out["load_avg"] = [round(load_start, 2), round(os.getloadavg()[0], 2)]
    sys.stdout.flush()
    print(MARKER + json.dumps(out, default=json_default), flush=True)
    return 0
