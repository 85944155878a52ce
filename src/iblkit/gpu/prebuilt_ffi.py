"""wgpu-native's C declarations parsed once per machine instead of once per process.

wgpu-py's backend declares wgpu.h to cffi with ``ffi.cdef`` at import: pycparser parses the
108 KB header in Python, 0.1-0.4 s in every process, and then every first use of a struct type
string (``ffi.new("WGPUFoo *")``) is parsed by pycparser again. cffi's out-of-line ABI mode
keeps the parse as data: a compiled ``_cffi_backend.FFI`` built from it needs no pycparser at
all, and parses type strings in C.

:func:`install` builds that data from the installed wgpu's own header (the first time, through
cffi's documented ``emit_python_code``), keeps it in the iblkit cache as JSON (data only: the
file is never executed), and hands wgpu's backend module the compiled FFI while it imports.
Any failure leaves wgpu to its own ``cdef``; the products cannot change, only start-up time.
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import io
import json
import logging
import sys
import threading
from pathlib import Path
from typing import Any

import xxhash

log = logging.getLogger(__name__)

#: The module of wgpu-py's that creates the FFI (``ffi = FFI(); ffi.cdef(header)``).
WGPU_FFI_MODULE = "wgpu.backends.wgpu_native._ffi"
CATEGORY = "wgpu-ffi"
FORMAT = 1
_MAGIC = "iblkit-wgpu-ffi"
_MODULE_NAME = "_iblkit_wgpu_ffi"
#: The keyword arguments of ``_cffi_backend.FFI`` that out-of-line ABI mode emits.
_FIELDS = ("_version", "_types", "_globals", "_struct_unions", "_enums", "_typenames")
_lock = threading.Lock()
#: What the last :func:`install` did: "prebuilt", "built" (parsed now, cached), or why not.
state = "not tried"


def install() -> bool:
    """Before wgpu-native's backend is imported: make it use the prebuilt FFI; True if it does.

    Does nothing (False) when the backend is already imported or anything is missing.
    """
    global state
    with _lock:
        if WGPU_FFI_MODULE in sys.modules:
            state = "wgpu imported before iblkit" if state == "not tried" else state
            return state in ("prebuilt", "built")
        try:
            header = _header_text()
            compiled, state = _compiled_ffi(header)
        except Exception as exc:  # an optimisation only: wgpu parses the header itself
            state = f"unavailable ({type(exc).__name__}: {exc})"
            log.debug("prebuilt wgpu FFI %s", state)
            return False
        return _import_with(compiled, header)


def _header_text() -> str:
    from wgpu._coreutils import get_header_filename

    with open(get_header_filename("combined_header.h")) as f:  # what wgpu's _ffi reads
        return f.read()


def _key(header: str) -> str:
    import cffi

    digest = xxhash.xxh3_64_hexdigest(header.encode())
    return f"{digest}-cffi{cffi.__version__}-f{FORMAT}".replace("+", "_")


def _compiled_ffi(header: str) -> tuple[Any, str]:
    import _cffi_backend

    from iblkit.cache import Cache

    cache = Cache()
    key = _key(header)
    raw = cache.read(CATEGORY, key, ".json")
    kwargs = _decode(raw) if raw is not None else None
    how = "prebuilt"
    if kwargs is None:
        kwargs = _parse(header)
        with contextlib.suppress(Exception):  # unusable cache: this process still gains
            cache.put(CATEGORY, key, ".json", _encode(kwargs))
        how = "built"
    return _cffi_backend.FFI(_MODULE_NAME, **kwargs), how


def _parse(header: str) -> dict[str, Any]:
    """cffi's own parse of ``header``, as the keyword arguments of its out-of-line module."""
    import cffi
    from cffi.recompiler import make_py_source

    builder = cffi.FFI()
    builder.cdef(header)
    text = io.StringIO()
    make_py_source(builder, _MODULE_NAME, text, verbose=False)  # emit_python_code, silent
    tree = ast.parse(text.getvalue())
    for node in tree.body:  # ffi = _cffi_backend.FFI('name', _version=..., _types=..., ...)
        call = getattr(node, "value", None)
        if isinstance(call, ast.Call) and getattr(call.func, "attr", "") == "FFI":
            kwargs = {k.arg: ast.literal_eval(k.value) for k in call.keywords}
            if set(kwargs) - set(_FIELDS) or "_types" not in kwargs:
                raise ValueError(f"unexpected out-of-line fields {sorted(kwargs)}")
            return kwargs
    raise ValueError("cffi emitted no FFI(...) call")


