"""GPU BC7 encoder: tables, every mode's bit layout (two independent decoders and the driver's
sampler), the kernel's own error against the decoded error, opaque alpha, determinism."""

from __future__ import annotations

import imagecodecs
import numpy as np
import pytest
import texture2ddecoder

from iblkit.codecs.bc7 import IspcBc7Encoder, to_blocks
from iblkit.codecs.bc7_gpu import (
    BLOCK_BYTES,
    NOT_GREY,
    NOT_OPAQUE,
    THREADS,
    GpuBc7Encoder,
    candidates,
    encode_bc7_detailed,
    encode_bc7_levels,
)
from iblkit.codecs.bc7_tables import ANCHOR2, ANCHOR3, PARTITIONS2, PARTITIONS3
from iblkit.codecs.encoder import pad_to_blocks
from reference.mips_ref import psnr


def t2d(data: bytes, w: int, h: int) -> np.ndarray:
    out = np.frombuffer(texture2ddecoder.decode_bc7(data, w, h), np.uint8).reshape(h, w, 4)
    return out[..., [2, 1, 0, 3]]


def both_decoders(data: bytes, w: int, h: int) -> np.ndarray:
    ours = imagecodecs.bcn_decode(data, 7, shape=(h, w, 4))
    theirs = t2d(data, w, h)
    np.testing.assert_array_equal(ours, theirs)
    return theirs


def block_sse(img: np.ndarray, dec: np.ndarray) -> np.ndarray:
    d = to_blocks(img).astype(np.int64) - to_blocks(dec)
    return np.sum(d * d, axis=(1, 2))


def modes_of(data: bytes) -> np.ndarray:
    first = np.frombuffer(data, np.uint8)[::BLOCK_BYTES].astype(np.int64)
    return np.array([(int(b) & -int(b)).bit_length() - 1 if b else 8 for b in first])


def rotations_of(data: bytes) -> np.ndarray:
    """Each block's rotation (modes 4 and 5; -1 for the others)."""
    first = np.frombuffer(data, np.uint8)[::BLOCK_BYTES].astype(np.int64)
    modes = modes_of(data)
    return np.where(modes == 4, (first >> 5) & 3, np.where(modes == 5, (first >> 6) & 3, -1))


def sample_images(n: int = 32) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    smooth = np.stack([x, y, 1 - x * y, 0.5 + 0.5 * x], -1)
    opaque = np.round(smooth * 255).astype(np.uint8)
    opaque[..., 3] = 255
    alpha = np.round(smooth * 255).astype(np.uint8)
    noise = rng.integers(0, 256, (n, n, 4), dtype=np.uint8)
    edges = np.where((np.sin(7 * x + 3 * y) > 0)[..., None], [200, 30, 40, 255],
                     [10, 90, 220, 255]).astype(np.uint8)
    return {"opaque": opaque, "alpha": alpha, "noise": noise, "edges": edges}


def _block(fields: list[tuple[int, int]]) -> bytes:
    value, pos = 0, 0
    for v, n in fields:
        value |= (v & ((1 << n) - 1)) << pos
        pos += n
    assert pos == 128
    return value.to_bytes(16, "little")


@pytest.mark.parametrize("p", range(64))
def test_partition_tables_match_texture2ddecoder(p):
    # Mode 1: subset 1 red, subset 0 black; all index bits 1: anchors decode differently.
    head = [(2, 2), (p, 6)] + [(v, 6) for v in (0, 0, 63, 63)] + [(0, 6)] * 8 + [(0, 2)]
    sub = t2d(_block([*head, (0, 46)]), 4, 4).reshape(16, 4)[:, 0] > 128
    assert [int(s) for s in sub] == [(PARTITIONS2[p] >> 2 * i) & 3 for i in range(16)]
    head = [(2, 2), (p, 6)] + [(v, 6) for v in (0, 63, 0, 63)] + [(0, 6)] * 8 + [(0, 2)]
    ones = t2d(_block([*head, ((1 << 46) - 1, 46)]), 4, 4).reshape(16, 4)[:, 0]
    assert [i for i in range(16) if ones[i] < 200] == [0, ANCHOR2[p]]
    # Mode 2: green tells the subset (0, 15, 31); anchors have one index bit less.
    head = [(4, 3), (p, 6)] + [(v, 5) for v in (0, 31) * 3]
    head += [(v, 5) for v in (0, 0, 15, 15, 31, 31)] + [(0, 5)] * 6
    dec = t2d(_block([*head, ((1 << 29) - 1, 29)]), 4, 4).reshape(16, 4)
    subs = np.round(dec[:, 1] / 127.5).astype(int)
    assert list(subs) == [(PARTITIONS3[p] >> 2 * i) & 3 for i in range(16)]
    anchors = sorted(i for i in range(16) if dec[i, 0] < 200)
    assert anchors == sorted({0, *ANCHOR3[p]})
    assert subs[ANCHOR3[p][0]] == 1 and subs[ANCHOR3[p][1]] == 2


