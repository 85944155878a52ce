"""GPU textures on the Ray executor without Ray (batch/chunks.py, issue 17): which textures
go to the actors, how the driver cuts chunks, and an actor's chunks sharing one batcher for
its life with the bytes of one submission per texture. tests/test_ray_faults.py covers the
driver's handling of chunks, tests/test_batch_ray.py a real cluster."""

from __future__ import annotations

from collections import deque

import pytest

from batch_data import hold_until_queued, make_library, product_bytes
from iblkit.batch.chunks import (
    CHUNK_BYTES,
    CHUNK_ITEMS,
    ChunkRunner,
    chunk_deadline,
    take_chunk,
    textures_on_actors,
)
from iblkit.batch.spec import collect
from iblkit.batch.work import Task
from iblkit.texture.options import TextureOptions

MB = 1 << 20


@pytest.mark.parametrize(("encoder", "preset", "gpus", "want"), [
    ("gpu", "fast", 0, True),  # asked for: the actors encode on whatever device they hold
    ("gpu", "best", 2, True),
    ("auto", "default", 1, True),  # auto and GPUs in the cluster: the actors hold them
    ("auto", "default", 0.25, True),
    ("auto", "default", 0, False),  # auto without GPUs resolves to the CPU encoders
    ("auto", "ispc-basic", 1, False),  # a preset without a GPU form
    ("cpu", "fast", 4, False),
])
def test_textures_go_to_the_actors_on_a_gpu_encoder_only(encoder, preset, gpus, want):
    assert textures_on_actors(TextureOptions(encoder=encoder, preset=preset), gpus) is want


def test_textures_on_actors_defaults_as_the_cli():
    # no options: auto and the default preset, as `iblkit batch` without flags
    assert textures_on_actors(TextureOptions(), 1) and not textures_on_actors(TextureOptions(), 0)


def _take_all(sizes: list[int], actors: int) -> list[list[int]]:
    queue = deque(range(len(sizes)))
    chunks = []
    while queue:
        chunks.append(take_chunk(queue, sizes.__getitem__, actors))
    return chunks


def test_chunks_take_at_most_the_item_limit_then_even_shares():
    chunks = _take_all([MB] * 21, actors=2)
    assert [len(c) for c in chunks] == [CHUNK_ITEMS, 7, 3, 2, 1]
    assert [i for c in chunks for i in c] == list(range(21))  # every item once, in order
    assert [len(c) for c in _take_all([MB] * 10, actors=4)] == [3, 2, 2, 1, 1, 1]
    assert [len(c) for c in _take_all([MB] * 3, actors=1)] == [3]


def test_chunks_stay_within_the_byte_budget_and_an_oversized_item_goes_alone():
    big, quarter = CHUNK_BYTES + 1, CHUNK_BYTES // 4
    chunks = _take_all([quarter] * 5 + [big, quarter, 0, 0], actors=1)
    assert chunks == [[0, 1, 2, 3], [4], [5], [6, 7, 8]]


def test_a_chunk_deadline_is_one_item_timeout_per_round_of_threads():
    assert [chunk_deadline(n, 10.0) for n in (1, 4, 5, 8, 9)] == [10, 10, 20, 20, 30]


def _tasks(lib, out, opts) -> list[Task]:
    out.mkdir(parents=True)
    (out / ".marker").write_bytes(b"")  # the worker sees the output folder: it places
    items, _ = collect(lib, out / ".staging" / "in")
    return [Task(it, str(out), ".marker", ".staging", None, dict(opts), use_cache=False)
            for it in items]


def test_an_actors_chunks_share_one_batcher_with_the_bytes_of_unshared_runs(ctx, tmp_path):
    from iblkit.batch.local import run_local
    from iblkit.codecs.gpu_batch import GpuBatcher

    lib = make_library(tmp_path / "lib", envs=0, textures=6, size=16)
    opts = {"encoder": "gpu", "preset": "fast"}
    alone = _tasks(lib, tmp_path / "alone", opts)  # one submission per texture
    run_local(alone, lambda i, r: None, jobs=2, gpu_batch=False)
    seen, made = [], []
    batcher = GpuBatcher(ctx=ctx, on_submit=seen.append)
    runner = ChunkRunner(lambda: made.append(batcher) or batcher)
    tasks = _tasks(lib, tmp_path / "chunks", opts)
    chain = sum((16 >> i) ** 2 for i in range(5))  # 16² .. 1²
    results = []
    # chunk 1: basecolor, normal, roughness (BC4), orm; chunk 2: the next two
    for part, gpu_textures in ((tasks[:4], 4), (tasks[4:], 2)):
        holder = hold_until_queued(batcher, gpu_textures * chain)  # all in one submission
        out = runner.run(part, [None] * len(part))
        holder.join()
        assert out["gpu_submissions"] == 1 < gpu_textures  # this chunk's alone
        results += out["results"]
    batcher.close()
    assert made == [batcher]  # made once, on the first chunk, kept for the second
    assert [s.textures for s in seen] == [4, 2]
    records = [r["record"] for r in results]
    assert [r["error"] for r in records] == [None] * 6
    assert [r["adapter"] for r in records] == [ctx.info.name] * 6
    assert all(r["encoder"].startswith("iblkit-gpu-") for r in records)
    assert product_bytes(tmp_path / "chunks" / "textures") == product_bytes(
        tmp_path / "alone" / "textures")
    assert len(product_bytes(tmp_path / "chunks" / "textures")) == 6


def test_a_cpu_chunk_makes_no_batcher(tmp_path):
    lib = make_library(tmp_path / "lib", envs=0, textures=2, size=16)
    runner = ChunkRunner(lambda: pytest.fail("a batcher for the CPU encoders"))
    out = runner.run(_tasks(lib, tmp_path / "o", {"encoder": "cpu", "preset": "fast"}),
                     [None, None])
    assert out["gpu_submissions"] is None
    assert [r["record"]["adapter"] for r in out["results"]] == ["cpu", "cpu"]
    assert [r["record"]["error"] for r in out["results"]] == [None, None]
