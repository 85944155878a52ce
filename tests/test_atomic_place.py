"""Output copies: reflink or copy, atomic, independent of later writes to either side."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from iblkit import atomic
from iblkit.atomic import atomic_place, atomic_write_bytes
from iblkit.errors import IblkitError


def _strays(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_place_gives_the_same_bytes_without_a_copy_where_possible(tmp_path):
    src = atomic_write_bytes(tmp_path / "cache" / "a.ktx2", b"product bytes" * 1000)
    target = tmp_path / "out" / "a.ktx2"
    how = atomic_place(src, target)
    assert target.read_bytes() == src.read_bytes()
    assert how in ("reflink", "copy")
    assert not os.path.samefile(src, target)  # never a hard link: see the next test
    assert not _strays(target.parent)


def test_editing_an_output_in_place_leaves_the_cache_entry(tmp_path):
    src = atomic_write_bytes(tmp_path / "cache" / "a.ktx2", b"cache entry")
    target = tmp_path / "out" / "a.ktx2"
    atomic_place(src, target)
    with open(target, "r+b") as fh:  # what a tool saving in place does
        fh.write(b"EDITED")
    assert src.read_bytes() == b"cache entry"


def test_output_gets_the_usual_mode(tmp_path):
    old = os.umask(0o022)
    try:
        src = atomic_write_bytes(tmp_path / "a.bin", b"x")
        target = tmp_path / "out" / "a.bin"
        atomic_place(src, target)
    finally:
        os.umask(old)
    assert target.stat().st_mode & 0o777 == 0o644


def test_replacing_either_side_leaves_the_other(tmp_path):
    src = atomic_write_bytes(tmp_path / "cache" / "a.ktx2", b"first")
    target = tmp_path / "out" / "a.ktx2"
    atomic_place(src, target)
    atomic_write_bytes(src, b"rebuilt cache entry")  # iblkit replaces, never edits in place
    assert target.read_bytes() == b"first"
    atomic_write_bytes(target, b"new output")
    assert src.read_bytes() == b"rebuilt cache entry"


def test_placing_over_a_link_of_the_same_file_leaves_no_stray(tmp_path):
    src = atomic_write_bytes(tmp_path / "a.bin", b"x")
    target = tmp_path / "out" / "a.bin"
    atomic_place(src, target)
    atomic_place(src, target)  # a second bake into the same folder, from the same cache entry
    assert target.read_bytes() == b"x" and not _strays(target.parent)


def test_falls_back_to_a_copy(tmp_path, monkeypatch):
    def refuse(*args):
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(atomic, "_reflink", refuse)
    src = atomic_write_bytes(tmp_path / "a.bin", b"bytes")
    target = tmp_path / "out" / "a.bin"
    assert atomic_place(src, target) == "copy"
    assert target.read_bytes() == b"bytes" and not os.path.samefile(src, target)
    assert not _strays(target.parent)


def test_unwritable_target_is_one_clear_error(tmp_path):
    src = atomic_write_bytes(tmp_path / "a.bin", b"bytes")
    blocker = tmp_path / "file"
    blocker.write_bytes(b"")
    with pytest.raises(IblkitError, match="cannot write"):
        atomic_place(src, blocker / "a.bin")