def test_decoders_agree_and_kernel_error_is_the_decoded_error(ctx):
    imgs = list(sample_images().values())
    blocks, errors = encode_bc7_detailed(ctx, imgs, quality="fast")
    for img, data, err in zip(imgs, blocks, errors, strict=True):
        dec = both_decoders(data, 32, 32)
        np.testing.assert_allclose(err, block_sse(img, dec), rtol=1e-6)


@pytest.mark.parametrize("mode", range(8))
def test_each_mode_alone_packs_what_it_measured(ctx, mode):
    imgs = sample_images(16)
    seen_rot, seen_imode = set(), set()
    for img in imgs.values():
        blocks, errors = encode_bc7_detailed(ctx, [img], quality="default", modes={mode})
        assert set(modes_of(blocks[0])) == {mode}
        dec = both_decoders(blocks[0], 16, 16)
        np.testing.assert_allclose(errors[0], block_sse(img, dec), rtol=1e-6)
        if mode in (4, 5):
            raw = np.frombuffer(blocks[0], np.uint8).reshape(-1, 16)
            bits = (raw[:, 0].astype(int) >> (mode + 1)) | (raw[:, 1].astype(int) << (7 - mode))
            seen_rot |= set(bits & 3)
            seen_imode |= set((bits >> 2) & 1) if mode == 4 else set()
    if mode in (4, 5):
        assert seen_rot == {0, 1, 2, 3}  # every rotation is used somewhere
    if mode == 4:
        assert seen_imode == {0, 1}  # and both index modes


def test_opaque_blocks_decode_alpha_255(ctx):
    imgs = sample_images()
    img = imgs["noise"].copy()
    img[:16, :, 3] = 255  # top half opaque
    for src in (imgs["opaque"], imgs["edges"], img):
        for q in ("fast", "default"):
            dec = both_decoders(encode_bc7_levels(ctx, [src], quality=q)[0], 32, 32)
            opaque = np.all(to_blocks(src)[..., 3] == 255, axis=1)
            assert np.all(to_blocks(dec)[opaque][..., 3] == 255)


def test_deterministic_across_runs_groups_and_batching(ctx):
    imgs = sample_images()
    one = [encode_bc7_levels(ctx, [im])[0] for im in imgs.values()]
    batch = encode_bc7_levels(ctx, list(imgs.values()))
    assert one == batch
    assert encode_bc7_levels(ctx, list(imgs.values())) == batch  # a second run
    # blocks per workgroup change which thread encodes a block, not its bytes
    for threads in (16, 64):
        assert encode_bc7_detailed(ctx, list(imgs.values()), threads=threads)[0] == batch


def test_edge_blocks_replicate_edge_texels(ctx):
    img = sample_images()["alpha"][:10, :7]
    assert (encode_bc7_levels(ctx, [img])[0]
            == encode_bc7_levels(ctx, [pad_to_blocks(img)])[0])
    assert len(GpuBc7Encoder(ctx=ctx).encode(img)) == 3 * 2 * BLOCK_BYTES


def test_quality_not_below_ispc_slow(ctx):
    # The target on small cases: within 0.2 dB of ispc-texcomp slow, RGB and alpha.
    for name, img in sample_images().items():
        alpha = name in ("alpha", "noise")
        ours = both_decoders(encode_bc7_levels(ctx, [img])[0], 32, 32)
        ref = t2d(IspcBc7Encoder("slow", alpha=alpha, opaque_exact=False).encode(img), 32, 32)
        assert psnr(img[..., :3], ours[..., :3]) >= psnr(img[..., :3], ref[..., :3]) - 0.2
        if alpha:
            assert psnr(img[..., 3], ours[..., 3]) >= psnr(img[..., 3], ref[..., 3]) - 0.2


