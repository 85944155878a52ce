"""The bake's timings account for its whole wall time: stages, start-up, background threads."""

from __future__ import annotations

import json
import os
import threading
import time

import numpy as np
import pytest

from helpers import SMALL, write_exr
from iblkit.atomic import atomic_place, atomic_write_bytes
from iblkit.cache import Cache
from iblkit.ibl.bake import BakeRecipe, bake_environment
from iblkit.timing import StageClock, process_age_ms, section


def test_nested_stages_are_counted_once():
    clock = StageClock()
    with clock.active():
        with clock.stage("outer"):
            time.sleep(0.02)
            with section("inner"):
                time.sleep(0.03)
            with section("inner"):
                time.sleep(0.01)
        with section("after"):
            time.sleep(0.01)
    total = clock.elapsed_ms()
    assert set(clock.ms) == {"outer", "inner", "after"}
    assert 38 <= clock.ms["inner"] < 60 and 18 <= clock.ms["outer"] < 38
    assert sum(clock.ms.values()) == pytest.approx(total, abs=2.0)


def test_sections_without_an_active_clock_or_on_other_threads_do_nothing():
    clock = StageClock()
    with section("nobody"):
        pass
    with clock.active():
        t = threading.Thread(target=lambda: section("elsewhere").__enter__())
        t.start()
        t.join()
    assert clock.ms == {}


def test_process_age_is_plausible():
    age = process_age_ms()
    if age is None:
        pytest.skip("no /proc on this platform")
    assert 0 < age < 24 * 3600e3


def _check_accounts_for_the_call(manifest: dict, outside_ms: float, slack_ms: float = 0.0
                                 ) -> dict:
    t = manifest["timings_ms"]
    stages = sum(t["wall"].values())
    assert stages >= 0.95 * t["total_wall"] - slack_ms, (t["wall"], t["total_wall"])
    assert stages <= t["total_wall"] + 0.01  # nothing counted twice
    assert t["unattributed"] == pytest.approx(t["total_wall"] - stages, abs=0.01)
    # total_wall stops just before manifest.json is written (json + fsync): all else is inside
    assert outside_ms - 30 <= t["total_wall"] <= outside_ms
    assert t["startup"]["import_to_call"] > 0
    return t


def test_stages_sum_to_the_bake_call(ctx, tmp_path):
    rng = np.random.default_rng(3)
    env = write_exr(tmp_path / "noise.exr", rng.gamma(0.5, 2.0, (32, 64, 3)).astype(np.float32))
    recipe = BakeRecipe(**{**SMALL.__dict__, "compress": True})
    out = tmp_path / "out"
    t0 = time.perf_counter()
    bake = bake_environment(env, output_dir=out, recipe=recipe, use_cache=False)
    outside = (time.perf_counter() - t0) * 1e3
    t = _check_accounts_for_the_call(bake.manifest, outside)
    for stage in ("hash", "open_gpu", "cache_lookup", "load", "upload", "record", "gpu",
                  "readback", "encode", "write", "alias_wait", "lut_wait", "manifest",
                  "outputs"):
        assert stage in t["wall"], stage
    # the alias table, SH and the BRDF LUT are built (and written) on workers
    assert t["background"]["alias_table"] > 0 and t["background"]["sh"] > 0
    assert t["background"]["brdf_lut"] > 0 and t["background"]["lut_write"] > 0
    assert "brdf_lut" not in t["wall"]
    assert json.loads((out / "manifest.json").read_text())["timings_ms"] == t
    # the outputs are hard links to the cache entries where this filesystem makes them
    probe = atomic_write_bytes(Cache().root / "probe.bin", b"x")
    if atomic_place(probe, tmp_path / "probe.bin") == "link":
        assert all(os.stat(p).st_nlink == 2 for p in bake.paths.values())

    # all products from the cache: a call of a few ms, where a GIL hand-over to the GPU
    # thread (a 5 ms switch interval) can fall between stages, hence the absolute slack
    t0 = time.perf_counter()
    again = bake_environment(env, output_dir=tmp_path / "again", recipe=recipe)
    outside = (time.perf_counter() - t0) * 1e3
    assert all(again.cache_hits.values())
    t = _check_accounts_for_the_call(again.manifest, outside, slack_ms=5.0)
    assert "gpu" not in t["wall"] and "outputs" in t["wall"]


