"""The shared host pool's spans and loop (iblkit.chunked)."""

from __future__ import annotations

import threading

import pytest

from iblkit import chunked


@pytest.mark.parametrize("threads", [1, 2, 3, 16])
@pytest.mark.parametrize("n, grain",
                         [(0, 5), (1, 5), (7, 3), (10, 6), (100, 7), (1000, 1), (10, 100)])
def test_spans_tile_the_range_in_order(monkeypatch, threads, n, grain):
    monkeypatch.setattr(chunked, "threads", threads)
    parts = chunked.spans(n, grain)
    covered = [i for a, b in parts for i in range(a, b)]
    assert covered == list(range(n))
    assert all(b > a for a, b in parts)
    assert len(parts) <= max(1, chunked.CHUNKS_PER_THREAD * threads)
    assert all(b - a >= grain for a, b in parts[:-1])  # only the last one may be short
    assert len(parts) <= 1 or n >= 2 * grain


def test_run_uses_the_shared_pool_and_returns_in_order(monkeypatch):
    monkeypatch.setattr(chunked, "threads", 3)
    names = set()

    def part(a: int, b: int) -> int:
        names.add(threading.current_thread().name)
        return a * 10 + b

    parts = [(k, k + 1) for k in range(12)]
    assert chunked.run(part, parts) == [a * 10 + b for a, b in parts]
    assert all(n.startswith("iblkit-host") for n in names)
    pool = chunked._shared_pool(3)
    chunked.run(part, parts)
    assert chunked._shared_pool(3) is pool  # created once, reused


def test_run_reraises_a_part_error_after_every_part_finished(monkeypatch):
    monkeypatch.setattr(chunked, "threads", 2)
    done = []

    def part(a: int, b: int) -> None:
        if a == 1:
            raise ValueError("part 1 failed")
        done.append(a)

    with pytest.raises(ValueError, match="part 1 failed"):
        chunked.run(part, [(k, k + 1) for k in range(8)])
    assert sorted(done) == [0, 2, 3, 4, 5, 6, 7]


def test_one_thread_runs_inline(monkeypatch):
    monkeypatch.setattr(chunked, "threads", 1)
    me = threading.current_thread()
    seen = chunked.for_spans(lambda a, b: threading.current_thread(), 10**6, 1)
    assert seen and all(t is me for t in seen)


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_a_forked_child_gets_a_working_pool(monkeypatch):
    import multiprocessing

    monkeypatch.setattr(chunked, "threads", 2)
    chunked.run(lambda a, b: a, [(0, 1), (1, 2)])  # the parent's pool exists
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(1) as pool:
        assert pool.apply(_sum_in_child, ()) == (True, sum(range(8)))


def _sum_in_child() -> tuple[bool, int]:
    fresh = chunked._pool is None  # the parent's pool has no threads here
    chunked.threads = 2
    return fresh, sum(chunked.run(lambda a, b: a, [(k, k + 1) for k in range(8)]))
