"""GPU BC7 encoder: host side of ``shaders/bc7_encode.wgsl``.

Input levels are (H, W, 4) uint8 RGBA arrays (the same the CPU encoders take). All levels of
all textures given to :func:`encode_bc7_levels` go to the GPU as packed RGBA8 in one buffer
and are encoded by one dispatch over their blocks as one flat list (one thread per block,
``THREADS`` blocks per workgroup). Output per level: ⌈W/4⌉·⌈H/4⌉ 16-byte blocks,
row-major (a KTX2 level). Search and settings: docs/textures.md.
"""

from __future__ import annotations

import hashlib
import json
import weakref
from collections.abc import Collection, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.codecs.bc7_tables import table_words
from iblkit.codecs.encoder import GPU_NAME_PREFIX
from iblkit.codecs.gpu_levels import (
    GpuEncoderBase,
    Recorded,
    encode_in_batches,
    flat_blocks,
    submit_recorded,
)
from iblkit.errors import UsageError
from iblkit.gpu.bindings import bind, uniform
from iblkit.gpu.kernels import PassTimer, record_pass, split_workgroups
from iblkit.gpu.resources import COPY_SRC, STORAGE, buffer_from

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import Kernel
    from iblkit.gpu.device import GpuContext

#: Search effort per quality setting. Modes 6, 5, 4 (per rotation and index mode) get the
#: full fit; every partitioned candidate (modes 1, 3, 7, 0, 2 on their best-ranked ``parts``)
#: a cheap estimate (``iters`` least-squares refits, projected indices, nearest p-bits or,
#: ``estimate`` bit 1, every p-bit combination); the ``finalists`` least estimates get the
#: full fit (``piters`` refits over every p-bit combination, exact palette search, ``refine``
#: rounds of +-1 steps). Partitioned estimates stop above ``slack`` times the best
#: unpartitioned error. (``estimate`` 6 with ``iters`` 0 for ``default``/``best``, every
#: p-bit combination and no refit, gave +0.02 / +0.01 dB corpus mean at ~1.07x the time:
#: not taken, docs/benchmarks.md "Kernel version 3".)
GPU_QUALITY: dict[str, dict[str, Any]] = {
    "fast": {"parts": {1: 2, 3: 1, 7: 1, 0: 1, 2: 1}, "n3": 16, "rotations": 1, "iters": 1,
             "piters": 1, "refine": 0, "finalists": 1, "slack": 1.0, "estimate": 4},
    "default": {"parts": {1: 8, 3: 4, 7: 4, 0: 2, 2: 1}, "n3": 64, "rotations": 4,
                "iters": 1, "piters": 2, "refine": 1, "finalists": 2, "slack": 1.5,
                "estimate": 4},
    "best": {"parts": {1: 16, 3: 16, 7: 16, 0: 8, 2: 16}, "n3": 64, "rotations": 4,
             "iters": 1, "piters": 2, "refine": 3, "finalists": 8, "slack": 1.5,
             "estimate": 4, "exhaustive": {1: 64, 3: 64, 0: 16}},
}
#: ``exhaustive`` (``best``, kernel version 6): after the search, every partition of these
#: modes (by number, up to the count) gets the full fit, in further passes of at most
#: PASS_CANDIDATES candidates each (the pass's finalists: at most 16), so that one
#: invocation's loops stay under lavapipe's cap with room for twice the effort
#: (docs/textures.md). Version 1 fitted every two-subset
#: partition too; without that, `best` stayed 0.03 dB below it on the corpus.
PASS_CANDIDATES = 12
#: Blocks per workgroup (one thread each) per quality: 128 ran 5-6 % faster than 64 on an
#: H100 (`fast` and `default`, 4096² chains, 2026-12-24 and 2026-12-25; same bytes).
THREADS = {"fast": 128, "default": 128, "best": 128}
#: The kernel's uniform (``struct Params`` in bc7_encode.wgsl; tests compare).
PARAMS = np.dtype([(n, "<u4") for n in ("blocks", "levels", "candidates", "early", "iters",
                                        "piters", "refine", "finalists", "k1", "k2", "k0",
                                        "k3")]
                  + [("slack", "<f4")]
                  + [(n, "<u4") for n in ("n3", "estimate", "pass_first", "pass_count")])
