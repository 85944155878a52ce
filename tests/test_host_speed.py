"""The texture pipeline's faster host paths give the bits of the straightforward ones.

Lookups replace per-texel formulas (sRGB decode of 8/16-bit codes, BC5 normal rebuild), the
resampler reads strided views for integer reductions instead of gathering, and normals and
angles are written per component. Each is compared here, bit for bit, with the plain numpy
formula it replaces (written out below, not taken from src/), on arrays large and odd-shaped
enough that numpy's vector loops and their tails both run. The stage timings each texture
result carries are checked at the end.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from iblkit.texture import levels as lv
from iblkit.texture import mips, quality, rows
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import process_texture

RNG = np.random.default_rng(7)


def _srgb_decode(c: np.ndarray) -> np.ndarray:
    c = c.astype(np.float32)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_srgb_lookup_is_the_formula(dtype):
    peak = np.iinfo(dtype).max
    codes = RNG.integers(0, peak + 1, (333, 517, 3), dtype=dtype)
    codes[0, :3] = [0, peak, 10]
    want = _srgb_decode(codes.astype(np.float32) / np.float32(peak))
    got = lv.srgb_table(np.dtype(dtype))[codes]
    assert got.dtype == np.float32 and np.array_equal(got.view(np.uint32), want.view(np.uint32))


def test_bc5_normal_lookup_is_the_formula():
    rg = RNG.integers(0, 256, (301, 259, 2), dtype=np.uint8)
    rg[0, 0] = (0, 0)      # |xy| > 1: z clipped to 0
    rg[0, 1] = (128, 128)  # near the centre
    xy = rg.astype(np.float64) / 255.0 * 2.0 - 1.0
    z = np.sqrt(np.clip(1.0 - np.sum(xy * xy, axis=-1, keepdims=True), 0.0, None))
    v = np.concatenate([xy, z], axis=-1)
    want = v / np.linalg.norm(v, axis=-1, keepdims=True)
    assert np.array_equal(quality.decoded_normals(rg), want)


def test_angles_are_the_cross_product_formula():
    a = RNG.normal(size=(70001, 3))
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    b = (a + RNG.normal(scale=1e-3, size=a.shape)).astype(np.float32)
    b[:5] = a[:5]  # zero angles
    b64 = b.astype(np.float64)
    cross = np.linalg.norm(np.cross(a, b64), axis=-1)
    want = np.degrees(np.arctan2(cross, np.sum(a * b64, axis=-1)))
    assert np.array_equal(quality.angle_deg(a, b), want)


def test_angles_from_bc5_rg_are_the_decoded_normals_angles():
    """The quality figures' per-component gather gives the bits of decoding the normals whole
    and measuring the angle (both from the formulas above)."""
    rg = RNG.integers(0, 256, (50001, 2), dtype=np.uint8)
    t = RNG.normal(size=(50001, 3)).astype(np.float32)
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    want = quality.angle_deg(quality.decoded_normals(rg), t)
    assert np.array_equal(quality.decoded_angle_deg(rg, t), want)
    # a level's rows, read through strided views
    rg2 = RNG.integers(0, 256, (40, 60, 3), dtype=np.uint8)[:, ::2, 1:]
    t2 = RNG.normal(size=(40, 30, 4)).astype(np.float32)[..., :3]
    assert np.array_equal(quality.decoded_angle_deg(rg2, t2),
                          quality.angle_deg(quality.decoded_normals(rg2), t2))


def test_normalize_is_the_norm_formula_and_keeps_flat_for_zero():
    v = RNG.normal(size=(129, 77, 3)).astype(np.float32)
    v[3, 4] = 0.0
    v[5, 6] = (1e-20, 0.0, 0.0)
    length = np.linalg.norm(v, axis=2, keepdims=True)
    flat = np.zeros_like(v)
    flat[..., 2] = 1.0
    ok = length > 1e-12
    want = np.where(ok, v / np.where(ok, length, 1.0), flat).astype(np.float32)
    got = mips.normalize(v)
    assert got.dtype == np.float32 and np.array_equal(got, want)
    assert tuple(got[3, 4]) == (0.0, 0.0, 1.0) and tuple(got[5, 6]) == (0.0, 0.0, 1.0)


def _norm_formula(v):
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = length > 1e-12
    flat = np.zeros_like(v)
    flat[..., 2] = 1.0
    return np.where(ok, v / np.where(ok, length, 1.0), flat).astype(np.float32)


@pytest.mark.parametrize("channels", [2, 3, 4])
@pytest.mark.parametrize("flip_y", [False, True])
def test_decoded_normals_are_the_formula(channels, flip_y):
    c = RNG.integers(0, 65536, (67, 45, channels)).astype(np.float32) / np.float32(65535)
    c[0, :3, :2] = 1.0  # |xy| > 1: a rebuilt z is clipped to 0
    c[1, :2, :3] = np.float32(32768 / 65535)  # near zero length
    for has_z in (True, False) if channels >= 3 else (False,):
        xy = c[..., :2] * 2.0 - 1.0
        if flip_y:
            xy[..., 1] = -xy[..., 1]
        z = (c[..., 2:3] * 2.0 - 1.0 if has_z
             else np.sqrt(np.clip(1.0 - np.sum(xy * xy, axis=2, keepdims=True), 0.0, 1.0)))
        want = _norm_formula(np.concatenate([xy, z], axis=2))
        got = mips.decode_normals(c, has_z=has_z, flip_y=flip_y)
        assert got.dtype == np.float32 and np.array_equal(got, want)


def _gathered(img, axis, idx, weights):
    """Output texel i = sum over taps k, in order, of float32 weight times texel idx[i, k]."""
    out = np.zeros((*img.shape[:axis], len(idx), *img.shape[axis + 1 :]), np.float32)
    shape = [1] * img.ndim
    shape[axis] = len(idx)
    for k in range(idx.shape[1]):
        out += weights[:, k].astype(np.float32).reshape(shape) * np.take(img, idx[:, k], axis)
    return out


@pytest.mark.parametrize(("n_in", "n_out"), [(1024, 512), (96, 48), (12, 6), (64, 16),
                                             (7, 3), (100, 37), (5, 10)])
@pytest.mark.parametrize("axis", [0, 1])
def test_resampling_reads_the_taps_of_a_gather(n_in, n_out, axis):
    shape = (n_in, 33, 3) if axis == 0 else (29, n_in, 4)
    img = RNG.normal(size=shape).astype(np.float32)
    kernel = mips.mitchell if n_out < n_in else mips.catmull_rom
    idx, w = rows.axis_weights(n_in, n_out, kernel, mips.KERNEL_SUPPORT)
    got = rows.apply_axis(img, axis, idx, w)
    assert np.array_equal(got, _gathered(img, axis, idx, w))
    if n_in == 2 * n_out and n_out >= 6:  # an integer reduction takes the strided path
        assert rows._strided(idx, w, n_in) is not None


@pytest.mark.parametrize("channels", [1, 3, 4])
@pytest.mark.parametrize(("size", "out"), [((130, 96), (65, 48)), ((37, 50), (18, 25)),
                                           ((20, 12), (33, 12)), ((16, 16), (16, 7))])
def test_resampled_rows_are_the_two_gathers(channels, size, out):
    """Rows resampled band by band (on a channel-planar copy when rows are filtered) give the
    bits of the horizontal then the vertical gather of the whole image."""
    img = RNG.normal(size=(*size, channels)).astype(np.float32)
    (h, w), (oh, ow) = size, out
    want = img
    for axis, n_in, n_out in ((1, w, ow), (0, h, oh)):
        if n_out != n_in:
            kernel = mips.mitchell if n_out < n_in else mips.catmull_rom
            want = _gathered(want, axis, *rows.axis_weights(n_in, n_out, kernel,
                                                            mips.KERNEL_SUPPORT))
    got = mips.resample(img, ow, oh)
    assert got.shape == want.shape and np.array_equal(got, want)


def _image(shape, dtype, has_alpha):
    from iblkit.io.ldr import LdrImage

    peak = np.iinfo(dtype).max
    px = RNG.integers(0, peak + 1, shape, dtype=dtype)
    if has_alpha:
        px[..., -1] = np.where(px[..., -1] > peak // 3, px[..., -1], 0)
    return LdrImage(px, 8 * np.dtype(dtype).itemsize, Path("t.png"), has_alpha, None)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize(("channels", "has_alpha"), [(1, False), (2, True), (3, False),
                                                     (4, True), (4, False)])
def test_base_levels_by_lookup_are_the_float_path(dtype, channels, has_alpha, monkeypatch):
    img = _image((36, 52, channels), dtype, has_alpha)  # 52 x 36: the base is the source
    makers = {
        "color": lambda: lv.color_levels(img, (None, True))[0],
        "color opaque": lambda: lv.color_levels(img, (None, True), keep_alpha=False)[0],
        "linear": lambda: lv.linear_levels(img, (None, True))[0],
        "mask": lambda: lv.mask_levels(img, (None, True)),
    }
    fast = {k: make() for k, make in makers.items()}
    monkeypatch.setattr(lv, "_direct", lambda *args: None)  # every level from its floats
    for name, make in makers.items():
        plain = make()
        assert len(plain) == len(fast[name])
        for a, b in zip(plain, fast[name], strict=True):
            assert a.dtype == b.dtype == np.uint8 and np.array_equal(a, b), name


def test_texture_results_carry_their_stage_times(tmp_path):
    import imagecodecs

    src = tmp_path / "c.png"
    imagecodecs.imwrite(src, RNG.integers(0, 256, (64, 48, 3), dtype=np.uint8))
    opts = TextureOptions(preset="fast", encoder="cpu")
    first = process_texture(src, "color", opts, output_dir=tmp_path / "o")
    assert set(first.stages_ms) == {"lookup", "load", "levels", "encode", "quality", "write"}
    assert set(first.stages_cpu_ms) == set(first.stages_ms)
    assert all(v >= 0 for v in first.stages_ms.values())
    assert sum(first.stages_ms.values()) <= first.seconds * 1e3 + 1.0
    assert first.to_dict()["stages_ms"] == first.stages_ms
    again = process_texture(src, "color", opts, output_dir=tmp_path / "o2")
    assert again.cache_hit and set(again.stages_ms) == {"lookup", "write"}


def test_memory_gate_waits_for_room_but_always_runs_one(monkeypatch):
    import threading
    import time

    from iblkit.io import memory

    monkeypatch.setenv("IBLKIT_MAX_IMAGE_BYTES", "100")
    from iblkit.budget import Budget

    gate = Budget(memory.limit)
    with gate.reserve(500):  # alone: runs even above the limit
        assert gate.held == 500
    peak, lock = [], threading.Lock()

    def work(n: int) -> None:
        with gate.reserve(n):
            with lock:
                peak.append(gate.held)
            time.sleep(0.05)

    threads = [threading.Thread(target=work, args=(60,)) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(peak) == 4 and max(peak) == 60  # 60 + 60 > 100: one at a time
    assert gate.held == 0 and gate.items == 0
    small = [threading.Thread(target=work, args=(30,)) for _ in range(6)]
    peak.clear()
    for t in small:
        t.start()
    for t in small:
        t.join()
    assert max(peak) <= 90 and max(peak) >= 60  # up to three at a time, more than one


def test_memory_gate_admits_in_the_order_asked(monkeypatch):
    """A small reservation that would fit waits behind a larger one already waiting (else a
    stream of small textures keeps a large one out until it runs last, alone)."""
    import threading
    import time

    from iblkit.budget import Budget

    gate = Budget(lambda: 100)
    admitted: list[int] = []
    release = {n: threading.Event() for n in (30, 90, 31)}

    def work(n: int) -> None:
        with gate.reserve(n):
            admitted.append(n)
            release[n].wait(5)

    def start(n: int, waiting: int) -> threading.Thread:
        t = threading.Thread(target=work, args=(n,))
        t.start()
        deadline = time.monotonic() + 5
        while len(admitted) + gate.waiting < waiting and time.monotonic() < deadline:
            time.sleep(0.001)
        return t

    threads = [start(30, 1), start(90, 2), start(31, 3)]
    time.sleep(0.05)
    assert admitted == [30] and gate.waiting == 2  # 31 fits beside 30 but 90 asked first
    release[30].set()
    deadline = time.monotonic() + 5
    while len(admitted) < 2 and time.monotonic() < deadline:
        time.sleep(0.001)
    time.sleep(0.05)
    assert admitted == [30, 90] and gate.waiting == 1  # 90 + 31 > 100
    release[90].set()
    release[31].set()
    for t in threads:
        t.join()
    assert admitted == [30, 90, 31] and gate.held == 0 and gate.waiting == 0


def test_textures_on_many_threads_stay_within_the_limit(tmp_path, monkeypatch):
    import imagecodecs

    from iblkit.io import memory
    from iblkit.texture.batch import process_textures

    srcs = []
    for i in range(6):
        p = tmp_path / f"t{i}.png"
        imagecodecs.imwrite(p, RNG.integers(0, 256, (64, 64, 3), dtype=np.uint8))
        srcs.append((p, "color"))
    need = memory.texture(srcs[0][0], "color", 64, 64).bytes
    monkeypatch.setenv("IBLKIT_MAX_IMAGE_BYTES", str(int(need * 2.5)))  # room for two
    seen: list[int] = []
    real = memory.TEXTURES.reserve

    def spying(nbytes: int):
        seen.append(nbytes)
        return real(nbytes)

    held: list[int] = []
    monkeypatch.setattr(memory.TEXTURES, "reserve", spying)
    import iblkit.texture.build as build

    encode = build.encode_levels

    def observing(encoder, levels):
        held.append(memory.TEXTURES.items)
        return encode(encoder, levels)

    monkeypatch.setattr(build, "encode_levels", observing)
    results = process_textures(srcs, 6, options=TextureOptions(preset="fast", encoder="cpu"),
                               output_dir=tmp_path / "o", use_cache=False)
    assert len(results) == 6 and all(r.output.exists() for r in results)
    assert seen == [need] * 6  # every texture reserved its modelled peak
    assert held and 1 <= max(held) <= 2 and memory.TEXTURES.items == 0


@pytest.mark.parametrize(("cores", "expected"), [(None, 1), (1, 1), (2, 2), (8, 8), (16, 8),
                                                 (64, 8)])
def test_textures_in_flight_default_to_one_per_core_at_most_eight(tmp_path, monkeypatch,
                                                                  cores, expected):
    import concurrent.futures

    import imagecodecs

    import iblkit.texture.batch as batch
    from iblkit.cli.texture import JOBS_HELP
    from iblkit.texture import processes

    srcs = []
    for i in range(20):
        p = tmp_path / f"t{i}.png"
        imagecodecs.imwrite(p, RNG.integers(0, 256, (8, 8, 3), dtype=np.uint8))
        srcs.append((p, "color"))
    monkeypatch.setattr(batch.os, "cpu_count", lambda: cores)
    pools: list[int] = []

    class Recording(concurrent.futures.ThreadPoolExecutor):
        def __init__(self, max_workers: int) -> None:
            pools.append(max_workers)
            super().__init__(max_workers=max_workers)

    monkeypatch.setattr(batch, "ThreadPoolExecutor", Recording)
    batch.process_textures(srcs, options=TextureOptions(preset="fast", encoder="cpu"),
                           output_dir=tmp_path / "o", use_cache=False)
    assert pools == [expected]
    # --help says the same, and the worker processes' default (one per core, at most 16)
    assert f"at most {batch.MAX_DEFAULT_JOBS} on threads" in JOBS_HELP
    assert f"at most {processes.MAX_PROCESSES} in worker processes" in JOBS_HELP
    monkeypatch.setattr(processes.os, "cpu_count", lambda: cores)
    assert processes.default_processes() == min(cores or 1, processes.MAX_PROCESSES)


@pytest.mark.parametrize("alpha", [False, True])
def test_colour_figures_are_the_whole_level_means(alpha):
    """RGB and alpha PSNR, from one pass over the four channels less alpha's, are the plain
    whole-level float64 means' figures, to the last bit (base level and pooled)."""
    levels, decoded = [], []
    for h, w in ((301, 203), (150, 101), (1, 1)):
        ref = RNG.integers(0, 256, (h, w, 4), dtype=np.uint8)
        got = np.clip(ref.astype(np.int16) + RNG.integers(-9, 10, ref.shape), 0, 255)
        levels.append(ref)
        decoded.append(got.astype(np.uint8))
    got = quality.color_quality(levels, decoded, alpha=alpha)

    def psnr(errs):
        mse = float(np.mean(np.concatenate([e.ravel() for e in errs])))
        return np.inf if mse == 0 else 10.0 * np.log10(255.0**2 / mse)

    sq = [(r.astype(np.float64) - d) ** 2 for r, d in zip(levels, decoded, strict=True)]
    assert got["psnr_rgb"] == psnr([sq[0][..., :3]])
    assert got["psnr_rgb_all"] == psnr([s[..., :3] for s in sq])
    if alpha:
        assert got["psnr_alpha"] == psnr([sq[0][..., 3]])
        assert got["psnr_alpha_all"] == psnr([s[..., 3] for s in sq])
    else:
        assert "psnr_alpha" not in got
