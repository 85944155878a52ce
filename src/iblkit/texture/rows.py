"""Images a band of rows at a time, so that a mip chain never holds float copies of its base.

A texture's base level is the largest thing the pipeline holds; in float32 it takes 12-16
bytes a texel, and each whole-image numpy expression on it several times that in
temporaries. Here a level is a :class:`Rows` source that computes any band of rows on
request: from the decoded pixels (:class:`PixelRows`, converted band by band), or resampled
from another source (:class:`ResampledRows`: the separable filters of texture/mips.py on
the band of source rows the output rows need). :func:`stream_chain` makes the uint8 levels
for the encoder: level i's rows are computed band by band while level i + 1's floats are
filled from the same bands, so only level i + 1's floats (a quarter of level i's) are held
whole, and the base level's floats never are.

Every value is computed by the same numpy operations on the same operands, in the same
order, as the whole-image expressions (elementwise arithmetic, the filters' taps summed in
tap order), so the results are bit-identical whatever the band size.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Protocol

import numpy as np

#: Texels per band (at 4 channels, the most a band holds or is emitted as): a band's
#: temporaries stay a few MB.
BAND_TEXELS = 1 << 16
#: At least this many rows per band: the band of source rows a band of output rows needs is
#: a few rows taller (the filter's taps), computed twice where bands overlap.
MIN_BAND_ROWS = 32

Weights = tuple[np.ndarray, np.ndarray]  # (out, taps) clipped source indices, float64 weights


class Rows(Protocol):
    """An image of ``height`` x ``width`` x ``channels`` float32 computed a band at a time."""

    height: int
    width: int
    channels: int

    def get(self, a: int, b: int) -> np.ndarray:
        """Rows ``a`` to ``b`` (exclusive) as a (b - a, width, channels) float32 array."""
        ...


def band_rows(width: int) -> int:
    """Rows per band of an image ``width`` texels wide."""
    return max(MIN_BAND_ROWS, BAND_TEXELS // max(1, width))


def bands(height: int, width: int) -> Iterator[tuple[int, int]]:
    """Row bands ``(a, b)`` covering ``height`` rows of ``width`` texels."""
    step = band_rows(width)
    for a in range(0, height, step):
        yield a, min(height, a + step)


class ArrayRows:
    """A whole float32 array as a row source."""

    def __init__(self, array: np.ndarray) -> None:
        self.array = array
        self.height, self.width, self.channels = array.shape

    def get(self, a: int, b: int) -> np.ndarray:
        return self.array[a:b]


class PixelRows:
    """Decoded pixels (H, W, C) converted band by band by ``convert`` (uint pixels to
    ``channels`` float32 channels, elementwise along rows). ``direct``, when given, turns
    pixel rows straight into the uint8 rows that the chain's ``emit`` gives for their floats
    (a lookup per code): a base level that is its source is then emitted without them."""

    def __init__(self, pixels: np.ndarray, convert: Callable[[np.ndarray], np.ndarray],
                 channels: int, direct: Callable[[np.ndarray], np.ndarray] | None = None,
                 ) -> None:
        self.pixels = pixels
        self.convert = convert
        self.direct = direct
        self.height, self.width = pixels.shape[:2]
        self.channels = channels

    def get(self, a: int, b: int) -> np.ndarray:
        return self.convert(self.pixels[a:b])


def axis_weights(in_size: int, out_size: int, kernel: Callable[[np.ndarray], np.ndarray],
                 support: float) -> Weights:
    """Source indices (clamp-to-edge) and normalised weights of each output texel along one
    axis: the kernel stretched by the reduction factor (never narrowed when enlarging)."""
    scale = in_size / out_size
    stretch = max(scale, 1.0)  # widen the kernel only when reducing
    radius = support * stretch
    centers = (np.arange(out_size, dtype=np.float64) + 0.5) * scale
    first = np.floor(centers - radius - 0.5).astype(np.int64)
    taps = int(np.ceil(2 * radius)) + 2
    idx = first[:, None] + np.arange(taps)[None, :]
    weights = kernel((idx + 0.5 - centers[:, None]) / stretch)
    weights /= weights.sum(axis=1, keepdims=True)
    return np.clip(idx, 0, in_size - 1), weights


def apply_axis(img: np.ndarray, axis: int, idx: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``img`` filtered along ``axis``: output texel i is the sum over taps k, in order, of
    ``weights[i, k]`` (as float32) times source texel ``idx[i, k]``."""
    shape = [1] * img.ndim
    shape[axis] = len(idx)
    out_shape = (*img.shape[:axis], len(idx), *img.shape[axis + 1 :])
    plan = _strided(idx, weights, img.shape[axis])
    if plan is not None:
        # Same products and sums as below, read through strided views of an edge-padded copy
        # instead of one gathered copy per tap (a 2x reduction has 10 taps). The first
        # product is written, not added to zeros: the same values (0 + x is x; only a sum
        # of zeros may keep a negative zero's sign, which no quantised level shows).
        start, step, before, after = plan
        pad = [(0, 0)] * img.ndim
        pad[axis] = (before, after)
        src = np.pad(img, pad, mode="edge") if before or after else img
        row = weights[0].astype(np.float32)
        cut: list[slice] = [slice(None)] * img.ndim
        out = term = None
        for k in np.flatnonzero(row):  # a zero-weight tap adds zero: skipped (finite texels)
            first = start + before + int(k)
            cut[axis] = slice(first, first + step * (len(idx) - 1) + 1, step)
            if out is None:
                out = np.multiply(src[tuple(cut)], row[k], dtype=np.float32)
                term = np.empty_like(out)
            else:
                out += np.multiply(src[tuple(cut)], row[k], out=term)
        return out if out is not None else np.zeros(out_shape, np.float32)
    out = np.zeros(out_shape, dtype=np.float32)
    for k in range(idx.shape[1]):
        w = weights[:, k].astype(np.float32).reshape(shape)
        if w.any():
            out += w * np.take(img, idx[:, k], axis=axis)
    return out


