"""The bake's ``sh`` block: computed from the host copy of the source, cached beside the products.

A small JSON cache entry keyed by the source's hash (and what changes the source's pixels,
such as a rotation), so a bake whose cubemaps and alias table come from the cache does not
load the HDR again just for nine coefficients.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from iblkit.cache import Cache

#: Bumped whenever the block's numbers or layout change for the same input.
SH_VERSION = 1
CATEGORY = "ibl"


def sh_key(source_key: str) -> str:
    return f"{source_key}_sh{SH_VERSION}"


def cached_sh(cache: Cache, key: str) -> dict[str, Any] | None:
    """The cached block, or None when missing or unreadable (then it is rebuilt)."""
    data = cache.read(CATEGORY, key, ".json")
    if data is None:
        return None
    try:
        block = json.loads(data)
    except ValueError:
        return None
    return block if isinstance(block, dict) and len(block.get("radiance", ())) == 9 else None


def build_sh(pixels: np.ndarray, cache: Cache | None, key: str,
             background: dict[str, float]) -> dict[str, Any]:
    """Project the source (runs on the alias worker thread; its time goes to ``background``)."""
    from iblkit.ibl.sh import project_equirect, sh_block

    t0 = time.perf_counter()
    block = sh_block(project_equirect(pixels))
    if cache is not None:
        cache.put(CATEGORY, key, ".json", json.dumps(block).encode())
    background["sh"] = (time.perf_counter() - t0) * 1e3
    return block
