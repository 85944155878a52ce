"""The device layer: adapter choice, face-direction convention, dispatch splitting, timing."""

from __future__ import annotations

import numpy as np
import pytest

from iblkit.errors import GpuError
from iblkit.gpu import get_context, list_adapters, split_workgroups
from iblkit.gpu.device import GpuContext
from iblkit.gpu.kernels import PassTimer, record_pass, shader_source, storage_chunks
from iblkit.gpu.resources import bind, empty_buffer, read_buffer, uniform_from


def reference_face_directions(n: int) -> np.ndarray:
    """float64 directions of every texel centre, from the Vulkan major-axis table."""
    c = (np.arange(n) + 0.5) / n
    s = 2 * c[None, :] - 1  # column
    t = 2 * c[:, None] - 1  # row
    s, t = np.broadcast_arrays(s, t)
    one = np.ones_like(s)
    faces = [
        (one, -t, -s),  # +X
        (-one, -t, s),  # -X
        (s, one, t),  # +Y
        (s, -one, -t),  # -Y
        (s, -t, one),  # +Z
        (-s, -t, -one),  # -Z
    ]
    d = np.stack([np.stack(f, axis=-1) for f in faces])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def run_face_directions(ctx, n: int) -> np.ndarray:
    pipe = ctx.pipeline("face_directions")
    out = empty_buffer(ctx, 6 * n * n * 16)
    group = bind(ctx, pipe, {0: uniform_from(ctx, n, 0, 0, 0), 1: out})
    enc = ctx.device.create_command_encoder()
    record_pass(enc, pipe, group, (-(-n // 8), -(-n // 8), 6))
    ctx.queue.submit([enc.finish()])
    return np.frombuffer(read_buffer(ctx, out), np.float32).reshape(6, n, n, 4)[..., :3]


@pytest.mark.parametrize("n", [1, 5, 16])
def test_face_directions_match_float64_reference(ctx, n):
    got = run_face_directions(ctx, n)
    np.testing.assert_allclose(got, reference_face_directions(n), atol=2e-6)


def test_face_centres_point_along_axes(ctx):
    got = run_face_directions(ctx, 1)[:, 0, 0]
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    np.testing.assert_allclose(got, axes, atol=1e-6)


def test_dispatch_split_beyond_65535_workgroups(ctx):
    count = 70_001
    dims = split_workgroups(count)
    assert max(dims) <= 65535 and dims[0] * dims[1] * dims[2] >= count
    pipe = ctx.pipeline("linear_ids")
    out = empty_buffer(ctx, (count + 64) * 4)
    group = bind(ctx, pipe, {0: uniform_from(ctx, count, 0, 0, 0), 1: out})
    enc = ctx.device.create_command_encoder()
    record_pass(enc, pipe, group, dims)
    ctx.queue.submit([enc.finish()])
    got = np.frombuffer(read_buffer(ctx, out), np.uint32)
    np.testing.assert_array_equal(got[:count], np.arange(1, count + 1))
    assert not got[count:].any(), "a workgroup past the count wrote"


@pytest.mark.parametrize("count", [1, 65535, 65536, 65535 * 65535 + 1])
def test_split_workgroups_covers_exactly(count):
    x, y, z = split_workgroups(count)
    assert max(x, y, z) <= 65535
    assert x * y * z >= count
    assert x * y * (z - 1) < count  # no wasted layer of groups


def test_storage_chunks_respect_binding_limit_and_alignment():
    chunks = storage_chunks(total_items=1_000_003, item_bytes=16, max_binding=128 << 20)
    assert sum(n for _, n in chunks) == 1_000_003
    chunks = storage_chunks(total_items=10_000_000, item_bytes=12, max_binding=1 << 20)
    for first, n in chunks:
        assert (first * 12) % 256 == 0
        assert n * 12 <= 1 << 20
    assert sum(n for _, n in chunks) == 10_000_000


def test_include_expands_common_once():
    src = shader_source("face_directions")
    assert "//!include" not in src
    assert src.count("fn cube_face_dir(") == 1


def test_unknown_adapter_name_is_a_clear_error():
    with pytest.raises(GpuError) as err:
        GpuContext("no-such-gpu-xyz")
    msg = str(err.value)
    assert "no-such-gpu-xyz" in msg and "no adapter matches" in msg and "available:" in msg


def test_cpu_spec_picks_a_cpu_adapter():
    if not any(a.adapter_type == "CPU" for a in list_adapters()):
        pytest.skip("no CPU adapter on this machine")
    assert get_context("cpu").info.adapter_type == "CPU"


def test_context_reports_adapter_and_features(ctx):
    report = ctx.describe()
    assert report["adapter"]["name"]
    assert set(report["features_used"]) <= set(report["features_available"])
    assert report["limits"]["max-compute-workgroups-per-dimension"] >= 65535


def test_pass_timer_measures_a_pass(ctx):
    timer = PassTimer(ctx)
    if not timer.gpu_timed:
        pytest.skip("adapter has no timestamp queries")
    pipe = ctx.pipeline("face_directions")
    out = empty_buffer(ctx, 6 * 64 * 64 * 16)
    group = bind(ctx, pipe, {0: uniform_from(ctx, 64, 0, 0, 0), 1: out})
    enc = ctx.device.create_command_encoder()
    cp = enc.begin_compute_pass(timestamp_writes=timer.writes("dirs"))
    cp.set_pipeline(pipe)
    cp.set_bind_group(0, group)
    cp.dispatch_workgroups(8, 8, 6)
    cp.end()
    timer.resolve(enc)
    ctx.queue.submit([enc.finish()])
    ms = timer.results()
    assert set(ms) == {"dirs"} and 0.0 < ms["dirs"] < 60_000.0


def test_pipeline_cache_shares_one_pipeline_across_threads(ctx):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda _: ctx.pipeline("linear_ids"), range(8)))
    assert all(p is got[0] for p in got)
    ctx.warm([("face_directions", "main", {})])
    assert ctx.pipeline("face_directions") is ctx.pipeline("face_directions")


def test_failed_compile_is_not_cached(ctx):
    for _ in range(2):  # the second call must try again, not return a poisoned entry
        with pytest.raises(FileNotFoundError):
            ctx.pipeline("no_such_shader")
