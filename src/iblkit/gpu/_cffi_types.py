"""Faster first use of each C type in wgpu-py's cffi layer.

wgpu-py builds its structs with ``ffi.new("WGPUFoo *")``. cffi parses each type string it has
not seen with pycparser, after a preamble that declares every typedef it knows (about 500 for
wgpu.h), so each first use costs 10-30 ms of Python, 20-50 times per bake, in every process.
Only the typedef names that occur in the string can change how it parses, so the parse is shown
just those: the same tree and the same cffi type, from a preamble of a few lines.
"""

from __future__ import annotations

import re
from typing import Any

_WORD = re.compile(r"[A-Za-z_]\w*")
_TYPEDEF = "typedef "


def speed_up_type_parsing(ffi: Any) -> bool:
    """Make ``ffi``'s type-string parses see only the typedefs they name; False if not possible.

    Relies on cffi's parser keeping its declarations in ``_parser._declarations`` (cffi 1.x and
    2.x); with any other layout it changes nothing.
    """
    parser = getattr(ffi, "_parser", None)
    original = getattr(parser, "parse_type_and_quals", None)
    if not isinstance(getattr(parser, "_declarations", None), dict) or original is None:
        return False
    if getattr(original, "iblkit_fast", False):
        return True

    def parse_type_and_quals(cdecl: str) -> Any:
        # callers hold ffi's lock (cffi's _typeof_locked), so the swap is not seen by others
        full = parser._declarations
        words = set(_WORD.findall(cdecl))
        view = {k: v for k, v in full.items()
                if not k.startswith(_TYPEDEF) or k[len(_TYPEDEF):] in words}
        parser._declarations = view
        try:
            return original(cdecl)
        finally:
            parser._declarations = full
            for key in view.keys() - full.keys():  # e.g. a struct first named here
                full[key] = view[key]

    parse_type_and_quals.iblkit_fast = True  # type: ignore[attr-defined]
    parser.parse_type_and_quals = parse_type_and_quals
    return True


def speed_up_wgpu() -> bool:
    """Install :func:`speed_up_type_parsing` on wgpu-native's ffi (imports the backend)."""
    try:
        from wgpu.backends.wgpu_native._ffi import ffi
    except ImportError:
        return False
    return speed_up_type_parsing(ffi)
