"""Atomic file writes: a reader sees either the old file or the whole new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from pathlib import Path

from iblkit.errors import IblkitError

_umask_lock = threading.Lock()


def current_umask() -> int:
    """The process umask, read without changing it where the OS allows (Linux ≥ 4.7)."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    # Elsewhere only a set-and-restore can read it; the lock keeps our own threads from
    # creating files in between.
    with _umask_lock:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes | memoryview) -> Path:
    """Write ``data`` to ``path`` through a unique temporary file in the same folder.

    The temporary file is fsynced and then moved over ``path`` with ``os.replace``, so several
    processes writing the same path at once leave exactly one complete file, and a writer
    killed midway leaves no final file (only, at worst, a ``.tmp`` file with a unique name).
    The file gets mode ``0o666 & ~umask`` like any file a tool creates (``mkstemp`` alone
    would leave it readable by its owner only).
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise IblkitError(target, f"cannot write: {exc.strerror or exc}") from exc
    try:
        with os.fdopen(fd, "wb") as fh:
            if hasattr(os, "fchmod"):
                os.fchmod(fh.fileno(), 0o666 & ~current_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_name, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        if isinstance(exc, OSError):
            raise IblkitError(target, f"cannot write: {exc.strerror or exc}") from exc
        raise
    return target
