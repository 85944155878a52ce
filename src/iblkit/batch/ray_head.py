"""Whether the Ray head (its GCS) and the driver's own raylet still answer, for the Ray
executor's head-loss handling.

When the GCS goes away, Ray's GCS calls in the driver (``ray.nodes()``, actor creation)
block, and Ray itself ends the driver process, with no report, once the GCS has not
answered for ``RAY_gcs_rpc_server_reconnect_timeout_s`` (60 s by default, read from the
driver's environment). When the driver's raylet goes away (the driver runs on the head and
the head's processes died), the next ``ray.put`` ends the driver at once. So the executor
asks :class:`HeadWatch` before every Ray call that needs either, with a plain TCP connect
to each one's gRPC port (a connect and close, which gRPC servers ignore), and reports the
unfinished items itself well before Ray's own deadline.
"""

from __future__ import annotations

import os
import socket
import time
from typing import Any

#: How long the GCS may not answer before the head counts as lost (seconds): a GCS with
#: fault tolerance (HA Redis) restarts within it; capped at a quarter of Ray's reconnect
#: timeout, so the executor always decides (and writes the report) before Ray ends it.
GRACE_S = 10.0
#: How often the GCS is probed (seconds) and how long one probe's connect may take.
CHECK_S = 1.0
CONNECT_S = 1.0
#: Ray's setting (its case matters: Ray reads ``RAY_<config name>``) and its default (s).
RECONNECT_ENV = "RAY_gcs_rpc_server_reconnect_timeout_s"
RAY_RECONNECT_S = 60.0


def reconnect_timeout() -> float:
    """How long Ray lets this process go without the GCS before ending it (seconds)."""
    try:
        value = float(os.environ.get(RECONNECT_ENV, ""))
    except ValueError:
        return RAY_RECONNECT_S
    return value if value > 0 else RAY_RECONNECT_S


def _split(address: str) -> tuple[str, int] | None:
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        return None
    return host.strip("[]") or "127.0.0.1", int(port)


def _connect(address: tuple[str, int]) -> str:
    """``"open"``, ``"refused"`` (nothing listens) or ``"silent"`` (no answer within
    :data:`CONNECT_S`, or another socket error)."""
    try:
        with socket.create_connection(address, timeout=CONNECT_S):
            return "open"
    except ConnectionRefusedError:
        return "refused"
    except OSError:
        return "silent"


def answers(address: tuple[str, int] | None) -> bool:
    """Whether something accepts a TCP connection at ``address`` within :data:`CONNECT_S`
    (None: nothing to check, so yes)."""
    return address is None or _connect(address) == "open"


def refuses(address: tuple[str, int] | None) -> bool:
    """Whether nothing listens at ``address`` (its process is gone). A connect that only
    times out (a full backlog on a busy machine) is not a refusal."""
    return address is not None and _connect(address) == "refused"
    try:
        with socket.create_connection(address, timeout=CONNECT_S):
            return False
    except ConnectionRefusedError:
        return True
    except OSError:
        return False


class HeadWatch:
    """Whether the cluster's head is lost, judged from the driver: its GCS not answering
    for the grace period, or the driver's own raylet gone (it never comes back)."""

    def __init__(self, gcs_address: str | None, raylet: tuple[str, int] | None,
                 grace_s: float | None = None) -> None:
        self.address = gcs_address or "?"
        self.gcs = _split(gcs_address) if gcs_address else None
        self.raylet = raylet
        self.grace = min(GRACE_S, reconnect_timeout() / 4) if grace_s is None else grace_s
        self.checked = -float("inf")
        self.down_since: float | None = None  # when the GCS first did not answer
        self.lost: str | None = None

    @classmethod
    def of(cls, ray: Any) -> HeadWatch:
        """The watch for the driver that ``ray`` has connected; one that checks nothing
        where Ray does not say where its GCS and raylet are."""
        node = getattr(getattr(getattr(getattr(ray, "_private", None), "worker", None),
                               "global_worker", None), "node", None)
        try:
            gcs = str(node.gcs_address)
            raylet = (str(node.node_ip_address), int(node.node_manager_port))
        except (AttributeError, AssertionError, TypeError, ValueError):
            return cls(None, None)
        return cls(gcs, raylet if raylet[1] > 0 else None)

    @property
    def answering(self) -> bool:
        """The GCS answered the last probe: GCS calls and submissions may go ahead."""
        return self.lost is None and self.down_since is None

    def check(self, now: float | None = None) -> str | None:
        """Why the head is lost (one line naming its GCS address), or None. Probes the
        raylet every call (Ray ends the driver if it submits to a dead one) and the GCS at
        most every :data:`CHECK_S` seconds."""
        if self.lost is not None:
            return self.lost
        now = time.monotonic() if now is None else now
        if refuses(self.raylet):  # the driver's own node: a refusal is its raylet's death
            gcs_up = answers(self.gcs)
            self.lost = (f"the head node {self.address} was lost (its GCS and the driver's "
                         "raylet are gone)" if not gcs_up else
                         f"the driver's raylet is gone (head {self.address})")
            return self.lost
        if now - self.checked >= CHECK_S:
            self.checked = now
            if answers(self.gcs):
                self.down_since = None
            elif self.down_since is None:
                self.down_since = now
        if self.down_since is not None and now - self.down_since >= self.grace:
            self.lost = (f"the head node {self.address} was lost (its GCS did not answer "
                         f"for {self.grace:g} s)")
        return self.lost
