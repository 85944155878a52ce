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
import signal
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

# the pieces, also reachable from here (``harness.stats``, ``harness.launch``...)
from benchmarks.api import RESULTS, ROOT, Options, Run, SkipWorkload, data_dir, require, row
from benchmarks.children import ChildRun, launch
from benchmarks.machine import bytecode, environment, machine_tag
from benchmarks.procs import MARKER, json_default, reap
from benchmarks.report import markdown as report_markdown
from benchmarks.stats import aggregate, gpu_stages, stage_of, stats

__all__ = ["MARKER", "RESULTS", "ROOT", "ChildRun", "Options", "Run", "SkipWorkload", "Stopped",
           "Suite", "aggregate", "bytecode", "command_line", "data_dir",
           "default_out_dir", "environment", "failed_workloads", "gpu_stages", "launch",
           "machine_tag", "markdown", "reap", "require", "row", "stage_of", "stats",
           "stopped_by_signals"]


@dataclass
class Suite:
    """One ``run``: the selected workloads, how often, and where the record goes.

    Every repetition has ``timeout_s``; after ``budget_s`` no repetition starts. A repetition
    killed by its time-out, the workloads the budget left unrun and a run stopped by a signal
    are all failures in the record (never a quiet skip): a run out of time says so.
    """

    names: list[str]
    quick: bool
    repeat: int
    out_dir: Path
    smoke: bool = False
    budget_s: float | None = None
    timeout_s: float = 900.0
    command: str = ""
    log: Callable[[str], None] = print
    #: compile missing bytecode of every module the timed processes import, before timing
    compile_bytecode: bool = True
    #: where the first repetitions leave their outputs (default: a folder removed afterwards)
    artifacts_dir: Path | None = None
    #: another checkout's ``src`` for the workloads that compare two trees
    base: Path | None = None
    #: workload parameters (``--param NAME=VALUE``), for the workloads that declare them
    params: dict[str, str] = field(default_factory=dict)
    record: dict[str, Any] = field(default_factory=dict)

    def run(self) -> dict[str, Any]:
        from benchmarks.workloads import WORKLOADS

        t_start = time.monotonic()
        self.record = {"schema": 1, "command": self.command, "quick": self.quick,
                       "smoke": self.smoke, "repeat": self.repeat,
                       "base": str(self.base) if self.base else None,
                       "params": dict(self.params),
                       "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                       **environment(), "workloads": {}}
        self.record["bytecode"] = bc = bytecode(compile=self.compile_bytecode)
        if bc.get("compiled"):
            pkgs = bc.get("compiled_packages", [])
            self.log(f"benchmarks: compiled the missing bytecode of {bc['compiled']} modules "
                     f"({', '.join(pkgs[:8])}{'...' if len(pkgs) > 8 else ''}) before timing")
        if bc.get("without_bytecode"):
            self.log(f"benchmarks: warning: {bc['without_bytecode']} of {bc['modules']} "
                     "imported modules have no cached bytecode "
                     f"({_packages(bc.get('packages_without', {}))}): every timed process "
                     "compiles them (read-only location? compile them where they are)")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._save()  # the machine and the start, before any workload
        with tempfile.TemporaryDirectory(prefix="iblkit-bench-run-") as run_tmp:
            artifacts = self.artifacts_dir or Path(run_tmp) / "artifacts"
            artifacts.mkdir(parents=True, exist_ok=True)
            todo = list(self.names)
            try:
                while todo:
                    wl = WORKLOADS[todo[0]]
                    if self.budget_s is not None and time.monotonic() - t_start > self.budget_s:
                        break
                    work = Path(run_tmp) / "work" / wl.name
                    work.mkdir(parents=True)
                    self.record["workloads"][wl.name] = self._workload(wl, work, artifacts,
                                                                       t_start)
                    todo.pop(0)
                    self._save()
                for name in todo:  # the budget is spent: out of time, not skipped
                    self.record["workloads"][name] = {
                        "title": WORKLOADS[name].title, "status": "failed",
                        "error": f"not run: the run's time budget ({self.budget_s:g} s) "
                                 "was spent"}
            except Stopped as exc:
                for name in todo:
                    done = self.record["workloads"].get(name, {})
                    self.record["workloads"][name] = {
                        "title": WORKLOADS[name].title, "status": "failed",
                        "error": f"not finished: the run was stopped by {exc.signal} "
                                 f"({len(done.get('reps', []))} repetitions done)"}
                self.log(f"benchmarks: stopped by {exc.signal}; the record so far is saved")
        from benchmarks.workloads import derive

        self.record.update(derive(self.record["workloads"]))
        self._save()
        return self.record

    def _options(self, work: Path, artifacts: Path, rep: int = 0) -> Options:
        return Options(quick=self.quick, smoke=self.smoke, base=self.base, work=work,
                       artifacts=artifacts, rep=rep, params=dict(self.params))

    def _workload(self, wl: Any, work: Path, artifacts: Path, t_start: float) -> dict[str, Any]:
        entry: dict[str, Any] = {"title": wl.title, "reps": []}
        self.record["workloads"][wl.name] = entry  # a stop part-way keeps what was done
        if wl.prepare is not None:
            prep = launch(wl.name, self._options(work, artifacts), timeout_s=self.timeout_s,
                          prepare=True, env_extra=dict(wl.env))
            if prep.result.get("status") != "ok":
                self.log(f"  {wl.name}: preparation {prep.result.get('status')}: "
                         f"{prep.result.get('reason') or prep.result.get('error')}")
                return {**entry, **_outcome(prep.result), "log_tail": prep.log_tail}
        count = 1 if wl.once else self.repeat
        for rep in range(count):
            if rep and self.budget_s is not None and time.monotonic() - t_start > self.budget_s:
                return {**entry, "status": "failed",
                        "error": f"stopped after {rep} of {count} repetitions: the run's time "
                                 f"budget ({self.budget_s:g} s) was spent"}
            child = launch(wl.name, self._options(work, artifacts, rep),
                           timeout_s=self.timeout_s, env_extra=dict(wl.env))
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


class Stopped(BaseException):
    """SIGTERM or SIGINT arrived during a run (see :func:`stopped_by_signals`)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.signal = name


@dataclass
class StopState:
    signal: str | None = None


@contextmanager
def stopped_by_signals() -> Iterator[StopState]:
    """While running: SIGTERM (``timeout``) and SIGINT raise :class:`Stopped` in the main
    thread, so the running child is killed, the record is saved with the unfinished workloads
    as failures, and the caller can exit non-zero instead of dying without a word."""
    state = StopState()

    def handler(signum: int, frame: Any) -> None:
        if state.signal is None:
            state.signal = signal.Signals(signum).name
            raise Stopped(state.signal)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield state
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _packages(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])[:6])


def markdown(record: dict[str, Any]) -> str:
    """The whole record as markdown, with the figures derived across workloads."""
    from benchmarks.workloads import derived_markdown

    return report_markdown(record, derived_markdown(record))


def failed_workloads(record: dict[str, Any], skips: bool = False) -> list[tuple[str, str]]:
    """(name, error) of every workload in ``record`` that failed; skips are failures only
    with ``skips`` (``run --no-skips``)."""
    out = []
    for name, wl in record.get("workloads", {}).items():
        if wl.get("status") == "failed":
            out.append((name, str(wl.get("error", "failed"))))
        elif skips and wl.get("status") == "skipped":
            out.append((name, f"skipped: {wl.get('reason', '')}"))
    return out


def _outcome(res: dict[str, Any]) -> dict[str, Any]:
    return {k: res[k] for k in ("status", "reason", "error") if k in res}


def default_out_dir() -> Path:
    """``benchmarks/results/<machine-tag>`` for this machine."""
    from benchmarks.machine import adapter

    return RESULTS / machine_tag({"adapter": adapter(), "machine": {"cores": os.cpu_count()}})


def command_line(argv: list[str]) -> str:
    return shlex.join(["python", "-m", "benchmarks", *argv])
