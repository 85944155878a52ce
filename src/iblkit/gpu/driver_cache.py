"""Mesa's on-disk shader cache: a usable folder, and its writes finished before exit.

lavapipe (Mesa's CPU Vulkan driver) compiles a compute pipeline with LLVM at its first
dispatch, seconds for the BC6H encoder on a small CPU, and keeps the machine code in Mesa's
disk cache so that later processes skip the compile. Two things lose that cache:

- with no writable cache folder (``$XDG_CACHE_HOME``, else the home folder's ``.cache``) Mesa
  silently keeps none, so every process compiles again;
- Mesa writes entries on minimum-priority threads and drops the jobs still queued when the
  process exits, so on a busy machine a cold bake ends before they run and the next one
  compiles again.

:func:`prepare` points Mesa at iblkit's cache folder when its own is unusable; :func:`settle`
(run at exit) gives the writer threads normal priority where allowed and waits, briefly, until
they are idle. Neither changes anything on other drivers.
"""

from __future__ import annotations

import contextlib
import os
import pwd
import sys
import time
from pathlib import Path

#: Environment variables through which the user already chose Mesa's cache behaviour.
_USER_CHOICE = ("MESA_SHADER_CACHE_DIR", "MESA_GLSL_CACHE_DIR", "MESA_SHADER_CACHE_DISABLE",
                "MESA_GLSL_CACHE_DISABLE")
_WRITER_PREFIX = "disk$"  # Mesa names its cache writer threads disk$0, disk$1, ...


def mesa_default_dir() -> Path:
    """Where Mesa puts its cache without ``MESA_SHADER_CACHE_DIR`` (its own lookup order)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "mesa_shader_cache"
    return Path(pwd.getpwuid(os.getuid()).pw_dir) / ".cache" / "mesa_shader_cache"


def _writable(folder: Path) -> bool:
    """Whether ``folder`` exists writable, or could be created under a writable ancestor."""
    for p in (folder, *folder.parents):
        if p.exists():
            return p.is_dir() and os.access(p, os.W_OK | os.X_OK)
    return False


def prepare() -> None:
    """Before the driver loads: give Mesa iblkit's cache folder if its own is unusable."""
    if not sys.platform.startswith("linux") or any(os.environ.get(v) for v in _USER_CHOICE):
        return
    try:
        if _writable(mesa_default_dir()):
            return
    except (KeyError, OSError):  # no passwd entry for this uid: Mesa has no folder either
        pass
    from iblkit.cache import cache_root

    root = cache_root()
    if _writable(root):
        os.environ["MESA_SHADER_CACHE_DIR"] = str(root)  # Mesa adds mesa_shader_cache/


def _writers() -> list[int]:
    tids = []
    with contextlib.suppress(OSError):
        for tid in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError), open(f"/proc/self/task/{tid}/comm") as f:
                if _WRITER_PREFIX in f.read():
                    tids.append(int(tid))
    return tids


def _busy(tid: int) -> bool:
    """A writer waiting for work sleeps (S); one with a job queued is runnable or in I/O."""
    try:
        with open(f"/proc/self/task/{tid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("S", "I")


def settle(timeout_s: float = 3.0, poll_s: float = 0.01) -> bool:
    """Wait until Mesa's cache writer threads of this process are idle (True) or time runs out.

    Their minimum priority is lifted first where the OS allows it (root, CAP_SYS_NICE).
    Idle must be seen on two polls in a row, so a writer that is just waking is not missed.
    """
    tids = _writers()
    if not tids:
        return True
    for tid in tids:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            os.setpriority(os.PRIO_PROCESS, tid, 0)
    deadline = time.monotonic() + timeout_s
    idle_polls = 0
    while idle_polls < 2:
        idle_polls = 0 if any(_busy(t) for t in tids) else idle_polls + 1
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)
    return True
