"""Several textures per GPU submission (codecs/gpu_batch.py): the same bytes as one texture at
a time, the texel budget per submission, a failing chain failing alone, and the batch paths
(process_textures, ORM packs, ``iblkit textures``) writing the files they wrote before."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from iblkit.cache import Cache
from iblkit.codecs.bc5_gpu import GpuBc5Encoder, encode_bc5_levels
from iblkit.codecs.bc7_gpu import GpuBc7Encoder, bc7_kernel, encode_bc7_levels, record_bc7
from iblkit.codecs.gpu_batch import GpuBatcher, Kernel
from iblkit.errors import GpuError, InputError, UsageError
from iblkit.texture.batch import TextureItem, process_textures
from iblkit.texture.options import TextureOptions
from iblkit.texture.pack import PackInput, PackJob, run_packs
from iblkit.texture.process import Role


def chain(w: int, h: int, seed: int, alpha: bool = False) -> list[np.ndarray]:
    """Levels down to 1x1 (halving, rounding down), random texels: sizes, not filtering,
    matter here. Odd sizes give partial edge blocks."""
    rng = np.random.default_rng(seed)
    out = []
    while True:
        lv = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
        if not alpha:
            lv[..., 3] = 255
        out.append(lv)
        if w == h == 1:
            return out
        w, h = max(1, w // 2), max(1, h // 2)


def texels(levels: list[np.ndarray]) -> int:
    return sum(lv.shape[0] * lv.shape[1] for lv in levels)


def in_threads(calls: list) -> list:
    """Run each () -> value on its own thread; the values (or the exceptions) in order."""
    out: list = [None] * len(calls)

    def run(i: int) -> None:
        try:
            out[i] = calls[i]()
        except Exception as exc:  # handed to the test
            out[i] = exc

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(calls))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    return out


def wait_queued(batcher: GpuBatcher, want: int) -> None:
    deadline = time.monotonic() + 60
    while batcher.queued_texels < want:
        assert time.monotonic() < deadline, "chains never reached the queue"
        time.sleep(0.01)


def test_chains_share_submissions_and_keep_their_bytes(ctx):
    bc7_fast, bc7_default = GpuBc7Encoder("fast", ctx), GpuBc7Encoder("default", ctx)
    jobs = [  # (encoder, chain): BC7 fast opaque / alpha, BC7 default, BC5, odd sizes
        (bc7_fast, chain(37, 23, 1)),
        (GpuBc5Encoder(ctx), chain(64, 20, 2)),
        (bc7_fast, chain(5, 3, 3, alpha=True)),
        (bc7_default, chain(8, 8, 4)),
        (GpuBc5Encoder(ctx), chain(1, 1, 5)),
    ]
    want = [encode_bc5_levels(ctx, lv) if isinstance(e, GpuBc5Encoder)
            else encode_bc7_levels(ctx, lv, quality=e.quality) for e, lv in jobs]
    seen = []
    with GpuBatcher(4096, ctx=ctx, on_submit=seen.append) as batcher:
        for enc, _ in jobs:
            enc.batcher = batcher
        with batcher.hold():  # queue all five, then let them go out together
            calls = [lambda e=e, lv=lv: e.encode_levels(lv) for e, lv in jobs]
            runner = threading.Thread(target=lambda: got.extend(in_threads(calls)))
            got: list = []
            runner.start()
            wait_queued(batcher, sum(texels(lv) for _, lv in jobs))
        runner.join(120)
    assert got == want
    assert len(seen) == 1 and seen[0].textures == 5 and seen[0].kernels == 3
    assert seen[0].texels == sum(texels(lv) for _, lv in jobs) <= 4096


def test_a_chain_over_the_budget_spans_submissions_within_it(ctx):
    big, small = chain(100, 60, 6), chain(30, 7, 7)  # 7983 texels > the budget
    want = [encode_bc7_levels(ctx, lv, quality="fast") for lv in (big, small)]
    seen = []
    with GpuBatcher(2048, ctx=ctx, on_submit=seen.append, timed=True) as batcher:
        enc = GpuBc7Encoder("fast", ctx, batcher=batcher)
        got = in_threads([lambda: enc.encode_levels(big), lambda: enc.encode_levels(small)])
    assert got == want  # the timestamps' two empty passes change nothing
    assert len(seen) >= 4 and all(s.texels <= 2048 for s in seen)
    if ctx.has("timestamp-query"):
        assert all(s.gpu_ms is not None and s.gpu_ms >= 0 for s in seen)
    # every texel went to the GPU once
    assert sum(s.texels for s in seen) == texels(big) + texels(small)


def test_a_submission_is_counted_before_its_blocks_go_back(ctx):
    # a caller counting the submissions once its encodes return (the Ray actors' chunks)
    # must see each one that carried them: the hook (slow here) runs before the hand-back
    levels = chain(8, 8, 9)
    hooked = threading.Event()

    def slow_hook(_info) -> None:
        time.sleep(0.3)
        hooked.set()

    with GpuBatcher(ctx=ctx, on_submit=slow_hook) as batcher:
        got = GpuBc7Encoder("fast", ctx, batcher=batcher).encode_levels(levels)
        assert hooked.is_set() and len(batcher.submissions) == 1
    assert got == encode_bc7_levels(ctx, levels, quality="fast")


def test_a_failing_chain_fails_alone(ctx):
    def poisoned(levels) -> bool:
        return any(lv.shape[:2] == (13, 11) for lv in levels)

    def record(c, enc, levels, timer):
        if poisoned(levels):
            raise GpuError("test", "this chain does not encode")
        return record_bc7(c, enc, levels, quality="fast", timer=timer)

    kernel = Kernel(("test", "fast"), record)
    good = [chain(9, 7, 8), chain(16, 4, 9)]
    bad = chain(11, 13, 10)
    want = [encode_bc7_levels(ctx, lv, quality="fast") for lv in good]
    with GpuBatcher(ctx=ctx) as batcher:
        with batcher.hold():
            got: list = []
            calls = [lambda lv=lv: batcher.encode(kernel, lv) for lv in (good[0], bad, good[1])]
            runner = threading.Thread(target=lambda: got.extend(in_threads(calls)))
            runner.start()
            wait_queued(batcher, sum(texels(lv) for lv in (*good, bad)))
        runner.join(120)
    assert isinstance(got[1], GpuError) and "does not encode" in str(got[1])
    assert [got[0], got[2]] == want
    # the shared submission failed; then each chain alone: the good ones done
    assert [s.textures for s in batcher.submissions] == [1, 1]


def test_bad_levels_and_budgets_are_usage_errors(ctx):
    with pytest.raises(UsageError, match="at least 16"):
        GpuBatcher(8)
    with GpuBatcher(ctx=ctx) as batcher, pytest.raises(UsageError, match="uint8"):
        batcher.encode(bc7_kernel("fast"), [np.zeros((4, 4, 4), np.float32)])
    with GpuBatcher(64, ctx=ctx) as batcher, pytest.raises(GpuError, match="row of blocks"):
        batcher.encode(bc7_kernel("fast"), [np.zeros((4, 32, 4), np.uint8)])


# --- the batch paths -----------------------------------------------------------------------


def png(path: Path, w: int, h: int, seed: int, channels: int = 3) -> Path:
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    base = np.stack([x * 7, y * 5, (x * y) % 256, 255 - x], -1)[..., :channels]
    img = np.clip(base + rng.integers(0, 24, (h, w, channels)), 0, 255).astype(np.uint8)
    Image.fromarray(img.squeeze()).save(path)
    return path


def sources(folder: Path) -> list[TextureItem]:
    folder.mkdir()
    return [  # BC7_SRGB (alpha), BC7_UNORM, BC5, BC4; odd sizes, levels not multiples of 4
        TextureItem(png(folder / "a_basecolor.png", 37, 22, 1, channels=4), Role.COLOR),
        TextureItem(png(folder / "b_orm.png", 21, 9, 2), Role.LINEAR),
        TextureItem(png(folder / "c_normal.png", 30, 30, 3), Role.NORMAL),
        TextureItem(png(folder / "d_basecolor.png", 6, 5, 4), Role.COLOR),
        TextureItem(png(folder / "e_normal.png", 3, 17, 5), Role.NORMAL),
        TextureItem(png(folder / "f_roughness.png", 13, 11, 6, channels=1), Role.MASK),
        TextureItem(png(folder / "g_ao.png", 9, 4, 7, channels=1), Role.MASK),
    ]


def outputs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_process_textures_batched_writes_the_same_files(tmp_path, ctx):
    items = sources(tmp_path / "src")
    opts = {"options": TextureOptions(preset="fast", encoder="gpu"), "use_cache": False}
    process_textures(items, 2, output_dir=tmp_path / "alone", gpu_batch=False, **opts)
    seen, queued = [], []
    with GpuBatcher(1024, ctx=ctx) as batcher:
        batcher.on_submit = lambda s: (seen.append(s), queued.append(batcher.queued_texels))
        res = process_textures(items, 3, output_dir=tmp_path / "batched", gpu_batch=batcher,
                               **opts)
    assert outputs(tmp_path / "batched") == outputs(tmp_path / "alone")
    assert len(outputs(tmp_path / "alone")) == len(items)
    assert all(s.texels <= 1024 for s in seen)
    chains = [sum(max(1, r.width >> i) * max(1, r.height >> i) for i in range(r.levels))
              for r in res]
    assert sum(s.texels for s in seen) == sum(chains)  # each level encoded once
    assert max(queued) <= max(1024, *chains)  # the queue: the budget, or one larger chain


def test_a_bad_file_in_a_batch_fails_alone(tmp_path, ctx):
    items = sources(tmp_path / "src")
    broken = tmp_path / "src" / "x_basecolor.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n not a png")
    opts = {"options": TextureOptions(preset="fast", encoder="gpu"), "use_cache": False}
    process_textures(items, 2, output_dir=tmp_path / "alone", gpu_batch=False, **opts)
    with pytest.raises(InputError) as err:
        process_textures([*items[:2], TextureItem(broken, Role.COLOR), *items[2:]], 2,
                         output_dir=tmp_path / "batched", **opts)
    assert "x_basecolor.png" in str(err.value)
    # the others finished, byte for byte as alone; nothing for the broken one
    assert outputs(tmp_path / "batched") == outputs(tmp_path / "alone")


def test_packs_share_submissions_and_keep_their_bytes(tmp_path, ctx):
    folder = tmp_path / "src"
    folder.mkdir()
    jobs = [PackJob(f"m{i}_orm", {"occlusion": PackInput(png(folder / f"m{i}_ao.png", w, h, i)),
                                  "roughness": PackInput(png(folder / f"m{i}_r.png", w, h, 9 + i)),
                                  "metallic": None})
            for i, (w, h) in enumerate([(19, 10), (8, 8), (5, 33)])]
    opts = TextureOptions(preset="fast", encoder="gpu")
    run_packs(jobs, 1, opts, gpu_batch=False, output_dir=tmp_path / "alone", use_cache=False)
    seen = []
    with GpuBatcher(ctx=ctx, on_submit=seen.append) as batcher:
        run_packs(jobs, 3, opts, gpu_batch=batcher, output_dir=tmp_path / "batched",
                  use_cache=False)
    assert outputs(tmp_path / "batched") == outputs(tmp_path / "alone")
    assert len(outputs(tmp_path / "alone")) == 3 and 1 <= len(seen) <= 3


def test_cli_textures_on_the_gpu_batch(tmp_path, ctx):
    from iblkit.cli import main

    items = sources(tmp_path / "src")
    process_textures(items, 2, options=TextureOptions(preset="fast", encoder="gpu"),
                     output_dir=tmp_path / "alone", gpu_batch=False, cache=Cache(tmp_path / "c1"))
    rc = main(["textures", str(tmp_path / "src"), "--encoder", "gpu", "--preset", "fast",
               "--no-cache", "--json", "-o", str(tmp_path / "cli")])
    assert rc == 0
    assert outputs(tmp_path / "cli") == outputs(tmp_path / "alone")
