"""Textures in worker processes (iblkit.texture.processes): the same files as on threads, in
order, with the callers' progress, log notes, errors and memory bound, and a dead worker's
texture done on the calling thread."""

from __future__ import annotations

import logging
import sys
import threading

import numpy as np
import pytest

from batch_data import make_library, product_bytes
from iblkit.batch import run_batch
from iblkit.errors import InputError, UsageError
from iblkit.io import memory
from iblkit.texture import processes
from iblkit.texture.batch import folder_items, process_textures
from iblkit.texture.options import TextureOptions

CPU = TextureOptions(preset="fast", encoder="cpu")


@pytest.fixture(autouse=True)
def _fresh_workers():
    """Workers start with the test's environment and end with it."""
    processes.shutdown()
    yield
    processes.shutdown()


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_processes_write_the_threads_files_in_order(tmp_path, caplog):
    lib = make_library(tmp_path / "lib", envs=0, textures=6, size=32)
    items, _ = folder_items(lib)
    runs = {}
    for mode in (False, True):
        seen = []
        with caplog.at_level(logging.WARNING, logger="iblkit"):
            caplog.clear()
            runs[mode] = process_textures(items, 3, seen.append, CPU, processes=mode,
                                          output_dir=tmp_path / f"out{mode}", use_cache=False)
            notes = sorted(r.getMessage() for r in caplog.records)
        assert sorted(r.source for r in seen) == sorted(str(it.path) for it in items)
        runs[mode, "notes"] = notes
    assert _files(tmp_path / "outTrue") == _files(tmp_path / "outFalse")
    assert len(_files(tmp_path / "outTrue")) == 6
    assert [r.source for r in runs[True]] == [str(it.path) for it in items]  # the items' order
    assert [r.encoder for r in runs[True]] == [r.encoder for r in runs[False]]
    # a source's notes (the mask role drops G and B) reach this process' log from the worker
    assert runs[True, "notes"] == runs[False, "notes"] and runs[True, "notes"]
    assert any("red channel only" in n for n in runs[True, "notes"])


def test_relative_paths_mean_the_callers_folder(tmp_path, monkeypatch):
    make_library(tmp_path / "lib", envs=0, textures=3, size=16)
    monkeypatch.chdir(tmp_path)
    items, _ = folder_items("lib")
    runs = [process_textures(items, 2, options=CPU, processes=mode, output_dir=f"out{mode}",
                             use_cache=False) for mode in (False, True)]
    assert _files(tmp_path / "outTrue") == _files(tmp_path / "outFalse")
    assert [str(r.output) for r in runs[1]] == [str(r.output).replace("False", "True")
                                                for r in runs[0]]
    assert all(not r.output.is_absolute() for r in runs[1])


def test_the_log_says_where_textures_run(tmp_path, caplog):
    lib = make_library(tmp_path / "lib", envs=0, textures=3, size=16)
    items, _ = folder_items(lib)
    for mode, where in ((False, "3 at once on threads"), (True, "3 at once on worker processes")):
        with caplog.at_level(logging.INFO, logger="iblkit.texture.batch"):
            caplog.clear()
            process_textures(items, 4, options=CPU, processes=mode,
                             output_dir=tmp_path / f"o{mode}", use_cache=False)
        assert any(r.getMessage() == f"3 textures, {where}" for r in caplog.records)


def test_gpu_encoders_in_processes_write_the_batched_bytes(ctx, tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=4, size=16)
    items, _ = folder_items(lib)
    opts = TextureOptions(preset="fast", encoder="gpu")
    threads = process_textures(items, 2, options=opts, processes=False,
                               output_dir=tmp_path / "threads", use_cache=False)
    procs = process_textures(items, 2, options=opts, processes=True,
                             output_dir=tmp_path / "procs", use_cache=False)
    assert _files(tmp_path / "procs") == _files(tmp_path / "threads")
    assert [r.encoder for r in procs] == [r.encoder for r in threads]
    assert all(r.encoder.startswith("iblkit-gpu-") for r in procs)