#: Search order: mode 6 first, then 5, 4, the two-subset modes and the three-subset ones.
ORDER = (6, 5, 4, 1, 3, 7, 0, 2)
_BY_NUMBER = 1 << 16  # candidate flag: the argument is a partition number, not a rank
#: Candidate flags: skipped on blocks of alpha 255 (NOT_OPAQUE) or grey ones, R = G = B
#: (NOT_GREY), set only where the search has the candidates that cover them. Opaque: mode 7,
#: where mode 3 is searched (same index bits, more colour bits); rotation 0 of modes 4 and 5
#: where rotations 1-3 are (RGB on one set of indices and a constant alpha, which mode 6 and
#: the other rotations cover; kernel version 4: on the corpus it won only blocks another
#: rotation fits as well). Grey: rotations 2 and 3 of modes 4 and 5, which permute rotation
#: 1's channels.
NOT_OPAQUE = 1 << 17
NOT_GREY = 1 << 18
_PARTITIONS = {0: 16, 1: 64, 2: 64, 3: 64, 7: 64}  # partitions each mode may use

#: Bump when the kernel changes the bytes it writes (the encoder's version also carries
#: :func:`kernel_digest`, so a WGSL or preset edit changes cache keys even without a bump).
KERNEL_VERSION = 7
BLOCK_BYTES = 16


def kernel_digest(quality: str, source: str | None = None) -> str:
    """12 hex digits of SHA-256 over the kernel's WGSL text (``source``, else the shipped
    ``bc7_encode.wgsl`` with its includes) and the quality's search settings: part of the
    encoder's version, hence of every cache key of its output."""
    if source is None:
        from iblkit.gpu.kernels import shader_source

        source = shader_source("bc7_encode")
    knobs = json.dumps(GPU_QUALITY[quality], sort_keys=True, default=str)
    return hashlib.sha256(f"{source}\0{knobs}".encode()).hexdigest()[:12]


def rank_counts(quality: str, modes: Collection[int] = ORDER) -> tuple[int, int, int, int]:
    """Ranked partition ids kept per block: mode 1's, modes 3 and 7's, mode 0's, mode 2's (0
    where a mode is not searched or tries all its partitions by number)."""
    parts = GPU_QUALITY[quality]["parts"]
    ranked = {m: n for m, n in parts.items() if n < _PARTITIONS[m] and m in modes}
    return (ranked.get(1, 0), max(ranked.get(3, 0), ranked.get(7, 0)), ranked.get(0, 0),
            ranked.get(2, 0))


def candidates(quality: str, modes: Collection[int] = ORDER) -> np.ndarray:
    """The candidates of one block in search order, as the kernel's ``cands`` words (mode in
    bits 0-3; rank, partition number or rotation | index mode << 2 in bits 8-15; bit 16: a
    partition number; bits 17, 18: :data:`NOT_OPAQUE`, :data:`NOT_GREY`). ``modes`` keeps only
    some modes (tests)."""
    q = GPU_QUALITY[quality]
    out: list[int] = []
    for mode in ORDER:
        if mode not in modes:
            continue
        if mode == 6:
            out.append(6)
        elif mode in (4, 5):
            out += [mode | (r | im << 2) << 8 | _rotation_flags(r, q["rotations"])
                    for r in range(q["rotations"]) for im in range(2 if mode == 4 else 1)]
        else:
            count = min(q["parts"][mode], _PARTITIONS[mode])
            out += _partition_words(mode, count, count >= _PARTITIONS[mode], modes)
    return np.array(out, np.uint32)


def exhaustive_candidates(quality: str, modes: Collection[int] = ORDER) -> np.ndarray:
    """The further passes' candidates (``exhaustive`` in the quality's settings): each
    partition by number, as :func:`candidates` words; empty where the quality has none."""
    counts = GPU_QUALITY[quality].get("exhaustive", {})
    out: list[int] = []
    for mode in ORDER:
        if mode in counts and mode in modes:
            out += _partition_words(mode, min(counts[mode], _PARTITIONS[mode]), True, modes)
    return np.array(out, np.uint32)


def _partition_words(mode: int, count: int, by_number: bool, modes: Collection[int]) -> list[int]:
    """Words of a partitioned mode's first ``count`` ranks (or partition numbers)."""
    flag = _BY_NUMBER if by_number else 0
    if mode == 7 and 3 in modes:
        flag |= NOT_OPAQUE  # mode 3 stands in for it on opaque blocks
    return [mode | p << 8 | flag for p in range(count)]


