"""Which nodes of a Ray cluster are alive, for the Ray executor's node-loss handling.

Ray retries the work of a node that died on the nodes left, but a task or an actor that no
node left can hold (the only GPU node is gone) waits, unscheduled, forever. The executor
polls :class:`NodeWatch` and reports such items as lost with their node instead.
``ray.nodes()`` is a GCS call, which blocks while the GCS is gone: it is given
:data:`NODES_TIMEOUT_S`, and a poll that gets no answer changes nothing (the executor's
:class:`~iblkit.batch.ray_head.HeadWatch` decides whether the head is lost).
"""

from __future__ import annotations

import threading
import time
from typing import Any

#: How often the driver asks the cluster which nodes are alive (seconds): one small GCS
#: request; Ray itself takes longer to declare a node dead (its health checks).
POLL_S = 2.0
#: The longest one poll waits for the node table (seconds).
NODES_TIMEOUT_S = 5.0


class NodeWatch:
    """The cluster's live nodes and their total resources, and the nodes lost since the
    watch began."""

    def __init__(self, ray: Any) -> None:
        self.ray = ray
        self.alive = self._poll() or {}
        self.lost: dict[str, str] = {}  # node id -> its address
        self.polled = time.monotonic()

    def _poll(self) -> dict[str, tuple[str, dict[str, float]]] | None:
        """The live nodes, or None when the GCS gave no answer in time."""
        box: list[Any] = []

        def ask() -> None:
            try:
                box.append(self.ray.nodes())
            except Exception as exc:  # raised in the caller's thread below
                box.append(exc)

        # a daemon thread: one left blocked on a vanished GCS does not hold the exit
        asker = threading.Thread(target=ask, name="iblkit-ray-nodes", daemon=True)
        asker.start()
        asker.join(NODES_TIMEOUT_S)
        if not box:
            return None
        if isinstance(box[0], Exception):
            raise box[0]
        return {n["NodeID"]: (str(n.get("NodeManagerAddress", "?")), n.get("Resources") or {})
                for n in box[0] if n.get("Alive")}

    def refresh(self, force: bool = False) -> bool:
        """Poll (at most every :data:`POLL_S` seconds unless ``force``); True if it did."""
        now = time.monotonic()
        if not force and now - self.polled < POLL_S:
            return False
        self.polled = now
        alive = self._poll()
        if alive is None:
            return False
        self.lost.update((k, v[0]) for k, v in self.alive.items() if k not in alive)
        self.alive = alive
        return True

    def can_run(self, cpus: float, gpus: float) -> bool:
        """Whether some live node is big enough for one worker of ``cpus`` CPUs and
        ``gpus`` GPUs (its totals: busy nodes free up, missing ones never come)."""
        return any(float(res.get("CPU", 0)) >= cpus and float(res.get("GPU", 0)) >= gpus
                   for _, res in self.alive.values())

    def named(self, text: str) -> str | None:
        """The nodes that ``text`` (an error of Ray's) names by id, as ``node ADDR (ID8)``;
        None when it names none this watch has seen."""
        known = {k: v[0] for k, v in self.alive.items()} | self.lost
        return _names({k: a for k, a in known.items() if k in text})

    def describe_lost(self) -> str:
        """``node ADDR (ID8) was lost`` (or ``nodes ... were lost``) for every lost node."""
        names = _names(self.lost) or "no node"
        return f"{names} {'was' if len(self.lost) < 2 else 'were'} lost"


def _names(nodes: dict[str, str]) -> str | None:
    if not nodes:
        return None
    text = ", ".join(f"{addr} ({k[:8]})" for k, addr in nodes.items())
    return f"node {text}" if len(nodes) == 1 else f"nodes {text}"
