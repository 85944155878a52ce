"""Gates that turn the bakes of a batch into a pipeline on one GPU context.

The bakes run on a few threads; the gates order their phases so that while map i is on the
GPU, map i+1 loads and then uploads and records (the next submission is ready when the GPU
is free), and map i-1 is read back, encoded and written:

- ``load``: reading and decoding the source, entered only while the maps held in memory stay
  within a texel budget (the memory bound: a map is held from its load until its bake has
  read back its cubes and the alias table and SH are built);
- ``feed``: upload, recording and submission, one bake at a time (two bakes recording at
  once would both submit later; the GPU wait and everything after it is outside the gate).

A bake without gates (``bake_environment(stages=None)``) runs as before; the gates change
when phases run, never what they compute, so the bytes are the same.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field

#: Texels of source maps held at once by default: two 8192×4096 maps (~0.8 GB of working set
#: each, as two bakes in flight held before the pipeline); smaller maps are bounded by the
#: executor's bake threads. A map larger than the budget still runs, alone.
DEFAULT_HELD_TEXELS = 2 * 8192 * 4096


@dataclass
class BakeGates:
    """Shared by the bakes of one batch; counts what it let through (for tests and reports)."""

    held_texels: int = DEFAULT_HELD_TEXELS
    #: Most maps held in memory at once, and most bakes feeding the GPU at once, so far.
    peak_held: int = 0
    peak_feeding: int = 0
    _held: int = 0
    _held_count: int = 0
    _feeding: int = 0
    _cond: threading.Condition = field(default_factory=threading.Condition)
    _feed: threading.Lock = field(default_factory=threading.Lock)

    @contextlib.contextmanager
    def hold(self, texels: int) -> Iterator[None]:
        """Hold one map of ``texels`` from its load until the block ends (waits for room)."""
        with self._cond:
            self._cond.wait_for(lambda: self._held_count == 0
                                or self._held + texels <= self.held_texels)
            self._held += texels
            self._held_count += 1
            self.peak_held = max(self.peak_held, self._held_count)
        try:
            yield
        finally:
            with self._cond:
                self._held -= texels
                self._held_count -= 1
                self._cond.notify_all()

    @contextlib.contextmanager
    def feed(self) -> Iterator[None]:
        """Upload, record and submit: one bake at a time."""
        with self._feed:
            with self._cond:
                self._feeding += 1
                self.peak_feeding = max(self.peak_feeding, self._feeding)
            try:
                yield
            finally:
                with self._cond:
                    self._feeding -= 1