def test_automatic_choice(monkeypatch):
    from iblkit.texture import encoders

    monkeypatch.setattr(encoders, "real_gpu", lambda: True)
    big = [processes.MIN_TEXELS // 2] * 2  # a batch that pays for the workers' start
    assert processes.use_processes(None, "gpu", big, None)
    assert processes.use_processes(None, "gpu", big, 4)
    assert not processes.use_processes(None, "cpu", big, None)  # the CPU encoders: threads
    assert not processes.use_processes(None, "gpu", big[:1], None)  # one texture: no worker
    assert not processes.use_processes(None, "gpu", big, 1)  # one at a time: no worker
    small = [2**20] * 8  # eight 1024² textures: threads, unless workers are running
    assert not processes.use_processes(None, "gpu", small, 2)
    assert not processes.use_processes(True, "gpu", big, 1)
    assert processes.use_processes(True, "cpu", small, None)
    assert not processes.use_processes(False, "gpu", big, None)
    # a batcher the caller shares lives in this process: its textures stay on threads
    assert not processes.use_processes(None, "gpu", big, None, batcher=True)
    with pytest.raises(UsageError):
        processes.use_processes(True, "gpu", big, None, batcher=True)
    monkeypatch.setattr(encoders, "real_gpu", lambda: False)  # a CPU driver uses every core
    assert not processes.use_processes(None, "gpu", big, None)


def test_running_workers_take_a_small_batch_too(tmp_path, monkeypatch):
    from iblkit.texture import encoders

    monkeypatch.setattr(encoders, "real_gpu", lambda: True)
    lib = make_library(tmp_path / "lib", envs=0, textures=2, size=16)
    items, _ = folder_items(lib)
    small = [16 * 16] * 2
    assert not processes.use_processes(None, "gpu", small, 2)
    process_textures(items, 2, options=CPU, processes=True, output_dir=tmp_path / "a",
                     use_cache=False)  # the workers start
    assert processes.use_processes(None, "gpu", small, 2)
    assert not processes.use_processes(None, "gpu", small, 3)  # another size: start anew


def test_memory_bound_holds_across_worker_processes(tmp_path, monkeypatch):
    lib = make_library(tmp_path / "lib", envs=0, textures=4, size=64)
    items, _ = folder_items(lib)
    needs = [memory.check_texture(it.path, it.role.value).bytes for it in items]
    # each texture fits the limit alone, no two together: one worker at a time runs one
    monkeypatch.setenv("IBLKIT_MAX_IMAGE_BYTES", str(max(needs)))
    assert sorted(needs)[0] + sorted(needs)[1] > max(needs)
    monkeypatch.setattr(memory.TEXTURES, "peak_items", 0)
    done = process_textures(items, 4, options=CPU, processes=True, output_dir=tmp_path / "o",
                            use_cache=False)
    assert len(done) == 4 and memory.TEXTURES.peak_items == 1


def test_a_texture_error_is_raised_as_on_threads(tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=3, size=32)
    bad = lib / "mat09_basecolor.png"
    bad.write_bytes((lib / "mat00_basecolor.png").read_bytes()[:200])
    items, _ = folder_items(lib)
    errors = []
    for mode in (False, True):
        with pytest.raises(InputError) as err:
            process_textures(items, 2, options=CPU, processes=mode,
                             output_dir=tmp_path / f"o{mode}", use_cache=False)
        errors.append(str(err.value))
    assert errors[0] == errors[1] and str(bad) in errors[1]


def test_a_dead_workers_texture_runs_on_the_calling_thread(tmp_path, monkeypatch, caplog):
    lib = make_library(tmp_path / "lib", envs=0, textures=4, size=32)
    threads = run_batch(lib, tmp_path / "threads", texture_options=CPU, use_cache=False,
                        jobs=2, processes=False)
    marker = tmp_path / "killed"
    monkeypatch.setenv("IBLKIT_BATCH_KILL_ONCE", f"texture={marker}")  # the first one dies
    with caplog.at_level(logging.WARNING, logger="iblkit"):
        procs = run_batch(lib, tmp_path / "procs", texture_options=CPU, use_cache=False,
                          jobs=2, processes=True)
    assert marker.is_file()  # a worker was killed mid-item
    assert not procs.failed and not threads.failed
    assert product_bytes(tmp_path / "procs") == product_bytes(tmp_path / "threads")
    assert any("processing here" in r.getMessage() for r in caplog.records)


def test_idle_workers_stop_and_the_next_batch_starts_new_ones(tmp_path, monkeypatch):
    import time

    monkeypatch.setattr(processes, "IDLE_S", 0.3)
    lib = make_library(tmp_path / "lib", envs=0, textures=2, size=16)
    items, _ = folder_items(lib)
    process_textures(items, 2, options=CPU, processes=True, output_dir=tmp_path / "a",
                     use_cache=False)
    procs = list(processes._pool._procs)
    assert procs and all(p.poll() is None for p in procs)  # kept for the next call a while
    deadline = time.monotonic() + 20
    while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert all(p.poll() is not None for p in procs) and processes._pool is None
    again = process_textures(items, 2, options=CPU, processes=True, output_dir=tmp_path / "b",
                             use_cache=False)
    assert _files(tmp_path / "b") == _files(tmp_path / "a") and len(again) == 2


def test_workers_without_a_gpu_device_leave_the_textures_to_this_ones(ctx, tmp_path,
                                                                       monkeypatch, caplog):
    lib = make_library(tmp_path / "lib", envs=0, textures=3, size=16)
    items, _ = folder_items(lib)
    opts = TextureOptions(preset="fast", encoder="gpu")
    threads = process_textures(items, 2, options=opts, processes=False,
                               output_dir=tmp_path / "threads", use_cache=False)
    # workers started now find no adapter (this process has its device already)
    monkeypatch.setenv("IBLKIT_WGPU_BACKENDS", "metal" if sys.platform != "darwin" else "dx12")
    monkeypatch.setattr(processes, "_no_gpu_in_workers", threading.Event())
    with caplog.at_level(logging.WARNING, logger="iblkit"):
        procs = process_textures(items, 2, options=opts, processes=True,
                                 output_dir=tmp_path / "procs", use_cache=False)
    assert _files(tmp_path / "procs") == _files(tmp_path / "threads")
    assert [r.encoder for r in procs] == [r.encoder for r in threads]
    warned = [r for r in caplog.records if "no usable GPU device" in r.getMessage()]
    assert len(warned) == 1  # once, then the rest go straight to this process' device
    from iblkit.texture import encoders

    monkeypatch.setattr(encoders, "real_gpu", lambda: True)  # and later batches stay here
    assert not processes.use_processes(None, "gpu", [processes.MIN_TEXELS] * 2, None)


def test_the_largest_textures_start_first(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(3)
    lib = tmp_path / "lib"
    lib.mkdir()
    for name, n in (("a_basecolor", 16), ("b_basecolor", 64), ("c_basecolor", 32)):
        Image.fromarray(rng.integers(0, 256, (n, n, 3), dtype=np.uint8)).save(lib / f"{name}.png")
    items, _ = folder_items(lib)
    seen = []
    done = process_textures(items, 1, seen.append, CPU, output_dir=tmp_path / "o",
                            use_cache=False)
    assert [r.width for r in seen] == [64, 32, 16]  # one at a time, largest first
    assert [r.width for r in done] == [16, 64, 32]  # results in the items' order
    records = []
    run_batch(lib, tmp_path / "batch", texture_options=CPU, use_cache=False, jobs=1,
              progress=records.append)
    assert [r["name"] for r in records] == ["b_basecolor", "c_basecolor", "a_basecolor"]


def test_the_longest_host_work_starts_first(tmp_path):
    """Same-size maps start by their role's modelled host time (normal maps first, masks
    last), and a larger map before a smaller normal map."""
    from PIL import Image

    rng = np.random.default_rng(4)
    lib = tmp_path / "lib"
    lib.mkdir()
    for name, n in (("a_roughness", 32), ("b_basecolor", 32), ("c_normal", 32),
                    ("d_basecolor", 64)):
        Image.fromarray(rng.integers(0, 256, (n, n, 3), dtype=np.uint8)).save(lib / f"{name}.png")
    items, _ = folder_items(lib)
    seen = []
    process_textures(items, 1, seen.append, CPU, output_dir=tmp_path / "o", use_cache=False)
    assert [(str(r.role), r.width) for r in seen] == [
        ("color", 64), ("normal", 32), ("color", 32), ("mask", 32)]
    records = []
    run_batch(lib, tmp_path / "batch", texture_options=CPU, use_cache=False, jobs=1,
              progress=records.append)
    assert [r["name"] for r in records] == ["d_basecolor", "c_normal", "b_basecolor",
                                            "a_roughness"]
