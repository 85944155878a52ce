"""Cache: hashing, names, atomic puts under concurrency and SIGKILL, clearing.

`iblkit cache` itself is tested in test_cli.py.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from pathlib import Path

import platformdirs
import pytest
import xxhash

from iblkit.cache import (
    TAG_NAME,
    Cache,
    CacheEntry,
    cache_root,
    clear_all_cache,
    clear_cache,
    content_hash,
)
from iblkit.errors import CacheError, InputError

PAYLOAD = 6 << 20  # large enough that concurrent writes overlap


# --- content hash --------------------------------------------------------------------------


def test_hash_empty_vector() -> None:
    assert content_hash(b"") == "99aa06d3014798d86001c324468d497f"


def test_hash_of_bytes_like() -> None:
    data = os.urandom(1000)
    expect = xxhash.xxh3_128(data).hexdigest()
    assert content_hash(data) == expect
    assert content_hash(bytearray(data)) == expect
    assert content_hash(memoryview(data)) == expect
    assert len(expect) == 32 and expect == expect.lower()


def test_hash_of_files_streamed(tmp_path: Path) -> None:
    data = os.urandom((3 << 20) + 17)  # several 1 MiB chunks and a partial one
    path = tmp_path / "big.bin"
    path.write_bytes(data)
    expect = xxhash.xxh3_128(data).hexdigest()
    assert content_hash(path) == expect
    assert content_hash(str(path)) == expect
    (tmp_path / "empty").write_bytes(b"")
    assert content_hash(tmp_path / "empty") == "99aa06d3014798d86001c324468d497f"


def test_hash_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file") as err:
        content_hash(tmp_path / "nope")
    assert err.value.what == str(tmp_path / "nope")
    with pytest.raises(InputError, match="directory"):
        content_hash(tmp_path)


# --- root and names ------------------------------------------------------------------------


def test_root_from_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IBLKIT_CACHE_DIR", str(tmp_path / "c"))
    assert cache_root() == tmp_path / "c"
    assert Cache().root == tmp_path / "c"
    assert Cache(tmp_path / "other").root == tmp_path / "other"
    monkeypatch.setenv("IBLKIT_CACHE_DIR", "")
    assert cache_root() == Path(platformdirs.user_cache_dir("iblkit"))
    monkeypatch.delenv("IBLKIT_CACHE_DIR")
    assert cache_root() == Path(platformdirs.user_cache_dir("iblkit"))


def test_valid_names(tmp_path: Path) -> None:
    c = Cache(tmp_path)
    assert c.path("ibl", "abc_skybox", ".ktx2") == tmp_path / "ibl" / "abc_skybox.ktx2"
    assert c.path("shader-debug", "A.b-c_9", "") == tmp_path / "shader-debug" / "A.b-c_9"


@pytest.mark.parametrize(
    ("category", "key", "ext"),
    [
        ("..", "k", ".bin"),
        ("ibl", "..", ".bin"),
        ("ibl", ".hidden", ".bin"),
        ("ibl", "a/b", ".bin"),
        ("ibl", "a\\b", ".bin"),
        ("a/b", "k", ".bin"),
        ("ibl", "", ".bin"),
        ("", "k", ".bin"),
        ("ibl", "/etc/passwd", ""),
        ("/abs", "k", ""),
        ("ibl", "k\x00", ".bin"),
        ("ibl", "k\n", ".bin"),
        ("IBL", "k", ".bin"),
        ("ibl", "k", "bin"),
        ("ibl", "k", ".BIN"),
        ("ibl", "k", "./x"),
        ("ibl", "k", "."),
        ("ibl", "k" * 300, ".bin"),
        ("ibl", 5, ".bin"),
    ],
)
def test_invalid_names(tmp_path: Path, category, key, ext) -> None:
    c = Cache(tmp_path)
    with pytest.raises(CacheError):
        c.path(category, key, ext)
    with pytest.raises(CacheError):
        c.put(category, key, ext, b"x")
    assert not any(tmp_path.rglob("*"))


# --- put, get, read, entries ---------------------------------------------------------------


def test_put_get_read(tmp_path: Path) -> None:
    c = Cache(tmp_path / "root")
    assert c.get("ibl", "k", ".bin") is None and c.read("ibl", "k", ".bin") is None
    p = c.put("ibl", "k", ".bin", b"hello")
    assert p == tmp_path / "root" / "ibl" / "k.bin" and c.get("ibl", "k", ".bin") == p
    assert c.read("ibl", "k", ".bin") == b"hello"
    c.put("ibl", "k", ".bin", memoryview(b"again"))
    assert c.read("ibl", "k", ".bin") == b"again"
    assert (tmp_path / "root" / TAG_NAME).read_bytes().startswith(b"Signature: 8a477f597d28d17")


def test_entries_skip_temp_files(tmp_path: Path) -> None:
    c = Cache(tmp_path)
    c.put("textures", "b", ".ktx2", b"12345")
    c.put("textures", "a", ".ktx2", b"12")
    c.put("ibl", "z", ".bin", b"1")
    (tmp_path / "ibl" / ".z.bin.abc123.tmp").write_bytes(b"in flight")
    (tmp_path / "ibl" / "subdir").mkdir()
    (tmp_path / "Not-A-Category").mkdir()
    got = c.entries()
    assert [(e.category, e.name, e.size) for e in got] == [
        ("ibl", "z.bin", 1),
        ("textures", "a.ktx2", 2),
        ("textures", "b.ktx2", 5),
    ]
    assert all(isinstance(e, CacheEntry) and e.path.is_file() and e.mtime > 0 for e in got)
    assert [e.name for e in c.entries("ibl")] == ["z.bin"]
    assert c.entries("missing") == []
    assert c.total_size() == 8
    assert c.categories() == ["ibl", "textures"]


def test_clear_and_clear_all(tmp_path: Path) -> None:
    c = Cache(tmp_path)
    for k in ("a", "b", "c"):
        c.put("textures", k, ".ktx2", b"x")
    c.put("ibl", "h_skybox", ".ktx2", b"y")
    temp = tmp_path / "ibl" / ".h_skybox.ktx2.q.tmp"
    temp.write_bytes(b"writer still busy")
    assert c.clear("textures") == 3 and c.entries("textures") == []
    assert c.clear("textures") == 0
    assert c.clear("never-used") == 0
    assert [e.name for e in c.entries()] == ["h_skybox.ktx2"]
    assert clear_all_cache(tmp_path) == 1
    assert c.entries() == [] and temp.exists()  # in-flight writes are left to their writers
    c.put("ibl", "again", ".bin", b"z")  # the category folder is still usable after a clear
    assert clear_cache("ibl", root=tmp_path) == 1


def test_clear_refuses_untagged_root(tmp_path: Path) -> None:
    (tmp_path / "bin").mkdir()
    (tmp_path / "bin" / "precious").write_bytes(b"user data")
    c = Cache(tmp_path)
    with pytest.raises(CacheError, match="not an iblkit cache"):
        c.clear("bin")
    with pytest.raises(CacheError, match="not an iblkit cache"):
        c.clear_all()
    with pytest.raises(CacheError, match="not an iblkit cache"):
        c.remove_stale_temp()
    assert (tmp_path / "bin" / "precious").exists()
    assert Cache(tmp_path / "absent").clear_all() == 0


def test_remove_stale_temp(tmp_path: Path) -> None:
    c = Cache(tmp_path)
    c.put("ibl", "k", ".bin", b"x")
    old = tmp_path / "ibl" / ".k.bin.a1b2_c3d.tmp"
    young = tmp_path / "ibl" / ".k.bin.zz99yy88.tmp"
    old_root = tmp_path / f".{TAG_NAME}.q0w9e8r7.tmp"
    not_ours = tmp_path / "ibl" / ".k.bin.old.tmp"  # not mkstemp's 8 characters
    for p in (old, young, old_root, not_ours):
        p.write_bytes(b"partial")
    past = time.time() - 7200
    for p in (old, old_root, not_ours):
        os.utime(p, (past, past))
    assert c.remove_stale_temp(max_age_s=3600) == 2
    assert young.exists() and not old.exists() and not old_root.exists() and not_ours.exists()
    assert c.read("ibl", "k", ".bin") == b"x"


def test_put_failure_is_a_cache_error(tmp_path: Path) -> None:
    Cache(tmp_path).put("other", "k", "", b"x")  # adopt (mark) the root
    (tmp_path / "ibl").write_bytes(b"a file where the category folder should be")
    with pytest.raises(CacheError, match="cannot write"):
        Cache(tmp_path).put("ibl", "k", ".bin", b"x")


# --- concurrency and crashes (separate processes, spawn) -----------------------------------


def _concurrent_writer(root: str, index: int, barrier) -> None:
    data = bytes([index]) * PAYLOAD
    barrier.wait()
    Cache(Path(root)).put("ibl", "same_key", ".bin", data)


def test_concurrent_writers_leave_one_whole_file(tmp_path: Path) -> None:
    ctx = mp.get_context("spawn")
    n = 8
    barrier = ctx.Barrier(n)
    procs = [
        ctx.Process(target=_concurrent_writer, args=(str(tmp_path), i, barrier)) for i in range(n)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    files = sorted(p.name for p in (tmp_path / "ibl").iterdir())
    assert files == ["same_key.bin"]  # no temporary files left behind
    data = (tmp_path / "ibl" / "same_key.bin").read_bytes()
    assert len(data) == PAYLOAD and data == bytes([data[0]]) * PAYLOAD and data[0] < n


def _stalled_writer(root: str, ready) -> None:
    import iblkit.atomic

    real_replace = os.replace

    def stall(src, dst):  # the data is written and fsynced; die before the rename
        if not str(dst).endswith("victim.bin"):
            return real_replace(src, dst)
        ready.set()
        time.sleep(120)

    iblkit.atomic.os.replace = stall
    Cache(Path(root)).put("ibl", "victim", ".bin", b"\xab" * PAYLOAD)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL is POSIX")
def test_killed_writer_leaves_no_final_file(tmp_path: Path) -> None:
    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    proc = ctx.Process(target=_stalled_writer, args=(str(tmp_path), ready))
    proc.start()
    assert ready.wait(60)
    os.kill(proc.pid, signal.SIGKILL)
    proc.join(30)
    assert proc.exitcode == -signal.SIGKILL
    c = Cache(tmp_path)
    assert c.get("ibl", "victim", ".bin") is None and c.entries() == []
    temps = [p for p in (tmp_path / "ibl").iterdir() if p.name.endswith(".tmp")]
    assert len(temps) == 1 and temps[0].stat().st_size == PAYLOAD
    assert c.remove_stale_temp(max_age_s=0) == 1
    assert list((tmp_path / "ibl").iterdir()) == []
