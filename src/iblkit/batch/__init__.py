"""Batches of environment maps and material textures, on this machine or on a Ray cluster.

:func:`run_batch` collects the SPEC's items (:mod:`~iblkit.batch.spec`), runs them on an
executor (:mod:`~iblkit.batch.local`, :mod:`~iblkit.batch.ray_exec`), each through
:func:`~iblkit.batch.work.run_task`, and writes the report (:mod:`~iblkit.batch.report`).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import socket
import stat
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from iblkit.atomic import TEMP_GRACE_S
from iblkit.batch.report import BatchReport
from iblkit.batch.spec import BatchItem, collect
from iblkit.batch.work import Task
from iblkit.errors import UsageError
from iblkit.texture.options import TextureOptions

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import GpuBatcher

EXECUTORS = ("local", "ray")

__all__ = ["EXECUTORS", "BatchItem", "BatchReport", "run_batch"]


def run_batch(
    spec: str | Path,
    output_dir: str | Path,
    *,
    executor: str = "local",
    recipe: Any = None,
    texture_options: TextureOptions | Mapping[str, Any] | None = None,
    use_cache: bool = True,
    jobs: int | None = None,
    gpu_batch: GpuBatcher | bool = True,
    processes: bool | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    on_items: Callable[[list[BatchItem], list[str]], None] | None = None,
    targets: str | Sequence[str] | None = None,
    **ray_options: Any,
) -> BatchReport:
    """Bake the environment maps and compress the textures that ``spec`` names into
    ``output_dir`` (``env/<name>/``, ``textures/<name>.ktx2``) and write its report.

    ``texture_options``: the textures' settings (a
    :class:`~iblkit.texture.options.TextureOptions`, or a mapping of its fields).
    ``progress(record)`` is called once per finished item, ``on_items(items, notes)`` once
    they are known. ``gpu_batch`` (local executor): on the GPU block encoders the textures
    share submissions (``True``: one new :class:`~iblkit.codecs.gpu_batch.GpuBatcher`;
    ``False``: one per texture; a batcher: used as it is), the bytes are the same either
    way. ``processes`` (local executor): the textures in worker processes or on threads, as
    in :func:`~iblkit.texture.batch.process_textures` (``None``: in processes for a large
    batch on a real GPU). ``ray_options`` go to :func:`iblkit.batch.ray_exec.run_ray` (address,
    actors, gpus_per_actor, retries, item_timeout, shared_inputs). ``targets``: engine targets
    for every environment map (as ``bake_environment``'s: ``env/<name>/<target>/``). Item
    failures are in the
    records, never raised; an :class:`~iblkit.errors.IblkitError` means the batch itself
    could not run.
    """
    if executor not in EXECUTORS:
        raise UsageError(executor, f"unknown executor; choose one of {', '.join(EXECUTORS)}")
    if ray_options and executor != "ray":
        raise UsageError(", ".join(ray_options), "these options need --executor ray")
    if not isinstance(gpu_batch, bool) and executor != "local":
        raise UsageError("gpu_batch", "a GpuBatcher is shared by the local executor only")
    if processes is not None and executor != "local":
        raise UsageError("processes", "the local executor's choice; Ray runs tasks its way")
    chosen = None
    if targets is not None:  # an unknown target stops the batch before any work
        from iblkit.ibl.bake import BakeRecipe, TargetChoice
        from iblkit.targets import parse_targets

        chosen = parse_targets(targets)
        TargetChoice.of(chosen, recipe or BakeRecipe())
    t0 = time.perf_counter()
    out = Path(output_dir).absolute()
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_batches(out)  # of batches killed before they could clean up (resume)
    batch_id = secrets.token_hex(6)
    marker, staging = f"{MARKER_PREFIX}{batch_id}", f"{STAGING_PREFIX}{batch_id}"
    (out / marker).write_text(f"{os.getpid()} {socket.gethostname()}\n")
    records: list[dict[str, Any] | None] = []
    began, previous = False, None
    try:
        items, notes = collect(spec, out / staging / "inputs")
        # from here on outputs change: the report says so until it describes this run
        previous, began = BatchReport(str(spec), out, executor, [], notes).begin(), True
        if on_items is not None:
            on_items(items, notes)
        # workers may run elsewhere (another cwd): they get absolute paths, the report labels
        tasks = [Task(replace(it, path=it.path.absolute()), str(out), marker, staging,
                      recipe, TextureOptions.of(texture_options), use_cache, targets=chosen)
                 for it in items]
        records: list[dict[str, Any] | None] = [None] * len(tasks)
        lock = threading.Lock()

        def done(i: int, record: dict[str, Any]) -> None:
            with lock:
                records[i] = record
            if progress is not None:
                progress(record)

        if executor == "ray":
            from iblkit.batch.ray_exec import run_ray

            run_ray(tasks, done, **ray_options)
        else:
            from iblkit.batch.local import run_local

            run_local(tasks, done, jobs, gpu_batch, processes)
    except BaseException:
        _clean(out, marker, staging)
        if began and not any(records):  # nothing placed: the old one holds
            BatchReport.restore(out, previous)
        # a batch that could not run (unreadable SPEC, no cluster) leaves no empty folder
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    _clean(out, marker, staging)
    report = BatchReport(str(spec), out, executor, [r for r in records if r is not None],
                         notes, time.perf_counter() - t0, targets=chosen)
    report.write()
    return report


def _clean(out: Path, marker: str, staging: str) -> None:
    (out / marker).unlink(missing_ok=True)
    shutil.rmtree(out / staging, ignore_errors=True)


def remove_stale_batches(out: Path) -> int:
    """Remove the marker and staging folder of every batch into ``out`` that is no longer
    running (SIGKILLed, its machine gone); the number of entries removed.

    Only entries named as :func:`run_batch` names them (``.iblkit-batch-`` and
    ``.iblkit-staging-`` and 12 hex digits) are touched, never symlinks. A batch is over when
    its marker names a process of this host that is gone, or is an hour old and names
    another host (or nothing: older iblkits wrote empty markers); a staging folder without
    its marker is over too (the marker is created first and removed first).
    """
    removed = 0
    try:
        names = os.listdir(out)
    except OSError:
        return 0
    live = set()
    for name in names:
        m = _STALE.fullmatch(name)
        if m is None or m["kind"] != "batch":
            continue
        path = out / name
        try:
            info = path.lstat()
        except OSError:
            continue
        if not stat.S_ISREG(info.st_mode) or _running(path, info.st_mtime):
            live.add(m["id"])
            continue
        with contextlib.suppress(OSError):
            path.unlink()
            removed += 1
    for name in names:
        m = _STALE.fullmatch(name)
        if m is None or m["kind"] != "staging" or m["id"] in live:
            continue
        path = out / name
        try:
            if not stat.S_ISDIR(path.lstat().st_mode):
                continue  # a symlink or a file of that name: not ours to remove
        except OSError:
            continue
        shutil.rmtree(path, ignore_errors=True)  # never follows symlinks inside
        removed += 1
    return removed


MARKER_PREFIX, STAGING_PREFIX = ".iblkit-batch-", ".iblkit-staging-"
_STALE = re.compile(r"\.iblkit-(?P<kind>batch|staging)-(?P<id>[0-9a-f]{12})")


def _running(marker: Path, mtime: float) -> bool:
    """Whether the batch that wrote ``marker`` may still be running."""
    try:
        pid_text, _, host = marker.read_text("ascii", "replace").strip().partition(" ")
        pid = int(pid_text)
    except (OSError, ValueError):
        pid, host = 0, ""
    if pid > 0 and host == socket.gethostname():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except OSError:  # EPERM: someone else's live process
            return True
        return True
    return time.time() - mtime < TEMP_GRACE_S