_SAMPLE_WGSL = """
@group(0) @binding(0) var tex: texture_2d<f32>;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;
@compute @workgroup_size(1)
fn main(@builtin(global_invocation_id) g: vec3<u32>) {
    let w = textureDimensions(tex).x;
    out[g.y * w + g.x] = pack4x8unorm(textureLoad(tex, vec2<i32>(g.xy), 0));
}
"""


def test_driver_bc7_sampling_matches(ctx):
    if not ctx.has("texture-compression-bc"):
        pytest.skip("adapter has no texture-compression-bc")
    import wgpu

    img = sample_images()["noise"]
    data = encode_bc7_levels(ctx, [img])[0]
    dev = ctx.device
    tex = dev.create_texture(size=(32, 32, 1), format="bc7-rgba-unorm",
                             usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
    ctx.queue.write_texture({"texture": tex}, data, {"bytes_per_row": 8 * 16, "rows_per_image": 8},
                            (32, 32, 1))
    out = dev.create_buffer(size=32 * 32 * 4,
                            usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    module = dev.create_shader_module(code=_SAMPLE_WGSL)
    pipe = dev.create_compute_pipeline(layout="auto", compute={"module": module,
                                                               "entry_point": "main"})
    group = dev.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": tex.create_view()},
        {"binding": 1, "resource": {"buffer": out, "offset": 0, "size": out.size}}])
    enc = dev.create_command_encoder()
    cp = enc.begin_compute_pass()
    cp.set_pipeline(pipe)
    cp.set_bind_group(0, group)
    cp.dispatch_workgroups(32, 32, 1)
    cp.end()
    ctx.queue.submit([enc.finish()])
    got = np.frombuffer(ctx.queue.read_buffer(out), np.uint8).reshape(32, 32, 4)
    np.testing.assert_array_equal(got, both_decoders(data, 32, 32))


def test_strips_and_batches_keep_the_bytes(ctx):
    from iblkit.codecs.gpu_levels import encode_in_batches

    imgs = sample_images()
    levels = [imgs["noise"], imgs["opaque"][:18, :30], imgs["alpha"][:5, :3]]
    whole = encode_bc7_levels(ctx, levels, quality="fast")

    def fast(c, lv):
        return encode_bc7_detailed(c, lv, quality="fast")[0]

    # 1 KiB per submission: a 32-wide level becomes strips of 8 rows, one batch per strip.
    assert encode_in_batches(ctx, levels, fast, max_bytes=1024) == whole


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_candidates_follow_the_search_order_and_effort(quality):
    from iblkit.codecs.bc7_gpu import GPU_QUALITY, ORDER

    q = GPU_QUALITY[quality]
    words = candidates(quality)
    modes = [int(w) & 15 for w in words]
    assert modes == sorted(modes, key=ORDER.index)  # 6, 5, 4, 1, 3, 7, 0, 2
    counts = {m: modes.count(m) for m in range(8)}
    # (kernel version 2: each partitioned mode keeps its own number of ranked partitions)
    assert counts == {6: 1, 5: q["rotations"], 4: 2 * q["rotations"],
                      **{m: min(q["parts"][m], 16 if m == 0 else 64) for m in (0, 1, 2, 3, 7)}}
    for m in (0, 1, 2, 3, 7):  # ranks (or partition numbers) 0, 1, ... in order
        args = [(int(w) >> 8) & 0xFF for w in words if int(w) & 15 == m]
        assert args == list(range(len(args)))
    # skipped on opaque blocks: mode 7 (mode 3 is searched), rotation 0 of modes 4 and 5 only
    # where rotations 1-3 are searched too; on grey blocks: rotations 2 and 3
    opaque = [int(w) & 0xFFFF for w in words if int(w) & NOT_OPAQUE]
    assert opaque == ([5, 4, 4 | 1 << 10] if q["rotations"] > 1 else []) + [
        int(w) & 0xFFFF for w in words if int(w) & 15 == 7]
    grey = [((int(w) & 15), (int(w) >> 8) & 3) for w in words if int(w) & NOT_GREY]
    assert grey == [(5, r) for r in range(2, q["rotations"])] + [
        (4, r) for r in range(2, q["rotations"]) for _ in range(2)]
    assert not any(int(w) & NOT_OPAQUE for w in candidates(quality, modes=(7,)))
    # the kernel keeps at most 16 ranked partitions per list and 16 finalists (MAX_RANK)
    assert all(n <= 16 for m, n in q["parts"].items() if n < (16 if m == 0 else 64))
    assert 1 <= q["finalists"] <= 16


