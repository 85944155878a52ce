"""What a workload uses: its options, the shared data, skipping, and the shape of a result row.

Workload modules import this, never the harness that runs them (which imports the workloads).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks import shared_data
from benchmarks.stats import gpu_stages

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def data_dir() -> Path:
    """The shared test data (:func:`benchmarks.shared_data.data_dir`)."""
    return shared_data.data_dir()


def require(path: Path) -> Path:
    """``path`` if it exists, else skip the workload naming it."""
    if not path.exists():
        raise SkipWorkload(f"{path} not found (shared data; set IBLKIT_BENCH_DATA)")
    return path


class SkipWorkload(Exception):
    """Raised by a workload that cannot run here (missing data, package or feature)."""


@dataclass
class Options:
    """What one repetition of a workload is told by the parent."""

    quick: bool = False
    #: Tiny cases that run every workload's code end to end (tests); figures mean nothing.
    smoke: bool = False
    #: Another checkout's ``src`` to alternate with, where a workload compares two trees.
    base: Path | None = None
    work: Path = field(default_factory=lambda: Path(tempfile.gettempdir()))
    artifacts: Path | None = None  # the first repetition leaves outputs here for later steps
    rep: int = 0
    launched: float = field(default_factory=time.time)  # wall clock when the parent forked
    #: the workload parameters given on the command line (``--param NAME=VALUE``)
    params: dict[str, str] = field(default_factory=dict)
    #: the running workload's declared parameters (the child fills them in from its Workload)
    declared: tuple[Param, ...] = ()

    def since_launch(self) -> float:
        """Seconds since the parent started this process (interpreter start included)."""
        return time.time() - self.launched

    def param(self, name: str) -> str:
        """A declared parameter's value: as given, else its ``--smoke`` value under --smoke,
        else its ``--quick`` value under --quick, else its default."""
        for p in self.declared:
            if p.name == name:
                if name in self.params:
                    return self.params[name]
                if self.smoke and p.smoke is not None:
                    return p.smoke
                if self.quick and p.quick is not None:
                    return p.quick
                return p.default
        raise KeyError(f"parameter {name!r} is not declared by this workload")

    def ints(self, name: str) -> list[int]:
        """A comma-separated parameter as integers (empty: none)."""
        return [int(v) for v in self.words(name)]

    def words(self, name: str) -> list[str]:
        """A comma-separated parameter as its stripped, non-empty items."""
        return [v.strip() for v in self.param(name).split(",") if v.strip()]

    def number(self, name: str) -> float:
        return float(self.param(name))

    def flag(self, name: str) -> bool:
        value = self.param(name).strip().lower()
        if value not in FLAG_WORDS:
            raise ValueError(f"parameter {name}={value!r}: give yes or no")
        return FLAG_WORDS[value]


FLAG_WORDS = {"yes": True, "true": True, "1": True, "on": True,
              "no": False, "false": False, "0": False, "off": False}


@dataclass(frozen=True)
class Param:
    """A workload's own option, given as ``--param NAME=VALUE`` (``python -m benchmarks list``
    shows them): the default, and the values ``--smoke`` and ``--quick`` use unless given."""

    name: str
    default: str
    help: str
    smoke: str | None = None
    quick: str | None = None


def parse_params(items: list[str]) -> dict[str, str]:
    """``["a=1", "b=x,y"]`` -> ``{"a": "1", "b": "x,y"}``; ValueError on an item without '='."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--param {item!r}: give NAME=VALUE")
        out[name.strip()] = value.strip()
    return out


Run = Callable[["Options"], dict[str, Any]]


def row(name: str, system: str, wall_s: float | None, *, gpu_ms: dict[str, float] | None = None,
        e2e_s: float | None = None, **metrics: Any) -> dict[str, Any]:
    """One line of a workload's result: a system doing one thing, its times and figures."""
    return {"name": name, "system": system, "wall_s": wall_s, "e2e_s": e2e_s,
            "gpu_ms": gpu_stages(gpu_ms or {}), "metrics": metrics}


def same_each_repetition(opts: Options, what: str, digests: dict[str, str]) -> None:
    """Fail unless ``digests`` (case -> hash of its bytes) match the first repetition's, which
    the first one leaves in ``opts.work``: an encoder that is not deterministic is a failure."""
    import json

    path = Path(opts.work) / f"digests-{what}.json"
    if opts.rep == 0 or not path.exists():
        path.write_text(json.dumps(digests), "utf-8")
        return
    first = json.loads(path.read_text("utf-8"))
    differ = [k for k, v in digests.items() if k in first and first[k] != v]
    if differ:
        raise RuntimeError(f"{what}: repetition {opts.rep + 1} wrote other bytes than the "
                           f"first: {', '.join(differ)}")
