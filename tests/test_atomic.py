"""Temporary-file names and the removal of stale ones (issue 19, items 5 and 7)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from iblkit.atomic import (
    NAME_MAX,
    TEMP_GRACE_S,
    atomic_write_bytes,
    is_temp_name,
    remove_stale_temps,
    temp_prefix,
)

OLD = time.time() - TEMP_GRACE_S - 60


def _age(*paths: Path) -> None:
    for p in paths:
        os.utime(p, (OLD, OLD), follow_symlinks=False)


@pytest.mark.parametrize("name", ["k" * 241, "k" * 255, "é" * 127 + "x", "a.ktx2"])
def test_temp_names_fit_name_max(tmp_path, name) -> None:
    assert len((temp_prefix(name) + "abcdefgh.tmp").encode()) <= NAME_MAX
    assert is_temp_name(temp_prefix(name) + "abcd_123.tmp")
    target = tmp_path / name
    atomic_write_bytes(target, b"data")
    assert target.read_bytes() == b"data" and [p.name for p in tmp_path.iterdir()] == [name]


def test_writing_into_a_folder_removes_only_stale_own_temps(tmp_path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    stale = out / ".skybox.ktx2.abcd1234.tmp"
    fresh = out / ".skybox.ktx2.zzzz9999.tmp"
    user = [out / ".notes.tmp", out / "draft.tmp", out / ".x.abcd1234.tmp.bak"]
    for p in (stale, fresh, *user):
        p.write_bytes(b"partial")
    target = tmp_path / "precious"
    target.write_bytes(b"keep")
    link = out / ".link.ktx2.abcd1234.tmp"
    link.symlink_to(target)
    folder = out / ".dir.ktx2.abcd1234.tmp"
    folder.mkdir()
    _age(stale, *user, link, folder)
    atomic_write_bytes(out / "skybox.ktx2", b"new")
    assert not stale.exists() and fresh.exists() and all(p.exists() for p in user)
    assert link.is_symlink() and target.read_bytes() == b"keep" and folder.is_dir()


def test_remove_stale_temps_counts_and_ignores_missing(tmp_path) -> None:
    assert remove_stale_temps(tmp_path / "absent") == 0
    for i in range(3):
        p = tmp_path / f".f{i}.bin.abcdefg{i}.tmp"
        p.write_bytes(b"x")
        _age(p)
    assert remove_stale_temps(tmp_path, max_age_s=TEMP_GRACE_S) == 3
    assert list(tmp_path.iterdir()) == []
