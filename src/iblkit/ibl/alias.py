"""Environment importance sampling: an alias table over equirect cells with an exact PDF.

The sphere is cut into ``width × height`` cells of the equirect grid (⌊W/2⌋ × ⌊H/2⌋, at least
1 × 1). Cell ``i`` gets weight ``w_i = L_i · Ω_i``: its 2×2 box-filtered Rec.709 luminance times
its exact solid angle. A sample picks a cell with probability ``w_i / Σw`` (Vose alias table,
built with prefix sums instead of a Python loop) and then a point uniform in solid angle inside
the cell, so the density is ``pdf(ω) = (w_i / Σw) / Ω_i = L_i / total`` for the cell containing
ω — exactly the density ``sample`` draws from. See docs/alias.md for the file format.
"""

from __future__ import annotations

import math
import os
import struct
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from iblkit.atomic import atomic_write_bytes
from iblkit.errors import FormatError, InputError, UsageError

MAGIC = b"IBLKALIA"
VERSION = 1
HEADER = struct.Struct("<8sIIIIfI")  # magic, version, width, height, flags, total, count
HEADER_SIZE = HEADER.size  # 32
#: One table entry; the std430 array stride of WGSL ``struct {f32, u32, f32}`` is 12.
ENTRY_DTYPE = np.dtype([("prob", "<f4"), ("alias", "<u4"), ("pdf", "<f4")])
#: Flag bit: the map had no energy, so the table samples the sphere uniformly.
FLAG_UNIFORM = 1
LUMA = (0.2126, 0.7152, 0.0722)
_ROW_CHUNK = 64  # source rows per luminance pass: ~6 MB of temporaries per pass at 8k
#: Threads for the luminance passes (each pass's bytes do not depend on the split).
_LUMA_THREADS = max(1, min(4, os.cpu_count() or 1))
_F32_MAX = float(np.finfo(np.float32).max)


def row_edges(height: int) -> tuple[np.ndarray, np.ndarray]:
    """(1 − cos θ_k, 1 + cos θ_k) for the ``height + 1`` row edges θ_k = π k / height.

    Written as 2 sin² of half angles so both stay accurate next to their pole.
    """
    k = np.arange(height + 1, dtype=np.float64)
    a = 2.0 * np.sin(0.5 * np.pi * k / height) ** 2
    b = 2.0 * np.sin(0.5 * np.pi * (height - k) / height) ** 2
    return a, b


def cell_solid_angles(width: int, height: int) -> np.ndarray:
    """Exact solid angle of each cell row, (2π / width)·(cos θ0 − cos θ1), shape (height,)."""
    a, _ = row_edges(height)
    return (2.0 * np.pi / width) * np.diff(a)


def _cell_luminance(rgb: np.ndarray, width: int, height: int) -> np.ndarray:
    """Mean Rec.709 luminance of each cell's source block (2×2, or 1 along a size-1 axis).

    Row chunks are independent and numpy frees the GIL inside each, so they run on a few
    threads; every chunk does the same operations as a serial pass (same bytes).
    """
    bh = 2 if rgb.shape[0] >= 2 else 1
    bw = 2 if rgb.shape[1] >= 2 else 1
    luma = np.array(LUMA, np.float32)
    out = np.empty((height, width), np.float64)
    step = _ROW_CHUNK // bh

    def chunk(y0: int) -> None:
        y1 = min(height, y0 + step)
        blk = rgb[y0 * bh : y1 * bh, : width * bw]
        if blk.dtype == np.float16:  # half input (a bake's EXR): the float32 path's values
            blk = blk.astype(np.float32)
        with np.errstate(over="ignore"):  # only near FLT_MAX; the caller rejects an inf total
            lum = np.maximum(blk, np.float32(0)) @ luma
        if bh == 2:
            lum = np.add(lum[0::2], lum[1::2], dtype=np.float64)
        if bw == 2:
            lum = lum[:, 0::2] + lum[:, 1::2]
        out[y0:y1] = lum

    starts = range(0, height, step)
    workers = min(len(starts), _LUMA_THREADS)
    if workers <= 1:
        for y0 in starts:
            chunk(y0)
    else:
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="iblkit-luma") as pool:
            list(pool.map(chunk, starts))  # list(): re-raise a chunk's error here
    out *= 1.0 / (bh * bw)
    return out


