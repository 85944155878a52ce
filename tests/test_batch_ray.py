"""``iblkit batch --executor ray`` against a real 2-CPU Ray cluster on loopback (issue 17).

The head, its workers and the drivers run in a private network and PID namespace with only
``lo`` (Ray would otherwise register the machine's external address), started by
tests/ray_scenarios.py; a batch of 22 items plus a corrupt one must equal the local
executor's products byte for byte while a bake actor and a texture worker are SIGKILLed
mid-item, and two batches sharing a cache folder at once must both come out whole. Textures
on the GPU encoder (`--encoder gpu`, lavapipe) run in chunks on two actors sharing each
actor's batcher, with the local executor's bytes, also when an actor is SIGKILLed mid-chunk.
Last, a second node joins and is SIGKILLed whole (its own PID namespace) with a bake and a
texture mid-item on it: the texture is retried on the head, the bakes, which no node left
can run, are reported as lost with that node, and the batch ends on its own. Then a fresh
head's gcs_server and raylet (or its gcs_server alone: the driver's raylet lives on, as on a
worker node whose head vanished) are SIGKILLed with a bake and a texture held on it: the
unfinished items are reported with the head's address, the finished ones stay placed, and
the batch ends.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from batch_data import (
    BAKE_FLAGS,
    TEXTURE_ROLES,
    make_library,
    make_textures,
    product_bytes,
    recipe,
)
from testenv import in_ci

HERE = Path(__file__).resolve().parent
#: The texture options of `iblkit batch --encoder gpu --preset fast` (the CLI's defaults).
GPU_TEXTURES = {"preset": "fast", "normal_y": "keep", "zstd": None, "format": "auto",
                "max_size": None, "mips": True, "encoder": "gpu"}
#: Tiny textures for the GPU scenarios: GPU BC7 on lavapipe is slow.
GPU_SIZES = (16, 32, 64, 16, 32, 64, 16, 32)


def _need_ray() -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        why = "Ray is not installed (pip install -e '.[ray]')"
        if in_ci():
            pytest.fail(why, pytrace=False)
        pytest.skip(why)


def _namespace_ok() -> str | None:
    """None when a private network + PID namespace can be made, else why not."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs unshare and ip (util-linux, iproute2)"
    probe = subprocess.run(["unshare", "-n", "-p", "-m", "-f", "--mount-proc", "--kill-child",
                            "sh", "-c", "ip link set lo up && ip -o addr show"],
                           capture_output=True, text=True, timeout=30)
    if probe.returncode != 0:
        return f"cannot make a private network namespace: {probe.stderr.strip()[:200]}"
    if any(" lo " not in f" {ln.split()[1]} " for ln in probe.stdout.splitlines()):
        return "the namespace has interfaces other than lo"
    return None


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    _need_ray()
    why = _namespace_ok()
    if why:
        pytest.skip(f"Ray cluster tests need loopback-only networking: {why}")
    work = tmp_path_factory.mktemp("ray")
    lib = make_library(work / "lib", envs=6, textures=16)
    (lib / "corrupt.exr").write_bytes(b"\x76\x2f\x31\x01" + b"\0" * 64)  # EXR magic, no body
    node_loss_items = ["sky00.exr", "sky01.exr",
                       *(f"mat{i:02d}_{TEXTURE_ROLES[i % 4]}.png" for i in range(8))]
    head_loss_items = ["sky00.exr", "sky01.exr",
                       *(f"mat{i:02d}_{TEXTURE_ROLES[i % 4]}.png" for i in range(6))]
    gpu_lib = make_textures(work / "gpu-lib", GPU_SIZES)
    (work / "plan.json").write_text(json.dumps({"library": str(lib), "flags": BAKE_FLAGS,
                                                "gpu_library": str(gpu_lib),
                                                "node_loss_items": node_loss_items,
                                                "head_loss_items": head_loss_items}))
    # no exec: sh stays the namespace's PID 1 and reaps Ray's orphaned daemons as they die
    # (`ray stop` would otherwise wait out its 16 s grace period on their zombies)
    subprocess.run(["unshare", "-n", "-p", "-m", "-f", "--mount-proc", "--kill-child", "sh",
                    "-c", 'ip link set lo up && "$0" "$1" "$2"', sys.executable,
                    str(HERE / "ray_scenarios.py"), str(work)], timeout=600, check=False)
    results = json.loads((work / "results.json").read_text())
    assert results["start"]["rc"] == 0, results["start"]["stderr"]
    assert results["node_address"] == "127.0.0.1"
    # the reference: the local executor, its own cold cache
    from iblkit.batch import run_batch

    local = run_batch(lib, work / "out-local", recipe=recipe())
    run_batch(gpu_lib, work / "out-gpu-local", texture_options=GPU_TEXTURES, use_cache=False)
    return {"work": work, "results": results, "local": local,
            "want": product_bytes(work / "out-local"),
            "gpu_want": product_bytes(work / "out-gpu-local")}


