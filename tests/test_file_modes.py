"""Files iblkit writes get the usual mode, 0o666 & ~umask, like any file a tool creates."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from iblkit.atomic import atomic_write_bytes, current_umask
from iblkit.cache import Cache


@pytest.fixture(params=[0o022, 0o077, 0o002])
def umask(request: pytest.FixtureRequest) -> Iterator[int]:
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def test_current_umask_reads_without_changing(umask: int) -> None:
    assert current_umask() == umask
    assert current_umask() == umask  # reading did not reset it


def test_atomic_write_gets_umask_mode(tmp_path: Path, umask: int) -> None:
    p = atomic_write_bytes(tmp_path / "out" / "a.bin", b"abc")
    assert mode(p) == 0o666 & ~umask
    # replacing an existing file gives the new file the same rule
    p.chmod(0o600)
    atomic_write_bytes(p, b"def")
    assert mode(p) == 0o666 & ~umask


def test_cache_entries_get_umask_mode(tmp_path: Path, umask: int) -> None:
    cache = Cache(tmp_path / "cache")
    entry = cache.put("textures", "k1", ".ktx2", b"data")
    assert mode(entry) == 0o666 & ~umask
    assert mode(cache.root / "CACHEDIR.TAG") == 0o666 & ~umask


def test_umask_without_proc_falls_back_to_a_round_trip(umask: int, monkeypatch) -> None:
    import builtins

    real_open = builtins.open

    def no_proc(file, *args, **kwargs):
        if str(file).startswith("/proc/"):
            raise FileNotFoundError(file)
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", no_proc)
    assert current_umask() == umask
    assert os.umask(umask) == umask  # the round trip restored it