def alias_from_weights(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A valid alias table (prob, alias) for weights ≥ 0 with a positive sum, in O(N log N).

    This is the "sweep" form of Vose's method with every step in closed form. Light cells
    (norm < 1) are filled in index order by heavy cells in index order; with P(i) the summed
    deficit of the lights before light i and E(j) the summed excess of heavies up to j:
    heavy j keeps prob 1 − (P(i*) − E(j)), i* the first light index with P(i*) ≥ E(j), and
    aliases heavy j + 1 (the last heavy keeps 1); light i aliases the first heavy with
    E(j) > P(i), i.e. heavy #{j : i*(j) ≤ i}. The masses telescope, so the induced
    distribution is weights / Σweights up to rounding (docs/alias.md has the proof).
    """
    norm = np.array(weights, np.float64).ravel()  # a copy: the sweep works in place
    prob = np.empty(norm.size, np.float64)
    alias = np.empty(norm.size, np.uint32)
    _sweep(norm, prob, alias)
    return prob, alias


def _sweep(norm: np.ndarray, prob: np.ndarray, alias: np.ndarray) -> None:
    """Fill ``prob`` and ``alias`` for the float64 weights ``norm``, which it overwrites.

    The outputs may be float32/uint32 field views of the file's entries: writing there
    directly keeps the peak memory of an 8k map's table (8.4 M cells) near 400 MB.
    """
    if not (np.all(np.isfinite(norm)) and np.all(norm >= 0) and norm.sum() > 0):
        raise UsageError("alias_from_weights", "weights must be finite, >= 0, with a positive sum")
    n = norm.size
    norm *= n / norm.sum()
    heavy = norm >= 1.0
    if not heavy.any():  # every weight equal up to rounding
        heavy[int(np.argmax(norm))] = True
    heavies = np.flatnonzero(heavy)
    np.logical_not(heavy, out=heavy)
    lights = np.flatnonzero(heavy)
    del heavy
    # Use the f32 light probs the file stores, so heavies absorb exactly what lights give away.
    light_prob = norm[lights].astype(np.float32).astype(np.float64)
    excess = norm[heavies]
    del norm
    excess -= 1.0
    np.cumsum(excess, out=excess)  # E(0..b-1), inclusive
    deficit = np.zeros(lights.size + 1)
    np.cumsum(1.0 - light_prob, out=deficit[1:])  # P(0..a)
    first = np.searchsorted(deficit, excess, side="left")  # i*(j); a + 1 when P never reaches
    done = first <= lights.size

    donor = np.cumsum(np.bincount(first, minlength=lights.size + 2)[: lights.size])
    np.minimum(donor, heavies.size - 1, out=donor)  # rounding can push the last lights past E
    prob[lights] = light_prob
    del light_prob
    alias[lights] = heavies[donor]
    del donor, lights

    np.minimum(first, deficit.size - 1, out=first)
    keep = deficit[first]
    del first, deficit
    np.subtract(1.0, np.subtract(keep, excess, out=keep), out=keep)
    keep[~done] = 1.0
    keep[-1] = 1.0
    del excess
    prob[heavies] = np.clip(keep, 0.0, 1.0, out=keep)
    del keep
    nxt = np.where(done, np.append(heavies[1:], heavies[-1]), heavies)
    alias[heavies] = nxt


def pick_bucket(r: np.ndarray, count: int) -> np.ndarray:
    """Bucket ⌊⌊r·2³²⌋·count / 2³²⌋ for uniforms r in [0, 1), in exact integer arithmetic.

    This equals ⌊r·count⌋ up to 2⁻³² in r, and the WGSL snippet computes it bit for bit (a
    32×32-bit high product), where an f32 product r·count would round to neighbouring buckets
    once count nears 2²⁴.
    """
    fixed = np.clip(np.floor(np.asarray(r, np.float64) * 2.0**32), 0, 2.0**32 - 1)
    return ((fixed.astype(np.uint64) * np.uint64(count)) >> np.uint64(32)).astype(np.int64)


def _induced(entries: np.ndarray) -> np.ndarray:
    """Probability of each cell under the table: (p_i + Σ_{alias_j = i} (1 − p_j)) / N."""
    prob = entries["prob"].astype(np.float64)
    n = prob.size
    give = np.bincount(entries["alias"], weights=1.0 - prob, minlength=n)
    return (prob + give) / n


class AliasTable:
    """Importance sampler of an equirect environment; see the module docstring."""

    def __init__(self, width: int, height: int, total: float, flags: int, entries: np.ndarray):
        self.width = int(width)
        self.height = int(height)
        #: Σ_i L_i·Ω_i (f32): the cell quadrature of ∫ luminance dω, in luminance·sr.
        self.total = float(np.float32(total))
        self.flags = int(flags)
        self.entries = entries
        self.entries.flags.writeable = False

    @property
    def count(self) -> int:
        return self.width * self.height

    @property
    def uniform(self) -> bool:
        """True when the map had no energy and the table samples the sphere uniformly."""
        return bool(self.flags & FLAG_UNIFORM)

    @classmethod
    def from_equirect(cls, rgb: np.ndarray, source: str = "<array>") -> AliasTable:
        """Build from unclamped (H, W, 3) float radiance; negative channels count as 0.

        NaN or Inf raise InputError(source, ...). Width and height below 2 give one cell
        along that axis; a map whose weights are all zero gives the uniform sphere sampler.
        """
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
            raise InputError(source, f"expected an (H, W, 3) radiance array, got {rgb.shape}")
        if not np.issubdtype(rgb.dtype, np.floating):
            raise InputError(source, f"expected float radiance, got {rgb.dtype}")
        # a finite float64 sum means every value is finite (no full-size mask on the common
        # path: an 8k map is 100 M values); only float64 input near its max can overflow it
        if not np.isfinite(np.add.reduce(rgb, axis=None, dtype=np.float64)):
            bad = rgb.size - int(np.count_nonzero(np.isfinite(rgb)))
            if bad:
                raise InputError(source, f"{bad} non-finite radiance values (NaN or Inf)")
        width, height = max(1, rgb.shape[1] // 2), max(1, rgb.shape[0] // 2)
        lum = _cell_luminance(rgb, width, height)
        omega = cell_solid_angles(width, height)
        weights = (lum * omega[:, None]).ravel()
        total = float(weights.sum())
        if not total <= _F32_MAX:
            raise InputError(source, f"total luminance {total:.3g} overflows float32")
        entries = np.empty(weights.size, ENTRY_DTYPE)
        # energy too small for the file's f32 total counts as none (the loader needs total > 0)
        if np.float32(total) > 0.0:
            flags = 0
            # (w_i / Σw) / Ω_i, divided in float64 and stored as float32 without a temporary
            np.divide(lum.ravel(), total, out=entries["pdf"], casting="same_kind")
        else:  # no energy: weight cells by solid angle, i.e. uniform on the sphere
            flags, total = FLAG_UNIFORM, 0.0
            weights = np.repeat(omega, width)
            entries["pdf"] = 1.0 / weights.sum()
        del lum
        _sweep(weights, entries["prob"], entries["alias"])  # consumes ``weights``
        return cls(width, height, total, flags, entries)

    # -- sampling -----------------------------------------------------------------------------

    def sample(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Directions (N, 3) float64 and their solid-angle pdf (N,) from uniforms (N, 4).

        u[:, 0] picks the bucket (see ``pick_bucket``), u[:, 1] < prob keeps the bucket's own
        cell, else its alias; u[:, 2] gives φ and u[:, 3] cos θ inside the cell (uniform in solid
        angle within the cell). alias_sample.wgsl computes the same for f32 uniforms.
        """
        u = np.asarray(u, dtype=np.float64)
        if u.ndim != 2 or u.shape[1] != 4:
            raise UsageError("AliasTable.sample", f"u must have shape (N, 4), got {u.shape}")
        idx = pick_bucket(u[:, 0], self.count)
        take = u[:, 1] < self.entries["prob"][idx]
        cell = np.where(take, idx, self.entries["alias"][idx].astype(np.int64))
        px, py = cell % self.width, cell // self.width
        phi = ((px + u[:, 2]) / self.width - 0.5) * (2.0 * np.pi)
        a_edge, b_edge = row_edges(self.height)
        r = u[:, 3]
        north = 2 * py + 1 <= self.height  # measure cos θ from the nearer pole, for precision
        a = a_edge[py] * (1.0 - r) + a_edge[py + 1] * r
        b = b_edge[py] * (1.0 - r) + b_edge[py + 1] * r
        t = np.where(north, a, b)
        cos_t = np.where(north, 1.0 - a, b - 1.0)
        sin_t = np.sqrt(np.maximum(t * (2.0 - t), 0.0))
        dirs = np.stack([sin_t * np.cos(phi), cos_t, sin_t * np.sin(phi)], axis=-1)
        return dirs, self.entries["pdf"][cell].astype(np.float64)

    def cell_of(self, directions: np.ndarray) -> np.ndarray:
        """Index of the cell containing each direction (N, 3); need not be normalised."""
        d = np.asarray(directions, dtype=np.float64)
        if d.ndim != 2 or d.shape[1] != 3:
            raise UsageError("AliasTable.pdf", f"directions must be (N, 3), got {d.shape}")
        u = np.arctan2(d[:, 2], d[:, 0]) / (2.0 * np.pi) + 0.5
        v = np.arctan2(np.hypot(d[:, 0], d[:, 2]), d[:, 1]) / np.pi  # θ/π, exact near poles
        px = np.clip((u * self.width).astype(np.int64), 0, self.width - 1)
        py = np.clip((v * self.height).astype(np.int64), 0, self.height - 1)
        return py * self.width + px

    def pdf(self, directions: np.ndarray) -> np.ndarray:
        """Solid-angle density (N,) float64 of ``sample`` at each direction (0 on black cells)."""
        return self.entries["pdf"][self.cell_of(directions)].astype(np.float64)

    # -- file format --------------------------------------------------------------------------

    def to_bytes(self) -> bytes:
        head = HEADER.pack(
            MAGIC, VERSION, self.width, self.height, self.flags, self.total, self.count
        )
        return head + self.entries.tobytes()

    def save(self, path: str | os.PathLike[str]) -> Path:
        return atomic_write_bytes(path, self.to_bytes())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> AliasTable:
        try:
            data = Path(path).read_bytes()
        except OSError as exc:
            raise InputError(path, f"cannot read: {exc.strerror or exc}") from exc
        return cls.from_bytes(data, source=str(path))

    @classmethod
    def from_bytes(cls, data: bytes | memoryview, source: str = "<bytes>") -> AliasTable:
        """Parse and validate a table file; any violation raises FormatError(source, why)."""
        data = memoryview(data).cast("B")
        if len(data) < HEADER_SIZE:
            raise FormatError(
                source, f"truncated: header needs {HEADER_SIZE} bytes, file has {len(data)}"
            )
        magic, version, width, height, flags, total, count = HEADER.unpack_from(data)
        if magic != MAGIC:
            raise FormatError(source, "not an alias table (bad magic)")
        if version != VERSION:
            raise FormatError(source, f"unsupported version {version} (expected {VERSION})")
        if width == 0 or height == 0:
            raise FormatError(source, f"empty table {width}x{height}")
        if count != width * height:
            raise FormatError(source, f"entry count {count} != width*height {width * height}")
        if flags & ~FLAG_UNIFORM:
            raise FormatError(source, f"unknown flags 0x{flags:x}")
        if not (math.isfinite(total) and total >= 0.0):
            raise FormatError(source, f"total {total} is not a finite value >= 0")
        # A map with energy has total > 0; only the uniform (black-map) table has total 0.
        if flags & FLAG_UNIFORM and total != 0.0:
            raise FormatError(source, f"uniform flag set but total is {total}, not 0")
        if not flags & FLAG_UNIFORM and total == 0.0:
            raise FormatError(source, "total is 0 but the uniform flag is not set")
        size = HEADER_SIZE + count * ENTRY_DTYPE.itemsize
        if len(data) != size:
            state = "truncated" if len(data) < size else "trailing bytes"
            raise FormatError(
                source, f"{state}: {count} entries need {size} bytes, file has {len(data)}"
            )
        entries = np.frombuffer(data, ENTRY_DTYPE, count, HEADER_SIZE).copy()
        _check_entries(entries, width, height, source)
        if flags & FLAG_UNIFORM:
            _check_uniform(entries["pdf"], width, height, source)
        return cls(width, height, total, flags, entries)


def _check_uniform(pdf: np.ndarray, width: int, height: int, source: str) -> None:
    """A uniform table's pdf is 1 / (sum of the cell solid angles) = 1/(4π) in every cell."""
    want = 1.0 / float(cell_solid_angles(width, height).sum() * width)
    bad = np.abs(pdf.astype(np.float64) - want) > 1e-5 * want
    if bad.any():
        i = _first(bad)
        raise FormatError(source, f"uniform flag set but entry {i} has pdf {pdf[i]}, "
                                  f"not {want:.7g}")


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _check_entries(entries: np.ndarray, width: int, height: int, source: str) -> None:
    prob, alias, pdf = entries["prob"], entries["alias"], entries["pdf"]
    bad = ~((prob >= 0.0) & (prob <= 1.0))  # also catches NaN
    if bad.any():
        i = _first(bad)
        raise FormatError(source, f"entry {i}: prob {prob[i]} outside [0, 1]")
    bad = alias >= entries.size
    if bad.any():
        i = _first(bad)
        raise FormatError(source, f"entry {i}: alias {alias[i]} out of range ({entries.size})")
    bad = ~(np.isfinite(pdf) & (pdf >= 0.0))
    if bad.any():
        i = _first(bad)
        raise FormatError(source, f"entry {i}: pdf {pdf[i]} is not a finite value >= 0")
    # The stored pdf must be the density the table actually samples (catches bit rot).
    omega = np.repeat(cell_solid_angles(width, height), width)
    want = pdf.astype(np.float64) * omega
    got = _induced(entries)
    bad = np.abs(got - want) > 1e-4 * want + 1e-6 / entries.size
    if bad.any():
        i = _first(bad)
        why = f"entry {i}: stored pdf disagrees with the table ({want[i]:.6g} vs {got[i]:.6g})"
        raise FormatError(source, why)
