"""Keep display probing quiet on headless machines.

wgpu enumerates every backend, and Mesa's drivers try to reach a Wayland display while doing
so; with no XDG_RUNTIME_DIR, libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set"
several times per process. iblkit only computes, so it gives such processes a private,
empty runtime folder (mode 0700, as libwayland requires) and the probe fails silently.
"""

from __future__ import annotations

import os
import sys
import tempfile


def quiet_display_probes() -> None:
    if not sys.platform.startswith("linux") or os.environ.get("XDG_RUNTIME_DIR"):
        return
    os.environ.setdefault("EGL_PLATFORM", "surfaceless")
    folder = os.path.join(tempfile.gettempdir(), f"iblkit-runtime-{os.getuid()}")
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        st = os.stat(folder)
        if st.st_uid != os.getuid() or st.st_mode & 0o077:
            return  # someone else's or too open: leave the environment alone
    except OSError:
        return
    os.environ["XDG_RUNTIME_DIR"] = folder
