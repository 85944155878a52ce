"""The memory limit every image reader and input path checks declared sizes against.

A small hostile file can declare gigabytes of pixels (a zstd KTX2 level, a compressed EXR
part, a cube of 8192² faces), so readers compute what the decoded data would need from the
header alone, and each input path what it holds at its peak (``iblkit.io.memory``), and
refuse more than ``max_image_bytes()``. Users with really huge files raise it with
``IBLKIT_MAX_IMAGE_BYTES`` (one variable for every default here) or the readers'
``max_bytes`` argument (docs/input.md).
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator

from iblkit.errors import InputError, UsageError

ENV_VAR = "IBLKIT_MAX_IMAGE_BYTES"
#: 512 MiB for KTX2 files: iblkit's largest product (an uncompressed 2048² skybox) is 192 MiB
#: and a 16k BC7 texture with mips 341 MiB, while a 1 GiB zstd bomb is refused.
DEFAULT_MAX_IMAGE_BYTES = 1 << 29
#: 5 GiB for inputs (environment maps, cube maps, textures): what a whole input path may hold
#: at its peak as ``iblkit.io.memory`` models it from the headers. The largest legitimate
#: inputs iblkit documents are the 16384 x 8192 equirect and the 4096-per-side cube that
#: resamples to it (4.8 GB modelled: the bake's image, alias table and upload); 5 GiB admits
#: them with a tenth to spare, and 8192² textures of every role (at most 1.6 GB: the texture
#: pipeline streams its levels, texture/rows.py), and refuses the 8192-per-side cubes
#: (19 GB) and 32768² textures (17 GB and more) that tiny files can declare (issue 33). A
#: hostile file can thus make iblkit hold at most this much. The readers check what one
#: decoded image takes against the same limit.
DEFAULT_MAX_SOURCE_BYTES = 5 << 30
_SIZE = re.compile(r"([0-9]{1,19})\s*([kmgt]?)(i?b)?", re.IGNORECASE)
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def parse_byte_count(text: str, what: str = ENV_VAR) -> int:
    """``"2147483648"``, ``"2G"``, ``"2GiB"`` or ``"512m"`` as bytes (units are powers of 1024)."""
    m = _SIZE.fullmatch(text.strip())
    if m is None or int(m[1]) == 0:
        raise UsageError(what, f"expected a positive byte count such as 1073741824 or 1G, "
                               f"got {text!r}")
    return int(m[1]) * _UNITS[m[2].lower()]


def max_image_bytes(override: int | None = None, *, default: int = DEFAULT_MAX_IMAGE_BYTES) -> int:
    """The limit in force: ``override``, else ``$IBLKIT_MAX_IMAGE_BYTES``, else ``default``."""
    if override is not None:
        if isinstance(override, bool) or not isinstance(override, int) or override < 1:
            raise UsageError("max_bytes", f"expected a positive int, got {override!r}")
        return override
    env = os.environ.get(ENV_VAR, "").strip()
    return parse_byte_count(env) if env else default


def limit_message(need: int, limit: int) -> str:
    """The ``why`` of a refusal: what the file would need and how to allow it."""
    return (f"decoded data would need {need} bytes, more than the limit of {limit} "
            f"(set {ENV_VAR} to allow more)")


def check_image_bytes(what: object, need: int, limit: int) -> None:
    """Raise ``InputError(what, ...)`` when ``need`` bytes exceed ``limit``."""
    if need > limit:
        raise InputError(what, limit_message(need, limit))


#: The ``why`` of a MemoryError: the input passed the header check and still did not fit.
OUT_OF_MEMORY = (f"out of memory while processing it (set {ENV_VAR} lower to refuse inputs "
                 "this large from their headers)")


@contextlib.contextmanager
def naming_memory_errors(what: object) -> Iterator[None]:
    """A :class:`MemoryError` inside becomes one ``InputError(what, ...)`` line: the
    traceback would not say which file did it (textures and batch items run in workers)."""
    try:
        yield
    except MemoryError:
        raise InputError(what, OUT_OF_MEMORY) from None
