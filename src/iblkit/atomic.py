"""Atomic file writes: a reader sees either the old file or the whole new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from iblkit.errors import IblkitError


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes | memoryview) -> Path:
    """Write ``data`` to ``path`` through a unique temporary file in the same folder.

    The temporary file is fsynced and then moved over ``path`` with ``os.replace``, so several
    processes writing the same path at once leave exactly one complete file, and a writer
    killed midway leaves no final file (only, at worst, a ``.tmp`` file with a unique name).
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise IblkitError(target, f"cannot write: {exc.strerror or exc}") from exc
    try:
        with os.fdopen(fd, "wb") as fh:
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
