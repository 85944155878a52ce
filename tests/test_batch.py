"""``iblkit batch`` parts: SPEC forms, distinct names, glTF roles, a worker without the shared
folders, Ray not installed. The command's runs (same bytes as one bake / one texture at a time,
a bad item among good ones, resume from the cache, nothing half-written) are in test_cli.py."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from batch_data import hold_until_queued, library_with_strays, make_library, product_bytes, recipe
from iblkit.batch import run_batch
from iblkit.batch.spec import collect
from iblkit.errors import InputError, UsageError


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    return library_with_strays(tmp_path_factory.mktemp("lib"))


def test_spec_forms_name_the_same_items(library, tmp_path):
    names = {f.name for f in library.iterdir() if f.suffix in (".exr", ".png")}
    listed = tmp_path / "list.txt"
    listed.write_text("# a comment\n" + "\n".join(str(library / n) for n in sorted(names)))
    as_json = tmp_path / "list.json"
    as_json.write_text(json.dumps(sorted(str(library / n) for n in names)))
    forms = [library, str(library / "*"), listed, as_json]
    found = [sorted(it.path.name for it in collect(s, tmp_path / "s")[0]) for s in forms]
    assert found[0] == sorted(names)
    assert all(f == found[0] for f in found)


def test_same_stem_twice_gets_distinct_names(library, tmp_path):
    listed = tmp_path / "list.txt"
    other = make_library(tmp_path / "other", envs=1, textures=1)
    listed.write_text(f"{library / 'sky00.exr'}\n{other / 'sky00.exr'}\n"
                      f"{library / 'mat00_basecolor.png'}\n{other / 'mat00_basecolor.png'}\n")
    items, _ = collect(listed, tmp_path / "s")
    assert [it.name for it in items] == ["sky00", "sky00_2", "mat00_basecolor",
                                         "mat00_basecolor_color"]


def test_gltf_spec_uses_material_roles(tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=2)
    gltf = {"asset": {"version": "2.0"},
            "images": [{"uri": "mat00_basecolor.png"}, {"uri": "mat01_normal.png"}],
            "textures": [{"source": 0}, {"source": 1}],
            "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 1}},
                           "normalTexture": {"index": 0}}]}
    (lib / "asset.gltf").write_text(json.dumps(gltf))
    items, _ = collect(lib / "asset.gltf", tmp_path / "s")
    # the slots decide, not the (misleading) file names
    assert {it.path.name: it.role for it in items} == {"mat00_basecolor.png": "normal",
                                                       "mat01_normal.png": "color"}


def test_worker_without_shared_folders_ships_bytes(tmp_path):
    """A worker that sees neither the input nor the output folder (another node without the
    shared filesystem) gets the input from the driver and returns the files it made; the
    driver places them: the same bytes as a worker on the shared folder."""
    from dataclasses import replace

    from iblkit.batch.work import Task, output_rel, place_files, run_task
    from iblkit.cache import content_hash

    lib = make_library(tmp_path / "lib", envs=1, textures=1)
    items, _ = collect(lib, tmp_path / "s")
    shared, alone = tmp_path / "shared", tmp_path / "alone"
    for out in (shared, alone):
        out.mkdir()
    (shared / ".m").write_bytes(b"")
    for item in items:
        data = item.path.read_bytes()
        task = Task(item, str(shared), ".m", ".st", recipe(), {}, True, content_hash(data))
        assert run_task(task)["files"] is None  # placed by the worker itself
        gone = replace(item, path=tmp_path / "elsewhere" / item.path.name)
        remote = replace(task, item=gone, out_dir=str(alone))
        result = run_task(remote, fetch=lambda d=data: d)
        assert result["record"]["error"] is None and result["record"]["input_shipped"]
        assert not (alone / output_rel(item)).exists()
        place_files(result["files"], alone, ".st", output_rel(item))
        # without a way to fetch, the item fails on its own, with a reason
        lost = run_task(replace(remote, use_cache=False))["record"]["error"]
        assert "not readable on this worker" in lost
    (shared / ".m").unlink()
    assert product_bytes(alone) == product_bytes(shared) and len(product_bytes(alone)) == 6


def test_ray_executor_without_ray_is_one_clear_error(monkeypatch):
    from iblkit.batch.ray_exec import run_ray
    from iblkit.errors import UsageError

    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    with pytest.raises(UsageError, match=r"Ray is not installed; pip install 'iblkit\[ray\]'"):
        run_ray([], lambda i, r: None)


def test_local_batch_shares_gpu_submissions_with_the_same_bytes(ctx, tmp_path):
    """The local executor's textures on the GPU encoders share one batcher: all six textures
    (BC7 sRGB and linear, BC5, BC4) go out in one submission, and the files equal those of
    one submission per texture."""
    from iblkit.batch import run_batch
    from iblkit.codecs.bc5_gpu import GpuBc4Encoder, GpuBc5Encoder
    from iblkit.codecs.bc7_gpu import GpuBc7Encoder
    from iblkit.codecs.gpu_batch import GpuBatcher

    lib = make_library(tmp_path / "lib", envs=0, textures=6, size=16)
    opts = {"encoder": "gpu", "preset": "fast"}
    alone = run_batch(lib, tmp_path / "alone", texture_options=opts, use_cache=False,
                      jobs=6, gpu_batch=False)
    assert not alone.failed, alone.failed
    chain = sum((16 >> i) ** 2 for i in range(5))  # 16² .. 1²
    gpu_textures = 6
    seen = []
    with GpuBatcher(ctx=ctx, on_submit=seen.append) as batcher:
        holder = hold_until_queued(batcher, gpu_textures * chain)
        shared = run_batch(lib, tmp_path / "shared", texture_options=opts, use_cache=False,
                           jobs=6, gpu_batch=batcher)
        holder.join()
    assert not shared.failed, shared.failed
    assert product_bytes(tmp_path / "shared") == product_bytes(tmp_path / "alone")
    assert len(product_bytes(tmp_path / "shared")) == 6
    assert len(seen) == 1 < gpu_textures and seen[0].textures == gpu_textures
    assert seen[0].texels == gpu_textures * chain  # each level encoded once
    # the records name the encoder that ran, its format and where it ran
    bc7 = GpuBc7Encoder("fast", ctx)
    want = {"basecolor": (f"{bc7.name}@{bc7.version}", "BC7_SRGB_BLOCK", ctx.info.name),
            "normal": (f"{GpuBc5Encoder.name}@{GpuBc5Encoder.version}", "BC5_UNORM_BLOCK",
                       ctx.info.name),
            "roughness": (f"{GpuBc4Encoder.name}@{GpuBc4Encoder.version}", "BC4_UNORM_BLOCK",
                          ctx.info.name),
            "orm": (f"{bc7.name}@{bc7.version}", "BC7_UNORM_BLOCK", ctx.info.name)}
    for report in (alone, shared):
        got = [(r["encoder"], r["format"], r["adapter"]) for r in report.records]
        assert got == [want[r["name"].split("_")[1]] for r in report.records]
        assert len(got) == 6


def test_batch_bakes_engine_targets_into_sub_folders(ctx, tmp_path):
    """``targets``: each environment map's targets in ``env/<name>/<target>/``, listed in the
    record and verified; a worker without the shared folder ships them back the same."""
    from iblkit.batch.work import Task, output_rel, place_files, run_task
    from iblkit.cache import content_hash
    from iblkit.ibl.manifest import verify_bake

    lib = make_library(tmp_path / "lib", envs=1, textures=1)
    report = run_batch(lib, tmp_path / "out", recipe=recipe(), targets="khronos,bevy")
    env = next(r for r in report.records if r["kind"] == "env")
    tex = next(r for r in report.records if r["kind"] == "texture")
    assert env["error"] is None and env["targets"] == ["khronos", "bevy"]
    assert tex["targets"] is None and report.to_dict()["targets"] == ["khronos", "bevy"]
    folder = tmp_path / "out" / "env" / "sky00"
    assert {"env/sky00/manifest.json", "env/sky00/khronos/skybox.ktx2",
            "env/sky00/bevy/sky00_specular_rgb9e5_zstd.ktx2"} <= set(env["outputs"])
    assert all(c.ok for c in verify_bake(folder)) and len(verify_bake(folder)) == 8
    again = run_batch(lib, tmp_path / "again", recipe=recipe(), targets="khronos,bevy")
    assert all(r["cache_hit"] for r in again.records)
    # shipped back by a worker that did not see DIR: the same files, sub-folders kept
    items, _ = collect(lib, tmp_path / "s")
    item = next(i for i in items if i.kind == "env")
    alone = tmp_path / "alone"
    alone.mkdir()
    data = item.path.read_bytes()
    task = Task(replace(item, path=tmp_path / "elsewhere.exr"), str(alone), ".m", ".st",
                recipe(), {}, True, content_hash(data), targets=("khronos", "bevy"))
    result = run_task(task, fetch=lambda: data)
    assert result["record"]["error"] is None
    place_files(result["files"], alone, ".st", output_rel(item))
    assert product_bytes(alone / "env") == product_bytes(tmp_path / "out" / "env")
    for bad in ({"env/sky00/../x": b""}, {"env/sky00/a/b/c": b""}, {"env/other/x": b""}):
        with pytest.raises(InputError):
            place_files(bad, alone, ".st", output_rel(item))


def test_batch_unknown_target_stops_before_any_work(tmp_path):
    lib = make_library(tmp_path / "lib", envs=1, textures=0)
    for bad, match in (("bevy,unity", "khronos"), ("bevy", "sheen")):
        recipe_ = replace(recipe(), sheen=True) if match == "sheen" else recipe()
        with pytest.raises(UsageError, match=match):
            run_batch(lib, tmp_path / "out", recipe=recipe_, targets=bad)
    assert not (tmp_path / "out").exists()

def test_local_bakes_run_two_at_a_time_on_one_context(tmp_path, monkeypatch):
    """The local executor keeps BAKES_IN_FLIGHT bakes going (one waits for the GPU while the
    next loads), never more, and every item is reported once."""
    import threading
    import time

    from iblkit.batch import local
    from iblkit.batch.spec import BatchItem
    from iblkit.batch.work import Task

    running, peak, lock = [0], [0], threading.Lock()

    def fake_task(task, **kwargs):
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        time.sleep(0.05)
        with lock:
            running[0] -= 1
        return {"record": {"name": task.item.name}}

    monkeypatch.setattr(local, "run_task", fake_task)
    tasks = [Task(BatchItem("env", tmp_path / f"m{i}.exr", f"m{i}", f"m{i}.exr"),
                  str(tmp_path), "marker", "staging") for i in range(6)]
    seen: list[int] = []
    local.run_local(tasks, lambda i, record: seen.append(i))
    assert sorted(seen) == list(range(6))
    assert peak[0] == local.BAKES_IN_FLIGHT