def test_rotation_0_is_left_out_on_opaque_blocks_where_other_rotations_are_searched(ctx):
    from benchmarks.texture_corpus import generated

    # the corpus's 16-bit ramp at 128² (opaque): kernel version 3 chose mode 4 or 5 unrotated
    # for 145 of its blocks with `default`; version 4 leaves that out there (the other
    # rotations fit those blocks as well), while `fast`, which searches rotation 0 alone, keeps it
    ramp = next(c.rgba for c in generated(128) if c.name == "16-bit ramp")
    assert (ramp[..., 3] == 255).all()
    for quality, unrotated in (("default", False), ("best", False), ("fast", True)):
        (data,), (err,) = encode_bc7_detailed(ctx, [ramp], quality=quality)
        r0 = np.isin(modes_of(data), (4, 5)) & (rotations_of(data) == 0)
        assert r0.any() == unrotated, quality
        np.testing.assert_allclose(err, block_sse(ramp, t2d(data, 128, 128)), rtol=1e-5)
    # blocks with alpha below 255 keep it (the corpus's alpha gradient: alpha as the scalar)
    alpha = next(c.rgba for c in generated(128) if c.name == "alpha gradient")
    (data,), _ = encode_bc7_detailed(ctx, [alpha], quality="default")
    assert (np.isin(modes_of(data), (4, 5)) & (rotations_of(data) == 0)).any()


def test_grey_blocks_try_one_of_the_three_colour_rotations(ctx):
    from benchmarks.texture_corpus import generated

    # rotations 2 and 3 of modes 4 and 5 permute rotation 1's channels where R = G = B
    flat = next(c.rgba for c in generated(64) if c.name == "near-flat")
    (data,), _ = encode_bc7_detailed(ctx, [flat], quality="default")
    rot = rotations_of(data)
    assert (rot == 2).any() and (rot == 3).any()  # colour blocks: every rotation
    grey = next(c.rgba for c in generated(64) if c.name == "16-bit ramp").copy()
    grey[..., 1] = grey[..., 2] = grey[..., 0]
    (data,), (err,) = encode_bc7_detailed(ctx, [grey], quality="default")
    rot = rotations_of(data)
    assert (rot == 1).any() and not np.isin(rot, (2, 3)).any()
    np.testing.assert_allclose(err, block_sse(grey, t2d(data, 64, 64)), rtol=1e-5)


def test_the_benchmarks_grey_chain_is_grey_opaque_and_the_colour_chains_shape():
    from benchmarks.workloads.gpu_textures import chain, grey_chain

    grey = grey_chain(64)  # bc7-gpu grey=yes: the shared roughness map
    assert [lv.shape for lv in grey] == [lv.shape for lv in chain(64)]
    for lv in grey:
        assert lv.dtype == np.uint8 and (lv[..., 3] == 255).all()
        assert (lv[..., 0] == lv[..., 1]).all() and (lv[..., 1] == lv[..., 2]).all()
    assert grey[0][..., 0].std() > 1.0  # the map's texture, not a flat fill


