"""Atomic file writes: a reader sees either the old file or the whole new one, never a part.

Temporary files are named ``.<name>.<8 random>.tmp`` (``<name>`` shortened so the whole name
fits ``NAME_MAX``). Those of killed writers are removed once they are older than
:data:`TEMP_GRACE_S`, the first time a process writes into their folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import stat
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from iblkit.errors import IblkitError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]

#: A temporary file this old cannot belong to a live writer (writes take seconds).
TEMP_GRACE_S = 3600.0
#: Longest file name (bytes) on the file systems we write to.
NAME_MAX = 255
# mkstemp adds 8 characters from [a-z0-9_]; ".", "." and ".tmp" make 14 bytes of overhead.
_TEMP_OVERHEAD = 14
TEMP_NAME = re.compile(r"\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp", re.DOTALL)

_cleaned: set[str] = set()
_cleaned_lock = threading.Lock()


def temp_prefix(name: str) -> str:
    """``.<name>.`` with ``name`` cut (on a UTF-8 character boundary) to fit ``NAME_MAX``."""
    raw = name.encode("utf-8", "surrogateescape")[: NAME_MAX - _TEMP_OVERHEAD]
    return f".{raw.decode('utf-8', 'ignore')}."


def is_temp_name(name: str) -> bool:
    """Whether ``name`` follows the temporary-file scheme of :func:`atomic_write_bytes`."""
    return TEMP_NAME.fullmatch(name) is not None


def remove_stale_temps(folder: str | os.PathLike[str], max_age_s: float = TEMP_GRACE_S) -> int:
    """Remove our own temporary files in ``folder`` older than ``max_age_s``; returns how many.

    Only regular files (never symlinks or folders) named by :data:`TEMP_NAME` are touched.
    """
    cutoff = time.time() - max_age_s
    removed = 0
    try:
        with os.scandir(folder) as it:
            candidates = [e for e in it if is_temp_name(e.name)]
    except (FileNotFoundError, NotADirectoryError):
        return 0
    except OSError as exc:
        raise IblkitError(folder, f"cannot list: {exc.strerror or exc}") from exc
    for e in candidates:
        try:
            st = e.stat(follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and st.st_mtime < cutoff:
                os.unlink(e.path)
                removed += 1
        except FileNotFoundError:  # another process cleaned it first
            continue
        except OSError as exc:
            raise IblkitError(e.path, f"cannot remove: {exc.strerror or exc}") from exc
    return removed


def _clean_once(folder: Path) -> None:
    """Remove stale temporary files in ``folder`` the first time this process writes there."""
    key = os.path.abspath(folder)
    with _cleaned_lock:
        if key in _cleaned:
            return
        _cleaned.add(key)
    with contextlib.suppress(IblkitError):  # cleaning is best effort; the write must not fail
        remove_stale_temps(folder)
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
        _clean_once(target.parent)
        fd, tmp_name = tempfile.mkstemp(
            prefix=temp_prefix(target.name), suffix=".tmp", dir=target.parent
        )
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


_FICLONE = 0x40049409  # Linux ioctl: share src's extents with dst (copy-on-write)


def _reflink(source: Path, tmp: Path) -> None:
    if fcntl is None or not hasattr(fcntl, "ioctl"):
        raise OSError("no reflinks on this platform")
    with source.open("rb") as fin, open(tmp, "xb") as fout:
        fcntl.ioctl(fout.fileno(), _FICLONE, fin.fileno())


def atomic_place(src: str | os.PathLike[str], path: str | os.PathLike[str]) -> str:
    """Put a copy of the finished file ``src`` at ``path`` atomically; return how.

    A reflink (copy-on-write clone, e.g. btrfs or XFS) where the filesystem has them, else a
    copy made by the kernel (``shutil.copyfile``: no pass through Python buffers). Never a hard
    link: tools that save a KTX2 in place (open with truncate) would then change the cache
    entry behind it too. Returns "reflink" or "copy".
    """
    source, target = Path(src), Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _clean_once(target.parent)
    except OSError as exc:
        raise IblkitError(target, f"cannot write: {exc.strerror or exc}") from exc
    for how, make in (("reflink", _reflink), ("copy", _copy)):
        # the temp-file scheme of atomic_write_bytes, so stale ones are found and removed
        tmp = target.parent / f"{temp_prefix(target.name)}{os.urandom(4).hex()}.tmp"
        try:
            make(source, tmp)
            if hasattr(os, "chmod"):
                os.chmod(tmp, 0o666 & ~current_umask())
            os.replace(tmp, target)
            return how
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            if how == "copy":
                raise IblkitError(target, f"cannot write: {exc.strerror or exc}") from exc
    raise AssertionError("unreachable")


def _copy(source: Path, tmp: Path) -> None:
    with source.open("rb") as fin, open(tmp, "xb") as fout:
        _kernel_copy(fin, fout)
        fout.flush()
        os.fsync(fout.fileno())


def _kernel_copy(fin: Any, fout: Any) -> None:
    """sendfile where the platform has it (Linux: page cache to page cache), else a loop."""
    size = os.fstat(fin.fileno()).st_size
    offset = 0
    try:
        while offset < size:
            sent = os.sendfile(fout.fileno(), fin.fileno(), offset, size - offset)
            if sent == 0:
                break
            offset += sent
    except (AttributeError, OSError):
        if offset:
            raise
        shutil.copyfileobj(fin, fout, 1 << 20)
        return
    if offset != size:
        raise OSError(f"short copy: {offset} of {size} bytes")