def _to_json(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _to_json(v) for k, v in value.items()}
    if isinstance(value, bytes):
        return {"b": value.decode("latin-1")}
    if isinstance(value, tuple):
        return [_to_json(v) for v in value]
    return value


def _from_json(value: Any) -> Any:
    if isinstance(value, dict):
        return value["b"].encode("latin-1")
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    raise ValueError(f"unexpected value {value!r:.40}")


def _encode(kwargs: dict[str, Any]) -> bytes:
    """A first line naming the format and the body's XXH3-64, then the body (JSON)."""
    body = json.dumps(_to_json(kwargs), sort_keys=True, separators=(",", ":")).encode()
    return f"{_MAGIC} {FORMAT} {xxhash.xxh3_64_hexdigest(body)}\n".encode() + body


def _decode(raw: bytes) -> dict[str, Any] | None:
    """The cached keyword arguments, or None when the file is not a whole one of ours."""
    head, _, body = raw.partition(b"\n")
    if head != f"{_MAGIC} {FORMAT} {xxhash.xxh3_64_hexdigest(body)}".encode():
        return None  # another format, truncated or corrupt
    try:
        kwargs = {k: _from_json(v) for k, v in json.loads(body).items()}
    except (ValueError, KeyError, TypeError, AttributeError):
        return None
    return kwargs if set(kwargs) <= set(_FIELDS) and "_types" in kwargs else None


class _PrebuiltFFI:
    """Stands in for ``cffi.FFI()`` in wgpu's ``_ffi`` module: its ``cdef`` checks that the
    header is the one parsed, everything else is the compiled FFI's (bound methods copied, so
    wgpu's calls cost what they would on the compiled FFI)."""

    def __init__(self, compiled: Any, header: str) -> None:
        self._compiled = compiled
        self._header_digest = xxhash.xxh3_64_hexdigest(header.encode())
        for name in dir(compiled):
            if not name.startswith("_") and name != "errno":
                setattr(self, name, getattr(compiled, name))

    def cdef(self, source: str, **options: Any) -> None:
        if options or xxhash.xxh3_64_hexdigest(source.encode()) != self._header_digest:
            raise _Mismatch("wgpu declared a header other than the prebuilt one")

    def set_source(self, module_name: str, source: str | None, **kwargs: Any) -> None:
        if source is not None:
            raise _Mismatch("wgpu asked for API mode")

    def __getattr__(self, name: str) -> Any:  # e.g. errno
        return getattr(self._compiled, name)


class _Mismatch(RuntimeError):
    pass


def _import_with(compiled: Any, header: str) -> bool:
    """Import wgpu's backend while ``cffi.FFI()`` called from its ``_ffi`` module returns
    the prebuilt FFI; on any failure undo the partial import and let wgpu parse as usual."""
    global state
    import cffi

    real = cffi.FFI
    proxy = _PrebuiltFFI(compiled, header)

    def ffi_factory(*args: Any, **kwargs: Any) -> Any:
        caller = sys._getframe(1).f_globals.get("__name__")
        return proxy if caller == WGPU_FFI_MODULE and not args and not kwargs else \
            real(*args, **kwargs)

    before = set(sys.modules)
    cffi.FFI = ffi_factory  # type: ignore[misc]
    try:
        module = importlib.import_module(WGPU_FFI_MODULE)
    except Exception as exc:
        state = f"fell back ({type(exc).__name__}: {exc})"
        for name in set(sys.modules) - before:  # half-imported: wgpu imports again, normally
            if name.startswith("wgpu.backends"):
                del sys.modules[name]
        log.debug("prebuilt wgpu FFI %s", state)
        return False
    finally:
        cffi.FFI = real  # type: ignore[misc]
    if module.ffi is not proxy:
        state = "wgpu created its FFI another way"
        return False
    return True


def cache_path(header: str | None = None) -> Path:
    """Where the cached parse for the installed wgpu's header lives (for tests and docs)."""
    from iblkit.cache import Cache

    return Cache().path(CATEGORY, _key(header if header is not None else _header_text()), ".json")