def _strided(idx: np.ndarray, weights: np.ndarray,
             size: int) -> tuple[int, int, int, int] | None:
    """``(start, step, before, after)`` when every output texel has the same weights and
    ``idx[i, k]`` is ``start + step * i + k`` clamped to ``[0, size)`` (an integer reduction:
    the edge-padding before and after that makes it unclamped), else None."""
    n, taps = idx.shape
    if n < 2 or not np.array_equal(weights, np.broadcast_to(weights[:1], weights.shape)):
        return None
    step = int(idx[-1, -1] - idx[0, 0]) // max(n - 1, 1)
    mid = n // 2
    start = int(idx[mid, 0]) - step * mid
    if step < 1:
        return None
    raw = start + step * np.arange(n)[:, None] + np.arange(taps)[None, :]
    if not np.array_equal(np.clip(raw, 0, size - 1), idx):
        return None
    return start, step, max(0, -start), max(0, int(raw[-1, -1]) - (size - 1))


class ResampledRows:
    """``src`` resampled to ``width`` x ``height`` (horizontal pass, then vertical), with
    ``pre`` applied to the source bands first and ``post`` to the result (both elementwise
    along rows; ``pre`` may change the channel count, ``post`` gives ``channels``). An axis
    whose size does not change is not filtered. ``kernels(reducing)`` picks an axis's
    kernel; ``support`` is its radius."""

    def __init__(
        self,
        src: Rows,
        width: int,
        height: int,
        kernels: Callable[[bool], Callable[[np.ndarray], np.ndarray]],
        support: float,
        *,
        pre: Callable[[np.ndarray], np.ndarray] | None = None,
        post: Callable[[np.ndarray], np.ndarray] | None = None,
        channels: int | None = None,
    ) -> None:
        self.src, self.width, self.height = src, width, height
        self.channels = src.channels if channels is None else channels
        self.pre, self.post = pre, post
        self._h = None if width == src.width else axis_weights(
            src.width, width, kernels(width < src.width), support)
        self._v = None if height == src.height else axis_weights(
            src.height, height, kernels(height < src.height), support)

    def window(self, a: int, b: int) -> tuple[int, int]:
        """The source rows ``[lo, hi)`` that output rows ``[a, b)`` are made from."""
        if self._v is None:
            return a, b
        idx = self._v[0][a:b]
        return int(idx.min()), int(idx.max()) + 1

    def from_window(self, window: np.ndarray, lo: int, a: int, b: int) -> np.ndarray:
        """Output rows ``[a, b)`` from the source rows ``window`` starting at row ``lo``."""
        x = window if self.pre is None else self.pre(window)
        # Filtered on a channel-planar copy when rows are resampled: numpy's loops then run
        # along a row's texels, not over the 3 or 4 channels of each texel of a strided view
        # (the same products and sums; about twice as fast along rows).
        planar = self._h is not None and x.shape[2] > 1
        if planar:
            x = np.ascontiguousarray(np.moveaxis(x, 2, 0))
        if self._h is not None:
            x = apply_axis(x, 2 if planar else 1, *self._h)
        if self._v is not None:
            idx, weights = self._v
            x = apply_axis(x, 1 if planar else 0, idx[a:b] - lo, weights[a:b])
        if planar:
            x = np.ascontiguousarray(np.moveaxis(x, 0, 2))
        return x if self.post is None else self.post(x)

    def get(self, a: int, b: int) -> np.ndarray:
        step = self._piece
        if b - a <= step:
            lo, hi = self.window(a, b)
            return self.from_window(self.src.get(lo, hi), lo, a, b)
        out = np.empty((b - a, self.width, self.channels), np.float32)
        for p in range(a, b, step):
            out[p - a : p - a + step] = self.get(p, min(b, p + step))
        return out

    @property
    def _piece(self) -> int:
        """Output rows computed at a time: their source rows about one band, unless the
        filter's taps would then make the overlap of neighbouring pieces dominate."""
        if self._v is None:
            return band_rows(self.src.width)
        factor = self.src.height / self.height
        taps = self._v[0].shape[1]
        return max(1, math.ceil(max(band_rows(self.src.width), 4 * taps) / factor))


