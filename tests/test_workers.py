"""The encoder worker processes: results, exceptions and a dead worker."""

from __future__ import annotations

import math
import os

import pytest

from iblkit.codecs.workers import WorkerError, WorkerPool


def test_results_and_exceptions_come_back() -> None:
    pool = WorkerPool(2)
    try:
        futures = [pool.submit(math.factorial, n) for n in range(20)]
        assert [f.result(timeout=60) for f in futures] == [math.factorial(n) for n in range(20)]
        with pytest.raises(ValueError):
            pool.submit(math.factorial, -1).result(timeout=60)
        # the worker is a fresh interpreter, not this process
        assert pool.submit(os.getpid).result(timeout=60) != os.getpid()
    finally:
        pool.shutdown()


def test_a_dead_worker_is_a_worker_error() -> None:
    pool = WorkerPool(1)
    try:
        pid = pool.submit(os.getpid).result(timeout=60)
        with pytest.raises(WorkerError):
            pool.submit(os._exit, 3).result(timeout=60)
        with pytest.raises(WorkerError):  # the pool has no worker left
            pool.submit(os.getpid).result(timeout=5)
        assert pid != os.getpid()
    finally:
        pool.shutdown()


def test_encoder_falls_back_in_process_when_workers_die(monkeypatch, caplog) -> None:
    import logging

    import numpy as np

    from iblkit.codecs import workers
    from iblkit.codecs.bc7 import EtcpakBc7Encoder, encode_etcpak_strip
    from iblkit.codecs.encoder import pad_to_blocks

    pool = WorkerPool(1)
    with pytest.raises(WorkerError):
        pool.submit(os._exit, 3).result(timeout=60)
    monkeypatch.setattr(workers, "_pool", pool)
    img = np.random.default_rng(2).integers(0, 256, (136, 72, 4), dtype=np.uint8)
    enc = EtcpakBc7Encoder(0, process_min_texels=0)
    with caplog.at_level(logging.WARNING, logger="iblkit.codecs.encoder"):
        data = enc.encode(img)
    assert any("in-process" in r.getMessage() for r in caplog.records)
    pad = pad_to_blocks(img)
    assert data == encode_etcpak_strip(pad.tobytes(), 72, 136, 0, ())
    assert workers._pool is None  # the broken pool was dropped; the next use starts afresh


def test_a_worker_outlives_ctrl_c() -> None:
    """Ctrl-C reaches the whole process group; a worker ignores it (the caller decides)."""
    import signal

    pool = WorkerPool(1)
    try:
        pid = pool.submit(os.getpid).result(timeout=60)
        os.kill(pid, signal.SIGINT)
        assert pool.submit(os.getpid).result(timeout=60) == pid
    finally:
        pool.shutdown()


def test_an_exception_that_does_not_unpickle_comes_back_as_its_text() -> None:
    # HTTPError pickles, but its pickle cannot be loaded (its constructor wants five
    # arguments): the caller would otherwise wait for ever on an answer it cannot read
    pool = WorkerPool(1)
    try:
        fut = pool.submit(exec, "import urllib.error\n"
                                "raise urllib.error.HTTPError('u', 500, 'no', {}, None)")
        with pytest.raises(RuntimeError, match="HTTPError"):
            fut.result(timeout=60)
        assert pool.submit(math.factorial, 5).result(timeout=60) == 120  # still serving
    finally:
        pool.shutdown()