def test_pipeline_compiles_are_reported_and_waits_attributed(tmp_path, monkeypatch):
    import iblkit.gpu
    from iblkit.gpu.device import GpuContext

    fresh = GpuContext(None)  # nothing compiled yet
    slow_compile = fresh._compile

    def compile_slowly(*args):  # a slow driver: the bake's main thread has to wait
        time.sleep(0.3)
        return slow_compile(*args)

    monkeypatch.setattr(fresh, "_compile", compile_slowly)
    monkeypatch.setattr(iblkit.gpu, "get_context", lambda adapter=None: fresh)
    env = write_exr(tmp_path / "c.exr", np.full((32, 64, 3), 0.5, np.float32))
    bake = bake_environment(env, recipe=SMALL, use_cache=False)
    t = bake.manifest["timings_ms"]
    compiled = t["background"]["compile"]
    assert {"equirect_to_cube:main", "prefilter:main", "brdf_lut:main"} <= set(compiled)
    assert all(ms > 0 for ms in compiled.values())
    assert t["wall"].get("pipelines", 0) > 100
    # a second bake in the process compiles nothing and reports no compiles
    again = bake_environment(env, recipe=SMALL, use_cache=False)
    assert again.manifest["timings_ms"]["background"]["compile"] == {}
    assert sum(t["wall"].values()) >= 0.95 * t["total_wall"]


def test_manifest_of_a_fresh_bake_reads_no_product_back(ctx, tmp_path, monkeypatch):
    from iblkit.formats import format_info
    from iblkit.ibl import bake as bake_module
    from iblkit.ibl import products as products_module
    from iblkit.io.ktx2 import read_ktx2

    decoded: list[str] = []
    real = bake_module.decode_ktx2
    for module in (bake_module, products_module):  # every decode the bake could reach
        monkeypatch.setattr(module, "decode_ktx2",
                            lambda data, source="": decoded.append(source) or real(data, source))
    env = write_exr(tmp_path / "c.exr", np.full((32, 64, 3), 0.5, np.float32))
    bake = bake_environment(env, output_dir=tmp_path / "out", recipe=SMALL, use_cache=False)
    assert decoded == []
    for name, entry in bake.manifest["products"].items():
        path = bake.paths[name]
        assert entry["bytes"] == path.stat().st_size
        if name != "alias_table":
            tex = read_ktx2(path)
            assert (entry["format"], entry["width"], entry["height"], entry["faces"],
                    entry["levels"]) == (format_info(tex.vk_format).name, tex.width,
                                         tex.height, tex.face_count, tex.level_count)


def test_a_context_opened_early_reports_its_opening_to_the_next_bake_only(tmp_path,
                                                                          monkeypatch):
    """`iblkit bake` starts opening the GPU before it imports the bake (open_early): the
    first bake reports that opening as its own, a later one does not."""
    from iblkit.gpu import device

    monkeypatch.setattr(device, "_contexts", {})
    monkeypatch.delenv("IBLKIT_ADAPTER", raising=False)
    device.open_early()
    ctx = device.get_context()  # waits for the worker's opening, then shares its context
    assert device.get_context() is ctx and ctx.opened_early
    env = write_exr(tmp_path / "e.exr", np.full((32, 64, 3), 0.5, np.float32))
    first = bake_environment(env, recipe=SMALL, use_cache=False)
    assert set(first.manifest["timings_ms"]["open_gpu"]) == {"wgpu_import",
                                                             "instance_adapters", "device"}
    assert not ctx.opened_early
    again = bake_environment(env, recipe=SMALL, use_cache=False)
    assert again.manifest["timings_ms"]["open_gpu"] == {}


def test_the_bake_command_line_loads_no_gpu_layer_before_it_runs():
    """Parsing `iblkit bake` arguments imports neither numpy nor wgpu: `run` opens the GPU
    on a worker first, so the driver's start overlaps the bake's imports."""
    import subprocess
    import sys

    code = ("import sys; from iblkit.cli import build_parser; "
            "build_parser('bake').parse_args(['bake', 'x.exr']); "
            "print(sorted(m for m in ('numpy', 'wgpu', 'iblkit.ibl.bake') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert done.stdout.strip() == "[]"


def test_host_jobs_on_one_worker_or_three_give_the_same_bytes(ctx, tmp_path, monkeypatch):
    """The alias table, SH and LUTs run on three workers on hosts with cores to spare and on
    one (in turn) below HOST_JOB_CORES: the same files, and the LUT built off the bake's
    thread either way."""
    from iblkit import chunked
    from iblkit.ibl import bake as bake_module

    monkeypatch.setattr(chunked, "threads", bake_module.HOST_JOB_CORES)
    assert bake_module.host_job_workers() == 3
    monkeypatch.setattr(chunked, "threads", bake_module.HOST_JOB_CORES - 1)
    assert bake_module.host_job_workers() == 1
    rng = np.random.default_rng(8)
    env = write_exr(tmp_path / "n.exr", rng.gamma(0.5, 2.0, (32, 64, 3)).astype(np.float32))
    files = {}
    for workers in (1, 3):
        monkeypatch.setattr(bake_module, "host_job_workers", lambda w=workers: w)
        bake = bake_environment(env, output_dir=tmp_path / f"w{workers}", recipe=SMALL,
                                use_cache=False, cache=Cache(tmp_path / f"cache{workers}"))
        files[workers] = {n: p.read_bytes() for n, p in bake.paths.items()}
        assert bake.manifest["sh"] is not None and "alias_table" in files[workers]
        assert "brdf_lut" not in bake.manifest["timings_ms"]["wall"]
    assert files[1] == files[3] and len(files[1]) == 5