def test_one_dispatch_per_chain_and_per_batch(ctx, monkeypatch):
    import iblkit.codecs.bc7_gpu as bc7_gpu

    calls = []
    real = bc7_gpu.record_pass
    monkeypatch.setattr(bc7_gpu, "record_pass",
                        lambda *a, **k: calls.append(a[3]) or real(*a, **k))
    img = sample_images()["edges"]
    chain = [img, img[:16, :16].copy(), img[:8, :8].copy(), img[:4, :4].copy(),
             img[:2, :2].copy(), img[:1, :1].copy()]
    one = encode_bc7_levels(ctx, chain, quality="fast")
    # kernel version 2: one thread per block, THREADS blocks per workgroup
    blocks = 64 + 16 + 4 + 1 + 1 + 1
    assert len(calls) == 1 and calls[0] == (-(-blocks // THREADS["fast"]), 1, 1)
    both = encode_bc7_levels(ctx, chain + chain, quality="fast")  # two textures, one dispatch
    assert len(calls) == 2 and both == one + one
    # `best`: the search, then its further passes of full fits (kernel version 6), all over
    # the same flat block list
    encode_bc7_levels(ctx, chain, quality="best")
    assert bc7_gpu.passes("best") == 1 + -(-(64 + 64 + 16) // bc7_gpu.PASS_CANDIDATES)
    assert calls[2:] == [calls[0]] * bc7_gpu.passes("best")


def test_best_fits_every_partition_of_modes_1_3_and_0_in_further_passes():
    import iblkit.codecs.bc7_gpu as bc7_gpu

    words = bc7_gpu.exhaustive_candidates("best")
    pairs = [(int(w) & 15, (int(w) >> 8) & 0xFF) for w in words]
    assert pairs == [(1, p) for p in range(64)] + [(3, p) for p in range(64)] + [
        (0, p) for p in range(16)]
    assert all(int(w) & (1 << 16) for w in words)  # partition numbers, not ranks
    assert not any(int(w) & (NOT_OPAQUE | NOT_GREY) for w in words)
    # a pass's candidates are its finalists: at most 16 (MAX_RANK) fit the kernel's list
    assert 1 <= bc7_gpu.PASS_CANDIDATES <= 16
    for quality in ("fast", "default"):
        assert len(bc7_gpu.exhaustive_candidates(quality)) == 0
        assert bc7_gpu.passes(quality) == 1


def test_best_passes_only_improve_on_its_search(ctx, monkeypatch):
    import iblkit.codecs.bc7_gpu as bc7_gpu

    imgs = list(sample_images().values())
    with_passes = encode_bc7_detailed(ctx, imgs, quality="best")[1]
    search_only = dict(bc7_gpu.GPU_QUALITY["best"], exhaustive={})
    monkeypatch.setitem(bc7_gpu.GPU_QUALITY, "best", search_only)
    without = encode_bc7_detailed(ctx, imgs, quality="best")[1]
    for a, b in zip(with_passes, without, strict=True):
        assert np.all(a <= b)
    assert sum(float(a.sum()) for a in with_passes) < sum(float(b.sum()) for b in without)



@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_every_preset_writes_the_blocks_it_measured(ctx, quality):
    # All modes competing (not one mode alone): the decoded error is the kernel's own.
    imgs = list(sample_images().values())
    blocks, errors = encode_bc7_detailed(ctx, imgs, quality=quality)
    for img, data, err in zip(imgs, blocks, errors, strict=True):
        np.testing.assert_allclose(err, block_sse(img, t2d(data, 32, 32)), rtol=1e-5)


# A near-lossless block of the corpus's 16-bit ramp (generated(256), block row 0, column 21):
# mode 1 on partition 9 decodes it exactly, which only the full fit's refinement finds (its
# estimate is 29 against the best unpartitioned error, 1).
_RAMP_BLOCK = np.array([[110, 99, 145], [110, 99, 144], [111, 100, 144], [111, 100, 144],
                        [110, 99, 145]] + [[111, 100, 144]] * 11, np.uint8)


@pytest.mark.parametrize("quality", ["default", "best"])
def test_near_lossless_block_gets_its_exact_mode1_fit(ctx, quality):
    img = np.dstack([_RAMP_BLOCK.reshape(4, 4, 3), np.full((4, 4, 1), 255, np.uint8)])
    (data,), (err,) = encode_bc7_detailed(ctx, [img], quality=quality)
    assert err[0] == 0.0 and modes_of(data)[0] == 1
    np.testing.assert_array_equal(t2d(data, 4, 4), img)


# Two colours whose difference, (56, -56, 0), is orthogonal to the start of the ranking's power
# steps, (0.577, 0.577, 0.577, 0.1): every step from it is 0 but for rounding. All values even,
# so of all modes only mode 3 (7 bits and a p-bit per endpoint) stores both exactly: on the
# partition that lays them out, and on any other whose subsets' fits find the line between them
# (kernel version 7).
_OFF_GREY = ([100, 156, 128, 255], [156, 100, 128, 255])


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_ranking_finds_the_partition_of_colours_off_its_start_axis(ctx, quality):
    parts = (13, 34, 47, 63)
    img = np.zeros((4, 4 * len(parts), 4), np.uint8)
    for b, part in enumerate(parts):
        for i in range(16):
            subset = (PARTITIONS2[part] >> (2 * i)) & 3
            img[i // 4, 4 * b + i % 4] = _OFF_GREY[subset]
    (data,), (err,) = encode_bc7_detailed(ctx, [img], quality=quality)
    # (a ranking whose steps from that start gave NaN kept partitions whose fits then failed;
    # on NVIDIA the steps grew from rounding, other partitions tied with this one at cost 0,
    # and version 6's fits of them stayed at their subsets' means: 24 on two blocks)
    np.testing.assert_array_equal(err, 0.0)
    np.testing.assert_array_equal(modes_of(data), 3)
    np.testing.assert_array_equal(both_decoders(data, 4 * len(parts), 4), img)


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_two_colours_against_each_other_fit_exactly_in_any_layout(ctx, quality):
    """Kernel version 7: the same two colours in layouts that are no partition's (a
    checkerboard, random halves), so every subset mixes them. Their bounding box's diagonal
    lies across the line between them (red falls as green rises), where the power steps found
    no axis: version 6 fitted such subsets at their mean (`fast`: squared error 9,232 on one of
    these blocks, `default` 24 on three) and NVIDIA's driver, without lavapipe's rounding
    noise, failed the test above the same way. Mode 3 stores both colours exactly on any
    partition."""
    rng = np.random.default_rng(1)
    masks = [np.indices((4, 4)).sum(axis=0) % 2]
    for _ in range(5):
        half = np.zeros(16, int)
        half[rng.permutation(16)[:8]] = 1
        masks.append(half.reshape(4, 4))
    img = np.concatenate([np.array(_OFF_GREY, np.uint8)[m] for m in masks], axis=1)
    (data,), (err,) = encode_bc7_detailed(ctx, [img], quality=quality)
    np.testing.assert_array_equal(err, 0.0)
    np.testing.assert_array_equal(both_decoders(data, img.shape[1], 4), img)


def test_twice_the_best_search_on_noise_still_writes_the_blocks_it_measured(ctx, monkeypatch):
    """Headroom under lavapipe's loop cap: Mesa's CPU driver ends every loop of an invocation
    once their iterations together pass 65535, silently (a block then packs a few bits of its
    endpoints and nothing else). One thread runs one block's whole search, so the search must
    stay well under it: noise (every refinement step improves, every candidate is live) with
    `best` at twice its refinement and refits still writes what it measured, in its search and
    in each further pass (a pass of 48 candidates breaks the opaque noise here)."""
    import iblkit.codecs.bc7_gpu as bc7_gpu

    heavier = dict(bc7_gpu.GPU_QUALITY["best"])
    heavier["refine"] *= 2
    heavier["piters"] *= 2
    monkeypatch.setitem(bc7_gpu.GPU_QUALITY, "best", heavier)
    rng = np.random.default_rng(7)
    noise = [rng.integers(0, 256, (32, 32, 4), dtype=np.uint8),
             np.dstack([rng.integers(0, 256, (32, 32, 3), dtype=np.uint8),
                        np.full((32, 32, 1), 255, np.uint8)])]
    blocks, errors = encode_bc7_detailed(ctx, noise, quality="best")
    for img, data, err in zip(noise, blocks, errors, strict=True):
        np.testing.assert_allclose(err, block_sse(img, t2d(data, 32, 32)), rtol=1e-5)


def test_encoder_version_follows_the_kernel_text_and_settings(monkeypatch):
    import iblkit.codecs.bc7_gpu as bc7_gpu
    from iblkit.gpu.kernels import shader_source

    src = shader_source("bc7_encode")
    d = bc7_gpu.kernel_digest("default")
    assert d == bc7_gpu.kernel_digest("default", src)
    assert d != bc7_gpu.kernel_digest("default", src + "\n// edit")  # any WGSL change
    assert len({bc7_gpu.kernel_digest(q) for q in bc7_gpu.GPU_QUALITY}) == 3
    version = GpuBc7Encoder("default").version
    assert version == f"{bc7_gpu.KERNEL_VERSION}.{d}"
    monkeypatch.setitem(bc7_gpu.GPU_QUALITY, "default",
                        {**bc7_gpu.GPU_QUALITY["default"], "finalists": 3})
    assert GpuBc7Encoder("default").version != version  # a preset change, too
    assert bc7_gpu.bc7_kernel("default").key != bc7_gpu.bc7_kernel("fast").key
