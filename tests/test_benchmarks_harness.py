"""Smoke tests of the benchmark machinery (benchmarks/): statistics, subprocess runs, skips,
time-outs, the record, and the prefilter reference's analytic cases. Nothing here judges a
timing."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import harness  # noqa: E402
from benchmarks.workloads import WORKLOADS, bake, prefilter, select  # noqa: E402

from iblkit.cache import MARKER_NAME, Cache  # noqa: E402
from testenv import SHARED_DATA  # noqa: E402

SUNRISE = SHARED_DATA / "hdri" / "blender_sunrise.exr"
needs_data = pytest.mark.skipif(not SUNRISE.exists(), reason=f"shared data missing: {SUNRISE}")


def test_stats_and_stages():
    assert harness.stats([3.0, 1.0, 2.0, None]) == {"median": 2.0, "min": 1.0, "max": 3.0, "n": 3}
    assert harness.stats([]) is None
    assert harness.gpu_stages({"prefilter[0]": 1.5, "prefilter[12]": 2.0, "bc6h": 4.0}) == {
        "prefilter": 3.5, "bc6h": 4.0}


def test_aggregate_merges_repetitions_by_row():
    reps = [{"rows": [harness.row("a", "iblkit", t, gpu_ms={"x[0]": g, "x[1]": g}, psnr=p,
                                  per_mip={"1": p})]}
            for t, g, p in ((1.0, 2.0, 40.0), (3.0, 4.0, 42.0), (2.0, 3.0, 41.0))]
    (r,) = harness.aggregate(reps)
    assert r["wall_s"] == {"median": 2.0, "min": 1.0, "max": 3.0, "n": 3}
    assert r["gpu_ms"]["x"]["median"] == 6.0
    assert r["gpu_total_ms"]["max"] == 8.0
    assert r["metrics"] == {"psnr": 41.0, "per_mip": {"1": 41.0}}


def test_select_adds_companions_and_respects_quick():
    assert select(None, quick=True) == [w for w in WORKLOADS if WORKLOADS[w].in_quick]
    assert select(None, quick=False) == list(WORKLOADS)
    chosen = select(["prefilter"], quick=True)
    assert chosen[:1] == ["limits"] and {"gltf-ibl-sampler", "prefilter-accuracy"} <= set(chosen)
    assert select(["prefilter"], quick=True, companions=False) == ["prefilter"]
    with pytest.raises(KeyError):
        select(["nope"], quick=True)


def test_missing_data_is_a_skip_with_the_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("IBLKIT_BENCH_DATA", str(tmp_path / "absent"))
    run = harness.launch("alias", harness.Options(quick=True, work=tmp_path), timeout_s=120)
    assert run.result["status"] == "skipped"
    assert "absent" in run.result["reason"]


def test_timeout_kills_the_child(tmp_path):
    run = harness.launch("alias", harness.Options(quick=True, work=tmp_path), timeout_s=0.05)
    assert run.result == {"status": "failed", "error": "timed out after 0 s"}


def test_run_exits_non_zero_and_names_the_failed_workload(tmp_path, capsys, monkeypatch):
    from benchmarks.__main__ import main

    args = ["run", "--only", "alias", "--no-companions", "--repeat", "1", "--out",
            str(tmp_path)]
    assert main([*args, "--timeout", "0.05"]) == 1  # every repetition times out
    err = capsys.readouterr().err
    assert "error: 1 of 1 workload(s) failed: alias (timed out after 0 s)" in err
    # a skip (here: no data) is not a failure
    monkeypatch.setenv("IBLKIT_BENCH_DATA", str(tmp_path / "absent"))
    assert main(args) == 0
    assert "failed" not in capsys.readouterr().err
    # ... unless the run wants its figures
    assert main([*args, "--no-skips"]) == 1
    assert "alias (skipped: " in capsys.readouterr().err


@needs_data
def test_suite_writes_json_and_markdown(tmp_path):
    suite = harness.Suite(names=["alias"], quick=True, repeat=2, out_dir=tmp_path,
                          command="python -m benchmarks run --only alias", log=lambda m: None)
    record = suite.run()
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["workloads"]["alias"]["status"] == "ok"
    (r,) = saved["workloads"]["alias"]["rows"]
    assert r["wall_s"]["n"] == 2 and r["wall_s"]["min"] <= r["wall_s"]["max"]
    assert saved["workloads"]["alias"]["peak_rss_mb"]["median"] > 0
    assert saved["machine"]["cores"] >= 1 and saved["versions"]["numpy"] == np.__version__
    md = (tmp_path / "results.md").read_text()
    assert "| alias | build 1024×512 |" in md and record["command"] in md


def test_reference_of_a_constant_environment_is_that_constant():
    env = np.full((32, 64, 3), 2.5)
    normals = prefilter.cube_dirs(4).reshape(-1, 3)[::7]
    samples = prefilter.sphere_samples(env, 2)
    for alpha in (0.05, 0.3, 1.0):
        got = prefilter.ggx_reference(samples, normals, alpha)
        np.testing.assert_allclose(got, 2.5, rtol=1e-12)


def test_reference_geometry():
    dirs, omega = prefilter.equirect_grid(64, 32)
    assert math.isclose(omega.sum(), 4 * math.pi, rel_tol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, rtol=1e-12)
    # u = 0.5 looks along +X, u = 0.75 along +Z, row 0 is the zenith
    grid = dirs.reshape(32, 64, 3)
    assert grid[16, 32].argmax() == 0 and grid[16, 48].argmax() == 2 and grid[0, 0, 1] > 0.99
    cube = prefilter.cube_dirs(2)
    assert np.all(cube[0, ..., 0] > 0) and np.all(cube[2, ..., 1] > 0)
    assert np.all(cube[5, ..., 2] < 0)
    rng = np.random.default_rng(1)
    env = rng.random((32, 64, 3))
    d4, om4, rad4 = prefilter.sphere_samples(env, 4)
    np.testing.assert_allclose((rad4 * om4[:, None]).sum(0),
                               (env.reshape(-1, 3) * omega[:, None]).sum(0), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(d4, axis=1), 1.0, rtol=1e-12)
    # one bright pixel: its block sits at that pixel's direction, not the block centre
    spot = np.zeros((32, 64, 3))
    spot[9, 21] = 1e4
    d, _, _ = prefilter.sphere_samples(spot, 4)
    assert np.isclose(d[(9 // 4) * 16 + 21 // 4] @ grid[9, 21], 1.0)


def test_reference_of_a_linear_environment_matches_1d_quadrature():
    # L(l) = 1 + l_y: the lobe is symmetric about n, so the result is 1 + n_y E[n.l] with
    # E[n.l] = ∫ D(cos(t/2)) cos²t sin t dt / ∫ D(cos(t/2)) cos t sin t dt over t in [0, π/2]
    alpha = 0.3
    t = np.linspace(0, np.pi / 2, 200_001)
    a2 = alpha * alpha
    d = a2 / (np.pi * ((a2 - 1) * np.cos(t / 2) ** 2 + 1) ** 2)
    w = d * np.cos(t) * np.sin(t)
    mean_cos = np.trapezoid(w * np.cos(t), t) / np.trapezoid(w, t)
    dirs, _ = prefilter.equirect_grid(512, 256)
    env = (1 + dirs[:, 1]).reshape(256, 512, 1).repeat(3, axis=2)
    n = np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    got = prefilter.ggx_reference(prefilter.sphere_samples(env, 1), n, alpha)[:, 0]
    np.testing.assert_allclose(got, 1 + n[:, 1] * mean_cos, atol=1e-4)


def test_upsample_is_bilinear_and_wraps():
    rgb = np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)
    np.testing.assert_array_equal(bake.upsample(rgb, 1), rgb)
    big = bake.upsample(rgb, 2)
    assert big.shape == (4, 8, 3)
    # the first column sits a quarter pixel left of pixel 0: 3/4 of it, 1/4 of the last (wrap)
    np.testing.assert_allclose(big[0, 0], 0.75 * rgb[0, 0] + 0.25 * rgb[0, 3])
    np.testing.assert_allclose(bake.upsample(np.ones((2, 4, 3), np.float32), 4), 1.0)


def test_workloads_do_not_import_the_harness():
    """The harness runs the workloads; they use benchmarks.api, so there is no import circle."""
    import subprocess

    code = ("import sys, benchmarks.workloads, benchmarks.limits, benchmarks.peers; "
            "print('benchmarks.harness' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_cold_caches_start_with_the_machine_level_entries_only(tmp_path):
    from benchmarks.children import MACHINE_CATEGORIES, _carry_machine_caches

    child = tmp_path / "child"
    for cat in (*MACHINE_CATEGORIES, "specular"):
        (child / cat).mkdir(parents=True)
        (child / cat / "k.bin").write_bytes(cat.encode())
    machine = tmp_path / "machine"
    _carry_machine_caches(child, machine)  # after the first child: kept for the next ones
    assert Cache(machine).categories() == sorted(MACHINE_CATEGORIES)
    fresh = tmp_path / "fresh"
    _carry_machine_caches(machine, fresh)  # before a later child: no products
    assert Cache(fresh).categories() == sorted(MACHINE_CATEGORIES)
    assert (fresh / "wgpu-ffi" / "k.bin").read_bytes() == b"wgpu-ffi"


def test_a_cold_cache_with_machine_entries_is_a_cache_iblkit_accepts(tmp_path):
    """The H200 failure: the second repetition's cache held the carried wgpu-ffi folder but
    no marker, and iblkit refused it ("not empty and not an iblkit cache")."""
    from benchmarks.children import _carry_machine_caches

    first = Cache(tmp_path / "first")
    first.put("wgpu-ffi", "k", ".json", b"{}")  # what the first child leaves
    first.put("ibl", "product", ".ktx2", b"x")
    machine, fresh = tmp_path / "machine", tmp_path / "fresh"
    _carry_machine_caches(first.root, machine)
    _carry_machine_caches(machine, fresh)
    assert (fresh / MARKER_NAME).is_file()
    Cache(fresh).put("ibl", "next", ".ktx2", b"y")  # refused before the fix
    assert [e.name for e in Cache(fresh).entries()] == ["next.ktx2", "k.json"]
    _carry_machine_caches(tmp_path / "absent", tmp_path / "nothing")  # nothing to carry
    assert not (tmp_path / "nothing").exists()  # the first child's iblkit makes its root


@needs_data
def test_a_bake_workload_runs_twice(tmp_path):
    """Two repetitions of a bake (tiny recipe): each child gets its own cold cache."""
    suite = harness.Suite(names=["bake-1k"], quick=True, smoke=True, repeat=2,
                          out_dir=tmp_path, compile_bytecode=False, log=lambda m: None)
    entry = suite.run()["workloads"]["bake-1k"]
    assert entry["status"] == "ok", entry.get("error")
    assert [r["rep"] for r in entry["reps"]] == [0, 1]
    (r,) = entry["rows"]
    assert r["wall_s"]["n"] == 2 and r["metrics"]["face"] == 32


@pytest.mark.slow
@needs_data
def test_every_workload_runs_twice_end_to_end(tmp_path):
    """Every workload, twice, at --smoke sizes; the derived steps (run once per run) are
    launched a second time on the same outputs. A skip must name a missing package or data,
    never hide a failure."""
    artifacts = tmp_path / "artifacts"
    suite = harness.Suite(names=list(WORKLOADS), quick=True, smoke=True, repeat=2,
                          out_dir=tmp_path / "out", compile_bytecode=False,
                          artifacts_dir=artifacts, timeout_s=300, log=lambda m: None)
    record = suite.run()
    assert harness.failed_workloads(record) == []
    for name, wl in WORKLOADS.items():
        entry = record["workloads"][name]
        if entry["status"] == "skipped":
            assert any(why in entry["reason"] for why in (
                "not installed", "missing module", "not found (shared data"))
            continue
        assert entry["status"] == "ok"
        if wl.once:
            again = harness.launch(name, harness.Options(quick=True, smoke=True,
                                                         work=tmp_path / name,
                                                         artifacts=artifacts), timeout_s=300)
            assert again.result["status"] == "ok", again.result
        else:
            assert len(entry["reps"]) == 2
    md = (tmp_path / "out" / "results.md").read_text()
    if record["workloads"]["processes"]["status"] == "ok" and any(
            r["system"] == "glTF-IBL-Sampler" for r in record["workloads"]["processes"]["rows"]):
        assert "### Whole processes, same run" in md


def test_a_run_out_of_budget_fails_loudly(tmp_path, capsys):
    from benchmarks.__main__ import main

    args = ["run", "--only", "alias,bake-1k", "--no-companions", "--repeat", "1", "--smoke",
            "--no-compile", "--budget", "0", "--out", str(tmp_path)]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "failed: alias (not run: the run's time budget (0 s) was spent)" in err
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["workloads"]["bake-1k"]["status"] == "failed"


@needs_data
def test_sigterm_saves_the_record_and_exits_124(tmp_path):
    """`timeout` sends SIGTERM: the child is killed, the record says the run was stopped."""
    import signal
    import subprocess
    import time

    proc = subprocess.Popen([sys.executable, "-m", "benchmarks", "run", "--only", "bake-1k",
                             "--no-companions", "--smoke", "--no-compile", "--repeat", "5",
                             "--out", str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "results.json").exists() and time.monotonic() < deadline:
        time.sleep(0.2)  # saved after the environment probe, as the first child starts
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 124, err
    assert "stopped by SIGTERM" in err
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["workloads"]["bake-1k"]["status"] == "failed"
    assert "stopped by SIGTERM" in saved["workloads"]["bake-1k"]["error"]


def test_bytecode_probe_sees_missing_bytecode_and_the_report_says_so(tmp_path, monkeypatch):
    """A cache prefix with no bytecode in it: every probed module counts as without, and
    the report's header warns; the normal environment's probe counts what it finds."""
    from benchmarks import machine, report

    monkeypatch.setenv("PYTHONPYCACHEPREFIX", str(tmp_path / "empty"))
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    probe = machine.bytecode()
    assert probe["modules"] > 20 and probe["without_bytecode"] == probe["modules"]
    assert probe["writes_bytecode"] is False and not (tmp_path / "empty").exists()
    # every package counts, the standard library and numpy as much as iblkit
    assert {"iblkit", "numpy", "wgpu", "json"} <= set(probe["packages_without"])
    record = {"machine": {"cpu": "c", "cores": 2, "ram_gb": 1, "os": "o"}, "versions": {},
              "date": "d", "command": "c", "repeat": 1, "quick": False, "bytecode": probe}
    header = "\n".join(report.header_lines(record))
    assert f"{probe['modules']} of {probe['modules']}" in header
    assert "PYTHONDONTWRITEBYTECODE is set" in header
    record["bytecode"] = {**probe, "without_bytecode": 0}
    assert "Start-up inflated" not in "\n".join(report.header_lines(record))


def test_the_harness_compiles_missing_bytecode_wherever_the_module_lives(tmp_path, monkeypatch):
    from benchmarks import machine

    monkeypatch.setenv("PYTHONPYCACHEPREFIX", str(tmp_path / "prefix"))
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    done = machine.bytecode(compile=True)
    assert done["compiled"] == done["without_before"] == done["modules"]
    assert done["without_bytecode"] == 0 and "numpy" in done["compiled_packages"]
    assert list((tmp_path / "prefix").rglob("*.pyc"))


def test_encoder_check_wants_ispc_on_a_cpu_driver_and_the_kernel_elsewhere():
    from benchmarks.workloads.processes import encoder_verdict

    def runs(kind: str, auto: str, same: bool = True) -> dict:
        h = {"skybox": "a", "prefiltered": "b"}
        return {"auto": {"resolved": auto, "adapter_type": kind, "hashes": h},
                "gpu": {"resolved": "gpu", "adapter_type": kind,
                        "hashes": h if same or auto != "gpu" else {**h, "skybox": "x"}},
                "cpu": {"resolved": "cpu", "adapter_type": kind,
                        "hashes": h if same or auto != "cpu" else {**h, "skybox": "x"}}}

    assert encoder_verdict(runs("CPU", "cpu")) == (True, "cpu")
    assert encoder_verdict(runs("DiscreteGPU", "gpu")) == (True, "gpu")
    assert encoder_verdict(runs("DiscreteGPU", "cpu")) == (False, "gpu")
    assert encoder_verdict(runs("CPU", "cpu", same=False)) == (False, "cpu")


def test_the_benchmarks_have_no_import_circle():
    """No module of benchmarks/ reaches itself through imports, counting those inside
    functions (issue 31 item 5: workloads → peers → children → workloads was one)."""
    import ast

    def name_of(path: Path) -> str:
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    modules = {name_of(p): p for p in (ROOT / "benchmarks").rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                    and node.module.startswith("benchmarks"):
                deps |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                         else node.module for a in node.names}
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("benchmarks")}
        graph[name] = {d for d in deps if d in modules and d != name}
    assert len(graph) > 30 and "benchmarks.procs" in graph
    done: set[str] = set()

    def visit(node: str, path: list[str]) -> None:
        if node in path:
            raise AssertionError("import circle: " + " → ".join([*path[path.index(node):], node]))
        if node in done:
            return
        for dep in sorted(graph[node]):
            visit(dep, [*path, node])
        done.add(node)

    for module in sorted(graph):
        visit(module, [])


def test_paths_for_the_children_are_made_absolute(tmp_path, monkeypatch):
    """--base and --keep-artifacts reach children that run in folders of their own."""
    from benchmarks.__main__ import main

    class Given(Exception):
        pass

    seen: dict = {}

    def suite(**kwargs):
        seen.update(kwargs)
        raise Given

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(harness, "Suite", suite)
    with pytest.raises(Given):
        main(["run", "--only", "alias", "--base", "old/src", "--keep-artifacts", "art",
              "--out", str(tmp_path / "out")])
    assert seen["base"] == tmp_path / "old" / "src"
    assert seen["artifacts_dir"] == tmp_path / "art"


def test_workload_parameters_take_their_defaults_smoke_and_quick_values_unless_given():
    from benchmarks.api import Options, Param, parse_params

    declared = (Param("sizes", "512,1024", "h", smoke="32", quick="256"), Param("bc5", "yes", "h"))
    full, quick, smoke = (Options(quick=q, smoke=s, declared=declared)
                          for q, s in ((False, False), (True, False), (True, True)))
    assert (full.ints("sizes"), quick.ints("sizes"), smoke.ints("sizes")) == (
        [512, 1024], [256], [32])
    given = Options(smoke=True, declared=declared, params=parse_params(["sizes=64, 128",
                                                                         "bc5=no"]))
    assert given.ints("sizes") == [64, 128] and given.flag("bc5") is False
    with pytest.raises(KeyError):
        full.param("absent")
    with pytest.raises(ValueError, match="NAME=VALUE"):
        parse_params(["sizes"])
    with pytest.raises(ValueError, match="yes or no"):
        Options(declared=declared, params={"bc5": "maybe"}).flag("bc5")


def test_a_parameter_no_selected_workload_has_is_refused(capsys):
    from benchmarks.__main__ import main

    assert main(["run", "--only", "alias", "--no-companions", "--param", "sizes=1"]) == 2
    assert "--param sizes: not a parameter of alias" in capsys.readouterr().err


def test_parameters_reach_the_child_and_the_record(tmp_path):
    """``--param`` goes to every repetition's process and into the record's header."""
    suite = harness.Suite(names=["bc6h-speed"], quick=True, smoke=True, repeat=1,
                          out_dir=tmp_path, compile_bytecode=False, log=lambda m: None,
                          params={"size": "8", "quality": "fast", "encodes": "1"})
    record = suite.run()
    entry = record["workloads"]["bc6h-speed"]
    assert entry["status"] == "ok", entry.get("error")
    (r,) = entry["rows"]
    assert r["name"] == "8² × 6, fast, synthetic"
    assert "`size=8`" in (tmp_path / "results.md").read_text()


def test_a_nondeterministic_repetition_fails(tmp_path):
    from benchmarks.api import Options, same_each_repetition

    same_each_repetition(Options(work=tmp_path, rep=0), "x", {"a": "1", "b": "2"})
    same_each_repetition(Options(work=tmp_path, rep=1), "x", {"a": "1", "b": "2"})
    with pytest.raises(RuntimeError, match="repetition 3 wrote other bytes than the first: b"):
        same_each_repetition(Options(work=tmp_path, rep=2), "x", {"a": "1", "b": "3"})


def test_the_gpu_busy_sampler_averages_nvidia_smi_and_is_absent_without_it(tmp_path,
                                                                           monkeypatch):
    # the workers' GPU busy fraction (gpu-batch, batch-textures): nvidia-smi's utilization.gpu
    # over the block; a stand-in prints 20 and 80 in turn
    import time

    from benchmarks.workloads.gpu_textures import _smi_busy

    monkeypatch.setenv("PATH", str(tmp_path))
    got: dict = {}
    with _smi_busy(got):
        time.sleep(0.2)
    assert got == {"smi_busy": None}
    fake = tmp_path / "nvidia-smi"
    fake.write_text("#!/bin/sh\nPATH=/usr/bin:/bin\n"
                    'case "$*" in *loop-ms=100*) ;; *) exit 2;; esac\n'
                    "while :; do echo 20; sleep 0.05; echo 80; sleep 0.05; done\n")
    fake.chmod(0o755)
    with _smi_busy(got):
        time.sleep(0.6)
    assert got["smi_busy"] is not None and 0.35 <= got["smi_busy"] <= 0.65


def test_texture_corpus_reports_each_encoders_mean_over_its_lossy_images(monkeypatch):
    """The `BC7 corpus mean` rows (docs/textures.md compares the presets by them): the mean of
    that encoder's per-image RGB PSNR, unrounded, without the images it decodes exactly."""
    import benchmarks.texture_corpus as tc
    from benchmarks.api import Options
    from benchmarks.workloads import materials

    rng = np.random.default_rng(3)

    def noise() -> np.ndarray:  # lossy for every encoder
        return np.dstack([rng.integers(0, 256, (8, 8, 3), dtype=np.uint8),
                          np.full((8, 8, 1), 255, np.uint8)])

    flat = np.full((8, 8, 4), 255, np.uint8)  # exact for any encoder: PSNR inf
    images = [tc.CorpusImage("noise", noise(), False), tc.CorpusImage("flat", flat, False),
              tc.CorpusImage("more noise", noise(), False)]
    monkeypatch.setattr(tc, "shared_pbr", lambda folder, crop=None: [])
    monkeypatch.setattr(tc, "generated", lambda n=256: images)
    monkeypatch.setattr(tc, "normal_cases", lambda n=256: [])
    monkeypatch.setattr(materials, "_pbr", lambda: Path("."))
    opts = Options(smoke=True, declared=materials.CORPUS_PARAMS)
    rows = materials.run_corpus(opts)["rows"]
    per: dict[str, list[float]] = {}
    means = {}
    for r in rows:
        kind, method = r["name"].split(": ", 1)
        if kind == "BC7 corpus mean":
            means[method] = r["metrics"]
        else:
            per.setdefault(method, []).append(r["metrics"]["psnr_rgb"])
    assert means and set(means) == set(per)
    for method, values in per.items():
        assert math.isinf(values[1])  # the flat image
        lossy = [v for v in values if math.isfinite(v)]
        assert means[method]["images"] == len(lossy) == 2
        assert means[method]["psnr_rgb_mean"] == f"{np.mean(lossy):.4f}"
