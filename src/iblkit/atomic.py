"""Atomic file writes: a reader sees either the old file or the whole new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from iblkit.errors import IblkitError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]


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


_FICLONE = 0x40049409  # Linux ioctl: share src's extents with dst (copy-on-write)


def _reflink(source: Path, tmp: Path) -> None:
    if fcntl is None or not hasattr(fcntl, "ioctl"):
        raise OSError("no reflinks on this platform")
    with source.open("rb") as fin, open(tmp, "xb") as fout:
        fcntl.ioctl(fout.fileno(), _FICLONE, fin.fileno())


def atomic_place(src: str | os.PathLike[str], path: str | os.PathLike[str]) -> str:
    """Put a copy of the finished file ``src`` at ``path`` atomically; return how.

    A reflink (copy-on-write clone, e.g. btrfs or XFS) where the filesystem has them, else a
    hard link, else a byte copy through :func:`atomic_write_bytes`. A hard link shares the file
    with ``src``: iblkit only ever replaces files (``os.replace``), never edits them in place,
    so a later write to either path leaves the other as it was. Returns "reflink", "link" or
    "copy".
    """
    source, target = Path(src), Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise IblkitError(target, f"cannot write: {exc.strerror or exc}") from exc
    for how, make in (("reflink", _reflink), ("link", os.link)):
        tmp = target.parent / f".{target.name}.{os.urandom(8).hex()}.tmp"
        try:
            make(source, tmp)
            os.replace(tmp, target)
            # renaming a link over another link of the same file does nothing, tmp included
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            return how
        except OSError:  # not supported here (other device, filesystem, platform): next way
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    atomic_write_bytes(target, source.read_bytes())
    return "copy"
