"""Helpers shared by several test modules (import as ``from helpers import ...``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR


def write_exr(path: str | Path, rgb: np.ndarray) -> str:
    """An (H, W, 3) float32 scanline EXR (ZIP) at ``path``; returns the path as a string."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}).write(str(path))
    return str(path)