def materialize(rows: Rows) -> np.ndarray:
    """The whole image of a row source, filled band by band."""
    out = np.empty((rows.height, rows.width, rows.channels), np.float32)
    for a, b in bands(rows.height, rows.width):
        out[a:b] = rows.get(a, b)
    return out


Step = Callable[[Rows, int, int], ResampledRows]


class _Emitter:
    """A level's uint8 rows, filled in order from bands of its float rows."""

    def __init__(self, src: Rows, emit: Callable[[np.ndarray], np.ndarray]) -> None:
        self.src, self.emit = src, emit
        self.out: np.ndarray | None = None
        self.done = 0  # rows emitted so far

    def put(self, rows: np.ndarray | None, start: int, end: int) -> None:
        """Emit source rows ``[start, end)`` not yet emitted: from their float ``rows``, or
        (a source with ``direct``, when ``rows`` is None) from its pixels."""
        if end <= self.done:
            return
        direct = getattr(self.src, "direct", None)
        if direct is not None:
            u8 = direct(self.src.pixels[self.done : end])  # type: ignore[attr-defined]
        else:
            assert rows is not None
            u8 = self.emit(rows[self.done - start :])
        if self.out is None:
            self.out = np.empty((self.src.height, self.src.width, u8.shape[2]), u8.dtype)
        self.out[self.done : end] = u8
        self.done = end

    def upto(self, end: int) -> None:
        """Emit every row before ``end`` (computing the bands not emitted yet)."""
        src = self.src
        direct = getattr(src, "direct", None) is not None
        while self.done < end:
            a, b = next(bands(end - self.done, src.width))
            stop = self.done + b - a
            self.put(None if direct else src.get(self.done, stop), self.done, stop)


def stream_chain(
    base: Rows,
    sizes: list[tuple[int, int]],
    step: Step,
    emit: Callable[[np.ndarray], np.ndarray],
) -> Iterator[tuple[np.ndarray, Rows]]:
    """Each level of the chain whose base is ``base`` (of ``sizes[0]``) and whose level
    i + 1 is ``step(level i, width, height)``: ``(emit(level rows), level)`` per level, base
    first. ``emit`` turns a band of float rows into the encoder's uint8 rows. Level i's rows
    are computed once per band (and again where bands' source rows overlap), emitted and
    filtered into level i + 1 in the same pass; levels from 1 on are held as arrays."""
    cur: Rows = base
    for i, (w, h) in enumerate(sizes):
        if (cur.height, cur.width) != (h, w):
            raise ValueError(f"level {i} is {cur.width}x{cur.height}, expected {w}x{h}")
        level = _Emitter(cur, emit)
        nxt = None
        if i + 1 < len(sizes):
            spec = step(cur, *sizes[i + 1])
            nxt = np.empty((spec.height, spec.width, spec.channels), np.float32)
            # bands of the next level's rows sized by the source rows they read
            for a, b in bands(spec.height, cur.width):
                lo, hi = spec.window(a, b)
                level.upto(lo)
                window = cur.get(lo, hi)
                nxt[a:b] = spec.from_window(window, lo, a, b)
                level.put(window, lo, hi)
                del window
        level.upto(h)
        assert level.out is not None
        yield level.out, cur
        del level
        if nxt is not None:
            cur = ArrayRows(nxt)