def passes(quality: str, modes: Collection[int] = ORDER) -> int:
    """Dispatches per submission of a quality: the search and its further passes."""
    return 1 + -(-len(exhaustive_candidates(quality, modes)) // PASS_CANDIDATES)


def _rotation_flags(rotation: int, rotations: int) -> int:
    """The skip flags of modes 4 and 5 at ``rotation`` when ``rotations`` are searched."""
    if rotations == 1:
        return 0  # rotation 0 alone stands in for the others
    if rotation == 0:
        return NOT_OPAQUE
    return NOT_GREY if rotation >= 2 else 0


_tables: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def _cached(ctx: GpuContext, key: Any, make: Any) -> Any:
    per = _tables.setdefault(ctx, {})
    if key not in per:
        per[key] = buffer_from(ctx, make())
    return per[key]


def encode_bc7_levels(
    ctx: GpuContext,
    levels: Sequence[np.ndarray],
    *,
    quality: str = "default",
    timer: PassTimer | None = None,
    exact_alpha: bool = True,
) -> list[bytes]:
    """BC7 blocks of each (H, W, 4) uint8 level: as few submissions as fit a storage binding
    (levels larger than one are cut into strips of block rows; the bytes stay the same)."""
    return encode_in_batches(
        ctx, levels, lambda c, lv: encode_bc7_detailed(c, lv, quality=quality, timer=timer,
                                                       exact_alpha=exact_alpha)[0]
    )


def encode_bc7_detailed(
    ctx: GpuContext,
    levels: Sequence[np.ndarray],
    *,
    quality: str = "default",
    timer: PassTimer | None = None,
    modes: Collection[int] = ORDER,
    threads: int | None = None,
    exact_alpha: bool = True,
) -> tuple[list[bytes], list[np.ndarray]]:
    """:func:`encode_bc7_levels` (one submission) plus the kernel's squared RGBA error of
    every block (float32 per level, row-major). ``modes`` (a subset of the modes) and
    ``threads`` (blocks per workgroup: 16, 32, 64 or 128; same bytes) are for tests."""
    _check_quality(quality)
    if not levels:
        return [], []
    enc = ctx.device.create_command_encoder()
    rec = record_bc7(ctx, enc, levels, quality=quality, timer=timer, modes=modes,
                     threads=threads, with_errors=True, exact_alpha=exact_alpha)
    (out,) = submit_recorded(ctx, enc, [rec], timer).wait()
    return out


def record_bc7(
    ctx: GpuContext,
    enc: Any,
    levels: Sequence[np.ndarray],
    *,
    quality: str = "default",
    timer: PassTimer | None = None,
    modes: Collection[int] = ORDER,
    threads: int | None = None,
    with_errors: bool = False,
    exact_alpha: bool = True,
) -> Recorded:
    """Record the BC7 dispatch of ``levels`` (one, for all of them) into the command encoder
    ``enc`` (shared with other textures and kernels of one submission). Its ``finish`` gives
    the blocks per level, or (blocks, errors) with ``with_errors``. ``exact_alpha=False``:
    opaque blocks need not decode alpha 255 (the alpha policy ``ignore``)."""
    _check_quality(quality)
    tpb = THREADS[quality] if threads is None else threads
    if tpb not in (16, 32, 64, 128):
        raise UsageError(f"bc7 threads {tpb}", "use 16, 32, 64 or 128")
    q = GPU_QUALITY[quality]
    cand = candidates(quality, modes)
    more = exhaustive_candidates(quality, modes)
    words = np.concatenate([cand, more])
    k1, k2, k0, k3 = rank_counts(quality, modes)
    flat = flat_blocks(ctx, levels)
    n = flat.blocks
    out = ctx.device.create_buffer(size=max(16, n * BLOCK_BYTES), usage=STORAGE | COPY_SRC)
    errs = ctx.device.create_buffer(size=max(16, -(-n // 4) * 16), usage=STORAGE | COPY_SRC)
    free = {} if exact_alpha else {"EXACT_ALPHA": 0}
    pipeline = ctx.pipeline("bc7_encode", TPB=tpb, **free)
    early = int(np.isin(cand & 15, (4, 5, 6)).sum())  # they lead the list (ORDER)
    cands = _cached(ctx, ("cands", words.tobytes()), lambda: words)
    tables = _cached(ctx, "tables", table_words)
    # the search, then the further passes (each its own dispatch: barriers between them)
    slices = [(0, 0)] + [(len(cand) + a, min(PASS_CANDIDATES, len(more) - a))
                         for a in range(0, len(more), PASS_CANDIDATES)]
    for first, count in slices:
        params = uniform(ctx, "bc7_encode", "params", PARAMS, blocks=n, levels=len(levels),
                         candidates=len(cand), early=early, iters=q["iters"],
                         piters=q["piters"], refine=q["refine"], finalists=q["finalists"],
                         k2=k2, k0=k0, k3=k3, slack=q["slack"], n3=q["n3"],
                         estimate=q.get("estimate", 0), k1=k1, pass_first=first,
                         pass_count=count)
        group = bind(ctx, pipeline, "bc7_encode", params=params, src=flat.texels,
                     levels=flat.table, cands=cands, tables=tables, out=out, errs=errs)
        record_pass(enc, pipeline, group, split_workgroups(-(-n // tpb)), timer=timer,
                    name="bc7" if count == 0 else f"bc7 pass {first - len(cand)}")

    def finish(raw: list[bytes]) -> Any:
        blocks = flat.split(raw[0], BLOCK_BYTES)
        if not with_errors:
            return blocks
        err = np.frombuffer(raw[1], np.float32)
        return blocks, [err[a:b].copy() for a, b in zip(flat.first, flat.first[1:],
                                                         strict=False)]

    outputs = [(out, max(16, n * BLOCK_BYTES))]
    if with_errors:
        outputs.append((errs, max(16, n * 4)))
    return Recorded(outputs, finish)


def _check_quality(quality: str) -> None:
    if quality not in GPU_QUALITY:
        raise UsageError(f"quality {quality!r}", f"use one of {', '.join(GPU_QUALITY)}")


class GpuBc7Encoder(GpuEncoderBase):
    """The :class:`~iblkit.codecs.encoder.BlockEncoder` face of the GPU kernel."""

    block_bytes = BLOCK_BYTES

    def __init__(self, quality: str = "default", ctx: GpuContext | None = None,
                 batcher: Any = None, *, exact_alpha: bool = True) -> None:
        _check_quality(quality)
        self.quality = quality
        self.exact_alpha = exact_alpha
        self.name = f"{GPU_NAME_PREFIX}bc7-{quality}" + ("" if exact_alpha else "+alpha-free")
        self.version = f"{KERNEL_VERSION}.{kernel_digest(quality)}"
        self._ctx = ctx
        self.batcher = batcher  # a codecs.gpu_batch.GpuBatcher: share its submissions

    def encode(self, rgba_u8: np.ndarray) -> bytes:
        """Encode (H, W, 4) uint8 RGBA; edge blocks replicate edge texels."""
        return encode_bc7_levels(self.ctx, [np.asarray(rgba_u8)], quality=self.quality,
                                 exact_alpha=self.exact_alpha)[0]

    def encode_levels(self, levels: Sequence[np.ndarray]) -> list[bytes]:
        """Encode a whole mip chain in one submission (or in the batcher's, shared)."""
        if self.batcher is not None:
            return self.batcher.encode(bc7_kernel(self.quality, self.exact_alpha), levels)
        return encode_bc7_levels(self.ctx, levels, quality=self.quality,
                                 exact_alpha=self.exact_alpha)


def bc7_kernel(quality: str, exact_alpha: bool = True) -> Kernel:
    """The BC7 kernel of a quality as :class:`~iblkit.codecs.gpu_batch.GpuBatcher` takes it."""
    from iblkit.codecs.gpu_batch import Kernel

    def record(ctx: GpuContext, enc: Any, levels: Sequence[np.ndarray],
               timer: PassTimer | None) -> Recorded:
        return record_bc7(ctx, enc, levels, quality=quality, timer=timer,
                          exact_alpha=exact_alpha)

    key = ("bc7", quality, KERNEL_VERSION, kernel_digest(quality)) + (
        () if exact_alpha else ("alpha-free",))
    return Kernel(key, record)
