"""Peak resident memory of the calling process alone, in MB.

``ru_maxrss`` survives execve, so a child that pytest spawns (vfork + exec) would report the
parent's peak; the kernel's VmHWM belongs to the child's own address space.
"""

from __future__ import annotations

import resource


def peak_mb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # not Linux: best effort
