"""The cache never adopts, clears or follows anything that is not its own (issue 19, item 2)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from iblkit.cache import MARKER_NAME, TAG_NAME, Cache
from iblkit.cli import main
from iblkit.errors import CacheError

FOREIGN_TAG = b"Signature: 8a477f597d28d172789f06886806bc55\n# created by some build tool\n"


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (symlinks not followed) with its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def _photos(folder: Path, n: int = 12) -> dict[str, bytes]:
    folder.mkdir(parents=True)
    for i in range(n):
        (folder / f"IMG_{i:04d}.jpg").write_bytes(os.urandom(64))
    (folder / "ibl").mkdir()  # even a sub-folder named like a category
    (folder / "ibl" / "holiday.jpg").write_bytes(b"keep me")
    return _tree(folder)


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, list[str]]:
    code = main(list(argv))
    return code, capsys.readouterr().err.splitlines()


def test_photos_folder_is_never_adopted_nor_cleared(tmp_path, monkeypatch, capsys) -> None:
    photos = tmp_path / "photos"
    before = _photos(photos)
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(photos))
    with pytest.raises(CacheError, match="not empty and not an iblkit cache") as err:
        Cache().put("textures", "k", ".ktx2", b"x")
    assert err.value.what == str(photos)
    code, err_lines = _run(capsys, "cache", "clear")
    assert code == 1 and len(err_lines) == 1 and str(photos) in err_lines[0]
    assert err_lines[0].startswith("iblkit: error: ")
    assert _run(capsys, "cache", "clear", "ibl")[0] == 1
    assert _tree(photos) == before  # nothing created, nothing deleted


@pytest.mark.parametrize("tag", [FOREIGN_TAG, b"Signature: 8a477f597d28d172789f06886806bc55\n"
                                 b"# This file is a cache directory tag created by iblkit.\n"])
def test_tagged_but_unmarked_folder_is_refused(tmp_path, tag) -> None:
    """Another tool's CACHEDIR.TAG, or one an older iblkit put into a user's folder."""
    build = tmp_path / "build"
    _photos(build)
    (build / TAG_NAME).write_bytes(tag)
    before = _tree(build)
    c = Cache(build)
    for attempt in (c.clear_all, lambda: c.clear("ibl"), c.remove_stale_temp,
                    lambda: c.put("ibl", "k", ".bin", b"x")):
        with pytest.raises(CacheError, match="not an iblkit cache"):
            attempt()
    assert _tree(build) == before


def test_foreign_folder_without_categories_is_an_error(tmp_path, monkeypatch, capsys) -> None:
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "letter.txt").write_bytes(b"x")
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(docs))
    code, err = _run(capsys, "cache", "clear")
    assert code == 1 and len(err) == 1 and "not an iblkit cache" in err[0]
    with pytest.raises(CacheError):
        Cache().clear_all()
    assert [p.name for p in docs.iterdir()] == ["letter.txt"]


def test_platform_root_left_by_an_older_iblkit_is_adopted(tmp_path, monkeypatch) -> None:
    """Only the platform's own iblkit folder, and only with iblkit's exact CACHEDIR.TAG."""
    import iblkit.cache as cache_mod

    root = tmp_path / "platform" / "iblkit"
    (root / "ibl").mkdir(parents=True)
    (root / "ibl" / "old_entry.ktx2").write_bytes(b"x")
    (root / TAG_NAME).write_bytes(cache_mod._TAG)
    monkeypatch.delenv("IBLKIT_CACHE_DIR")
    monkeypatch.setattr(cache_mod.platformdirs, "user_cache_dir", lambda name: str(root))
    Cache().put("ibl", "new", ".bin", b"y")
    assert (root / MARKER_NAME).is_file() and Cache().clear_all() == 2
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path / "named"))  # the same, but named
    (tmp_path / "named").mkdir()
    (tmp_path / "named" / TAG_NAME).write_bytes(cache_mod._TAG)
    with pytest.raises(CacheError, match="not an iblkit cache"):
        Cache().put("ibl", "new", ".bin", b"y")


def test_missing_or_empty_root_is_created_and_marked(tmp_path) -> None:
    for root in (tmp_path / "new" / "deeper", tmp_path / "empty"):
        if root.name == "empty":
            root.mkdir()
        Cache(root).put("ibl", "k", ".bin", b"x")
        assert b"iblkit" in (root / MARKER_NAME).read_bytes()
        assert (root / TAG_NAME).read_bytes().startswith(b"Signature: 8a477f597d28d17")
        assert Cache(root).put("ibl", "k2", ".bin", b"y").is_file()  # a marked root is reused
        assert Cache(root).clear_all() == 2


def test_marker_must_be_a_regular_file(tmp_path) -> None:
    root = tmp_path / "c"
    root.mkdir()
    real = tmp_path / "real_marker"
    real.write_bytes(b"iblkit")
    (root / MARKER_NAME).symlink_to(real)
    (root / "ibl").mkdir()
    (root / "ibl" / "victim.bin").write_bytes(b"x")
    with pytest.raises(CacheError, match="not an iblkit cache"):
        Cache(root).clear_all()
    assert (root / "ibl" / "victim.bin").exists()


def test_symlinked_category_is_not_followed(tmp_path, monkeypatch, capsys) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    for name in ("a.ktx2", "b.bin", "doc.txt"):
        (outside / name).write_bytes(b"precious")
    root = tmp_path / "cache"
    c = Cache(root)
    c.put("textures", "t", ".ktx2", b"x")
    (root / "ibl").symlink_to(outside)  # ln -s /outside $CACHE/ibl
    (root / "textures" / "link.ktx2").symlink_to(outside / "a.ktx2")
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(root))
    assert c.categories() == ["textures"]
    assert c.clear("ibl") == 0
    assert _run(capsys, "cache", "clear")[0] == 0
    assert _run(capsys, "cache", "clear", "ibl")[0] == 0
    assert sorted(p.name for p in outside.iterdir()) == ["a.ktx2", "b.bin", "doc.txt"]
    assert all(p.read_bytes() == b"precious" for p in outside.iterdir())
    assert not (root / "textures" / "t.ktx2").exists()  # the real entry did go


def test_clear_removes_only_entry_names(tmp_path) -> None:
    c = Cache(tmp_path / "c")
    c.put("ibl", "h_skybox", ".ktx2", b"x")
    keep = ["photo 1.jpg", ".hidden", "café.png"]
    for name in keep:
        (c.root / "ibl" / name).write_bytes(b"user")
    (c.root / "ibl" / "sub").mkdir()
    (c.root / "ibl" / "sub" / "k.bin").write_bytes(b"user")
    assert c.clear("ibl") == 1
    assert sorted(p.name for p in (c.root / "ibl").iterdir()) == sorted([*keep, "sub"])
    assert (c.root / "ibl" / "sub" / "k.bin").exists()


def test_stale_temps_go_on_open_and_clear(tmp_path) -> None:
    c = Cache(tmp_path / "c")
    c.put("ibl", "k", ".bin", b"x")
    past = time.time() - 7200
    stale = [c.root / "ibl" / ".k.bin.abcd1234.tmp", c.root / f".{TAG_NAME}.zz_09xyz.tmp"]
    fresh = c.root / "ibl" / ".k.bin.new12345.tmp"
    others = [c.root / "ibl" / ".k.bin.tmp", c.root / "ibl" / "notes.abcd1234.tmp"]
    for p in (*stale, fresh, *others):
        p.write_bytes(b"partial")
    for p in (*stale, *others):
        os.utime(p, (past, past))
    Cache(c.root).put("textures", "t", ".ktx2", b"y")  # a new process opens the cache
    assert not any(p.exists() for p in stale) and fresh.exists()
    assert all(p.exists() for p in others)
    stale[0].write_bytes(b"partial")
    os.utime(stale[0], (past, past))
    assert Cache(c.root).clear("textures") == 1
    assert not stale[0].exists() and fresh.exists() and all(p.exists() for p in others)


@pytest.mark.parametrize("length", [241, 250, 255])
def test_long_keys_fit_name_max(tmp_path, length) -> None:
    key = "k" * (length - len(".ktx2"))
    c = Cache(tmp_path / "c")
    p = c.put("textures", key, ".ktx2", b"x" * 100)
    assert p.name == key + ".ktx2" and len(p.name) == length and p.read_bytes() == b"x" * 100
    assert sorted(q.name for q in p.parent.iterdir()) == [p.name]  # no temp file left
    with pytest.raises(CacheError, match="longer than 255"):
        c.put("textures", "k" * (256 - len(".ktx2")), ".ktx2", b"x")
