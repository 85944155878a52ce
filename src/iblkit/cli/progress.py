"""Progress display shared by the long-running subcommands (on stderr, so stdout stays data)."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

_STAGE_NAMES = {
    "hash": "hash source",
    "load": "load HDR",
    "alias_table": "alias table",
    "record": "record GPU work",
    "compile": "compiling GPU kernels (first run on this machine)",
    "gpu": "GPU: cube, mips, irradiance, prefilter, BC6H",
    "readback": "read back + quality",
    "write": "write KTX2",
    "brdf_lut": "BRDF LUT",
}

stderr = Console(stderr=True)


@contextmanager
def stage_progress(enabled: bool = True):
    """Yield a ``(stage, event)`` callback that shows one line per stage with its time."""
    if not enabled or not sys.stderr.isatty():
        yield _plain if enabled else (lambda stage, event: None)
        return
    bar = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                   TimeElapsedColumn(), console=stderr, transient=False)
    tasks: dict[str, Any] = {}

    def notify(stage: str, event: str) -> None:
        if event == "start":
            tasks[stage] = bar.add_task(_STAGE_NAMES.get(stage, stage), total=1)
        elif stage in tasks:
            bar.update(tasks[stage], completed=1)

    with bar:
        yield notify


def _plain(stage: str, event: str) -> None:
    if event == "start":
        print(f"iblkit: {_STAGE_NAMES.get(stage, stage)} ...", file=sys.stderr, flush=True)
