"""A benchmark run: the selected workloads, one subprocess per repetition, the record saved.

The parent never runs a workload itself. Each repetition is ``python -m benchmarks one NAME
--json`` in a fresh process with a fresh ``IBLKIT_CACHE_DIR`` (a cold cache) and its own
working folder; the parent reaps it with ``os.wait4``, so the peak resident memory
(``ru_maxrss``) is that child's alone. The child prints one JSON line after ``MARKER``.
"""

from __future__ import annotations

import json
import os
import shlex
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

# the pieces, also reachable from here (``harness.stats``, ``harness.launch``...)
from benchmarks.api import RESULTS, ROOT, Options, Run, SkipWorkload, data_dir, require, row
from benchmarks.children import MARKER, ChildRun, child_main, json_default, launch, reap
from benchmarks.machine import environment, machine_tag
from benchmarks.report import markdown
from benchmarks.stats import aggregate, gpu_stages, stage_of, stats

__all__ = ["MARKER", "RESULTS", "ROOT", "ChildRun", "Options", "Run", "SkipWorkload", "Suite",
           "aggregate", "child_main", "command_line", "data_dir", "default_out_dir",
           "environment", "failed_workloads", "gpu_stages", "launch", "machine_tag",
           "markdown", "reap", "require", "row", "stage_of", "stats"]


@dataclass
class Suite:
    """One ``run``: the selected workloads, how often, and where the record goes."""

    names: list[str]
    quick: bool
    repeat: int
    out_dir: Path
    budget_s: float | None = None
    timeout_s: float = 900.0
    command: str = ""
    log: Callable[[str], None] = print
    record: dict[str, Any] = field(default_factory=dict)

    def run(self) -> dict[str, Any]:
        from benchmarks.workloads import WORKLOADS

        t_start = time.monotonic()
        self.record = {"schema": 1, "command": self.command, "quick": self.quick,
                       "repeat": self.repeat,
                       "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                       **environment(), "workloads": {}}
        bc = self.record["bytecode"]
        if bc.get("without_bytecode") and not bc.get("writes_bytecode"):
            self.log(f"benchmarks: warning: {bc['without_bytecode']} of {bc['modules']} "
                     "iblkit/wgpu/numpy modules have no cached bytecode and "
                     "PYTHONDONTWRITEBYTECODE is set: every timed process compiles them "
                     "(run `python -m compileall -q src` and compile the packages)")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="iblkit-bench-run-") as run_tmp:
            artifacts = Path(run_tmp) / "artifacts"
            artifacts.mkdir()
            for name in self.names:
                wl = WORKLOADS[name]
                if self.budget_s is not None and time.monotonic() - t_start > self.budget_s:
                    self.record["workloads"][name] = {"title": wl.title, "status": "skipped",
                                                      "reason": "run time budget spent"}
                    continue
                work = Path(run_tmp) / "work" / name
                work.mkdir(parents=True)
                self.record["workloads"][name] = self._workload(wl, work, artifacts, t_start)
                self._save()
        from benchmarks.workloads import derive

        self.record.update(derive(self.record["workloads"]))
        self._save()
        return self.record

    def _workload(self, wl: Any, work: Path, artifacts: Path, t_start: float) -> dict[str, Any]:
        entry: dict[str, Any] = {"title": wl.title, "reps": []}
        base = Options(quick=self.quick, work=work, artifacts=artifacts)
        if wl.prepare is not None:
            prep = launch(wl.name, base, timeout_s=self.timeout_s, prepare=True)
            if prep.result.get("status") != "ok":
                self.log(f"  {wl.name}: preparation {prep.result.get('status')}: "
                         f"{prep.result.get('reason') or prep.result.get('error')}")
                return {**entry, **_outcome(prep.result), "log_tail": prep.log_tail}
        count = 1 if wl.once else self.repeat
        for rep in range(count):
            if rep and self.budget_s is not None and time.monotonic() - t_start > self.budget_s:
                entry["note"] = f"stopped after {rep} repetitions: run time budget spent"
                break
            child = launch(wl.name, Options(quick=self.quick, work=work, artifacts=artifacts,
                                            rep=rep), timeout_s=self.timeout_s)
            res = child.result
            if res.get("status") != "ok":
                self.log(f"  {wl.name}: {res.get('status')}: "
                         f"{res.get('reason') or res.get('error')}")
                if res.get("status") == "failed":
                    entry["log_tail"] = child.log_tail
                return {**entry, **_outcome(res)}
            res.update(process_s=child.process_s, peak_rss_mb=child.peak_rss_mb)
            entry["reps"].append(res)
            self.log(f"  {wl.name} #{rep + 1}: {child.process_s:.1f} s, peak "
                     f"{child.peak_rss_mb or 0:.0f} MB")
        reps = entry["reps"]
        entry.update(status="ok", rows=aggregate(reps),
                     process_s=stats(r["process_s"] for r in reps),
                     peak_rss_mb=stats(r["peak_rss_mb"] for r in reps),
                     load_avg=[r.get("load_avg") for r in reps],
                     info=reps[0].get("info", {}))
        return entry

    def _save(self) -> None:
        (self.out_dir / "results.json").write_text(
            json.dumps(self.record, indent=1, default=json_default) + "\n", "utf-8")
        (self.out_dir / "results.md").write_text(markdown(self.record), "utf-8")


def failed_workloads(record: dict[str, Any]) -> list[tuple[str, str]]:
    """(name, error) of every workload in ``record`` that failed; skips are not failures."""
    return [(name, str(wl.get("error", "failed")))
            for name, wl in record.get("workloads", {}).items() if wl.get("status") == "failed"]


def _outcome(res: dict[str, Any]) -> dict[str, Any]:
    return {k: res[k] for k in ("status", "reason", "error") if k in res}


def default_out_dir() -> Path:
    """``benchmarks/results/<machine-tag>`` for this machine."""
    from benchmarks.machine import adapter

    return RESULTS / machine_tag({"adapter": adapter(), "machine": {"cores": os.cpu_count()}})


def command_line(argv: list[str]) -> str:
    return shlex.join(["python", "-m", "benchmarks", *argv])
