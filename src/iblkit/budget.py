"""Work in flight that reserves part of a budget: one rule for memory bounds across threads.

:class:`Budget` counts the amounts that work in flight has reserved. A reservation waits while
it would take the total past the budget and something else is held; alone it always runs (an
item that a check let through must not wait for ever). Reservations are admitted in the order
they asked: a small one that would fit waits behind a larger one already waiting, so the larger
one is not starved by a stream of small ones (it would otherwise run last, alone). The texture
pipelines share one for their modelled memory (``io.memory.TEXTURES``), a batch's bakes one for
their maps' texels (``ibl.bake_gates``).
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from collections import deque
from collections.abc import Callable, Iterator

from iblkit.timing import section


class Budget:
    """Amounts reserved within ``limit()`` (read at each reservation); ``wait_stage``: the
    stage name a waiting reservation reports to the caller's clock (iblkit.timing)."""

    def __init__(self, limit: Callable[[], int], wait_stage: str | None = None) -> None:
        self.limit = limit
        self.wait_stage = wait_stage
        self.held = 0  # amount reserved now
        self.items = 0  # reservations now
        self.peak_items = 0  # most reservations at once so far
        self._cond = threading.Condition()
        self._tickets = itertools.count()
        self._waiting: deque[int] = deque()  # tickets of reservations not yet admitted

    @property
    def waiting(self) -> int:
        """Reservations waiting for room now."""
        with self._cond:
            return len(self._waiting)

    def _admits(self, ticket: int, amount: int) -> bool:
        first = self._waiting[0] == ticket
        return first and (self.items == 0 or self.held + amount <= self.limit())

    @contextlib.contextmanager
    def reserve(self, amount: int) -> Iterator[None]:
        """Hold ``amount`` until the block ends, after waiting for room (first come, first
        admitted)."""
        with self._cond:
            ticket = next(self._tickets)
            self._waiting.append(ticket)
            try:
                if not self._admits(ticket, amount):
                    with (section(self.wait_stage) if self.wait_stage
                          else contextlib.nullcontext()):
                        self._cond.wait_for(lambda: self._admits(ticket, amount))
            finally:
                self._waiting.remove(ticket)  # admitted or interrupted: the next may go
                self._cond.notify_all()
            self.held += amount
            self.items += 1
            self.peak_items = max(self.peak_items, self.items)
        try:
            yield
        finally:
            with self._cond:
                self.held -= amount
                self.items -= 1
                self._cond.notify_all()