def _report(run: dict) -> dict:
    assert run["rc"] == 1, run["stderr"]  # the corrupt item fails, the rest finish
    return json.loads(run["stdout"])


def _check_batch(run: dict, out: Path, want: dict) -> dict:
    report = _report(run)
    assert report["summary"]["items"] == 23 and report["summary"]["failed"] == 1
    (bad,) = report_failed = [r for r in report["items"] if r["error"]]
    assert bad["name"] == "corrupt" and "corrupt.exr" in bad["error"], report_failed
    assert product_bytes(out) == want
    leftovers = [p.name for p in out.rglob("*") if p.name.startswith(".")]
    assert leftovers == []  # no staging folder, marker or temporary file
    return report


def test_local_reference_is_complete(runs):
    assert len(runs["want"]) == 6 * 5 + 16
    assert runs["local"].summary()["failed"] == 1


def test_killed_workers_are_survived_with_identical_bytes(runs):
    work = runs["work"]
    assert (work / "killed-env").exists() and (work / "killed-texture").exists()
    report = _check_batch(runs["results"]["killed"], work / "out-killed", runs["want"])
    assert report["executor"] == "ray"
    assert not any(r["cache_hit"] for r in report["items"])  # --no-cache: all rebuilt


def test_two_batches_sharing_a_cache_stay_consistent(runs):
    work = runs["work"]
    for k, run in enumerate(runs["results"]["shared"], 1):
        _check_batch(run, work / f"out-shared{k}", runs["want"])
    cache = work / "ray-cache"
    entries = [p for p in cache.rglob("*") if p.is_file()]
    assert entries and not [p for p in entries if p.name.endswith(".tmp")]
    # every cached texture is one whole file equal to a product of the batch
    products = set(runs["want"].values())
    ktx2 = [p for p in entries if p.suffix == ".ktx2"]
    assert ktx2 and all(p.read_bytes() in products for p in ktx2)


def test_an_item_past_its_deadline_is_reported_not_awaited(runs):
    run = runs["results"]["timeout"]
    assert run["rc"] == 1 and run["seconds"] < 60, run["stderr"]
    report = json.loads(run["stdout"])
    (bake,) = [r for r in report["items"] if r["kind"] == "env"]
    assert bake["error"].endswith("no result after 0.5 s (its node may be gone)")
    assert bake["outputs"] == [] and not (runs["work"] / "out-t" / "env").exists()


@pytest.mark.parametrize("tag", ["gpu", "gpu_killed"])
def test_gpu_textures_run_in_chunks_on_the_actors_with_the_local_bytes(runs, tag):
    """`--encoder gpu`: the textures go to the two actors in chunks sharing each actor's
    batcher, with the local executor's bytes; with an actor SIGKILLed mid-chunk too."""
    run = runs["results"][tag]
    assert run["rc"] == 0, run["stderr"]
    out = runs["work"] / f"out-{tag.replace('_', '-')}"
    assert len(runs["gpu_want"]) == len(GPU_SIZES) and product_bytes(out) == runs["gpu_want"]
    assert [p.name for p in out.rglob("*") if p.name.startswith(".")] == []
    items = json.loads(run["stdout"])["items"]
    chunks = {r["chunk"]["id"]: r["chunk"] for r in items}
    # one record per item, from the chunk that finished it
    assert len(items) == len(GPU_SIZES) == sum(c["items"] for c in chunks.values())
    gpu = [r for r in items if r["adapter"] != "cpu"]  # all, the roughness maps' BC4 too
    assert len(gpu) == len(GPU_SIZES) and all(r["encoder"].startswith("iblkit-gpu-bc") and
                                 r["adapter"].startswith("llvmpipe") for r in gpu), gpu
    if tag == "gpu":
        # each chunk an even share of what is queued over the pool of 2: 8, 4, 2, 1 left
        assert [chunks[k]["items"] for k in sorted(chunks)] == [4, 2, 1, 1], chunks
        # shared submissions: fewer than the textures they encoded (on a fresh actor the
        # BC7 textures of a chunk at least wait for one pipeline compile together)
        assert sum(c["gpu_submissions"] for c in chunks.values()) < len(gpu), chunks
    else:  # the dead actor's chunk was re-queued whole and re-run in new chunks
        assert run["killed"], run["stderr"]
        assert len({1, 2} & set(chunks)) == 1 and max(chunks) > 2, chunks


