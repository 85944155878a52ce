"""The memory bound of a batch's bakes on one GPU context.

The bakes run on a few threads; :meth:`BakeGates.hold` lets a bake load its map only while
the maps held in memory stay within a texel budget (a map is held from its load until its
bake has read back its cubes and the alias table and SH are built). A bake without gates
(``bake_environment(gates=None)``) runs as before; the gates change when a bake loads,
never what it computes, so the bytes are the same.

No gate orders the bakes' GPU phases: with wgpu-native, while one thread waits for the GPU
(any buffer map: the bake's wait, its read-backs) another thread's ``queue.write_texture`` and
``queue.submit`` wait too (the device's poll holds its fence lock; the queue-lock benchmark
measures it), so a bake's upload cannot overlap another's GPU wait on a shared device. A gate
that let the next bake upload as soon as the last one submitted only lined the uploads up
behind the GPU waits (2-core VM, 12-map batches, with three bake threads: 0.55-0.98x the
maps/s of two bakes without it), so there is none.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

from iblkit.budget import Budget

#: Texels of source maps held at once by default: two 8192×4096 maps (~0.8 GB of working set
#: each, as two bakes in flight held before the budget); smaller maps are bounded by the
#: executor's bake threads. A map larger than the budget still runs, alone.
DEFAULT_HELD_TEXELS = 2 * 8192 * 4096


@dataclass
class BakeGates:
    """Shared by the bakes of one batch; counts what it let through (for tests and reports)."""

    held_texels: int = DEFAULT_HELD_TEXELS
    _maps: Budget = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._maps = Budget(lambda: self.held_texels)

    @property
    def peak_held(self) -> int:
        """Most maps held in memory at once so far."""
        return self._maps.peak_items

    @property
    def maps_held(self) -> int:
        """Maps held now."""
        return self._maps.items

    @property
    def texels_held(self) -> int:
        """Their texels."""
        return self._maps.held

    def hold(self, texels: int) -> contextlib.AbstractContextManager[None]:
        """Hold one map of ``texels`` from its load until the block ends (waits for room)."""
        return self._maps.reserve(texels)
