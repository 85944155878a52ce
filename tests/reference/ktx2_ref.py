"""Independent KTX 2.0 facts for the container tests: per-format block sizes and level sizes."""

from __future__ import annotations

import math

# Independent facts per format (KTX 2.0 spec): block edge, bytes per block, typeSize.
FORMAT_FACTS = {
    37: (1, 4, 1),
    43: (1, 4, 1),
    77: (1, 4, 2),
    97: (1, 8, 2),
    109: (1, 16, 4),
    122: (1, 4, 4),
    131: (4, 8, 1),
    132: (4, 8, 1),
    139: (4, 8, 1),
    141: (4, 16, 1),
    143: (4, 16, 1),
    144: (4, 16, 1),
    145: (4, 16, 1),
    146: (4, 16, 1),
}


def ref_level_size(vk: int, w: int, h: int, level: int) -> int:
    """Blocks per dimension max(1, ceil(max(1, dim >> p) / block)), rows tightly packed."""
    block, nbytes, _ = FORMAT_FACTS[vk]
    bw = max(1, math.ceil(max(1, w >> level) / block))
    bh = max(1, math.ceil(max(1, h >> level) / block))
    return bw * bh * nbytes