def test_a_lost_node_is_reported_and_its_work_retried_on_the_node_left(runs):
    work, run = runs["work"], runs["results"]["node_loss"]
    # a bake (its actor can live only on the second node: the GPU) and a texture were held
    # mid-item there when the node was killed
    assert run["held"] == ["env", "texture"], run
    assert run["rc"] == 1, run["stderr"]
    # ended by noticing the loss, not by the item timeout (1800 s by default)
    assert run["seconds_after_kill"] < 60, run
    report = json.loads(run["stdout"])
    items = {r["name"]: r for r in report["items"]}
    assert len(items) == 10
    for name in ("sky00", "sky01"):  # held on the lost node, queued behind it
        error = items[name]["error"]
        assert re.fullmatch(rf".*{name}\.exr: node 127\.0\.0\.1 \([0-9a-f]{{8}}\) was lost "
                            r"and no node left can run a bake \(1 CPU, 1 GPU\)", error), error
        assert items[name]["outputs"] == []
    textures = [r for r in items.values() if r["kind"] != "env"]
    assert len(textures) == 8 and not [r["error"] for r in textures if r["error"]]
    # the held texture came from its retry on the head: same bytes as the local executor
    out = work / "out-node"
    want = {k: v for k, v in runs["want"].items()
            if k.startswith("textures/") and k[9:-5] in items}
    assert len(want) == 8 and product_bytes(out) == want
    assert not (out / "env").exists()
    assert [p.name for p in out.rglob("*") if p.name.startswith(".")] == []
    assert not list((work / "ray-cache").rglob("*.tmp"))


@pytest.mark.parametrize(("tag", "why"), [
    ("head", r"its GCS and the driver's raylet are gone"),  # noticed at once
    ("gcs", r"its GCS did not answer for 10 s"),  # after the grace (ray_head.GRACE_S)
])
def test_a_lost_head_is_reported_and_the_batch_ends(runs, tag, why):
    work, run = runs["work"], runs["results"][f"{tag}_loss"]
    out = work / f"out-{tag}"
    assert run["held"] == ["env", "texture"], run
    assert len(run["placed_before_kill"]) == 5, run
    assert run["rc"] == 1, run["stderr"]
    # ended by noticing the loss, not by Ray ending the driver (60 s) or the item timeout
    assert run["seconds_after_kill"] < 60, run
    report = json.loads(run["stdout"])
    assert json.loads((out / "batch-report.json").read_text())["items"] == report["items"]
    assert report["summary"]["items"] == 8 and report["summary"]["failed"] == 3
    failed = {r["name"]: r for r in report["items"] if r["error"]}
    held_texture = (set(failed) - {"sky00", "sky01"}).pop()
    assert set(failed) == {"sky00", "sky01", held_texture}
    for name, r in failed.items():  # the held bake, the bake queued behind it, the texture
        assert re.fullmatch(rf".*{name}\.(exr|png): not finished: the head node "
                            rf"127\.0\.0\.1:6399 was lost \({why}\)", r["error"]), r
        assert r["outputs"] == []
    stderr_errors = [ln for ln in run["stderr"].splitlines() if ln.startswith("iblkit: error:")]
    assert len(stderr_errors) == 3 and all("the head node 127.0.0.1:6399" in ln
                                           for ln in stderr_errors), run["stderr"]
    # what finished before the loss stays placed, with the local executor's bytes
    done = {r["name"] for r in report["items"] if not r["error"]}
    assert sorted(f"{n}.ktx2" for n in done) == run["placed_before_kill"]
    want = {k: v for k, v in runs["want"].items()
            if k.startswith("textures/") and k[9:-5] in done}
    assert len(want) == 5 and product_bytes(out) == want
    assert not (out / "env").exists()
    assert sorted(p.name for p in out.iterdir()) == ["batch-report.json", "textures"]
    assert [p.name for p in out.rglob("*") if p.name.startswith(".")] == []
