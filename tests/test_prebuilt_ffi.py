"""The prebuilt wgpu FFI: the same C types as cffi's own parse of wgpu.h, cached as data, and
every failure path back to wgpu's own ``cdef``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import cffi
import pytest

from iblkit.gpu import prebuilt_ffi

pytest.importorskip("wgpu")


@pytest.fixture(scope="module")
def header() -> str:
    return prebuilt_ffi._header_text()


@pytest.fixture(scope="module")
def both(header):
    """(cffi's in-line parse of the header, the compiled FFI built from the cached data)."""
    import _cffi_backend

    reference = cffi.FFI()
    reference.cdef(header)
    kwargs = prebuilt_ffi._decode(prebuilt_ffi._encode(prebuilt_ffi._parse(header)))
    assert kwargs is not None
    return reference, _cffi_backend.FFI("_t", **kwargs)


def _shape(ffi, t, depth: int = 3):
    """A ctype's layout, by kind, size and fields, not by name (cffi's out-of-line mode names
    a typedef'd struct by its typedef where the in-line parse says ``struct X``)."""
    if depth == 0:
        return t.kind
    if t.kind == "struct" or t.kind == "union":
        try:  # first: the compiled FFI builds a struct's fields lazily, on its first use
            size = ffi.sizeof(t)
        except (ValueError, getattr(ffi, "error", ValueError)):  # opaque (WGPUAdapterImpl..)
            return (t.kind, None)
        fields = [(f, ft.offset, ft.bitsize, _shape(ffi, ft.type, depth - 1))
                  for f, ft in t.fields]
        return (t.kind, size, fields)
    if t.kind == "pointer":
        return ("pointer", _shape(ffi, t.item, depth - 1))
    if t.kind == "array":
        return ("array", t.length, _shape(ffi, t.item, depth - 1))
    if t.kind == "function":
        return ("function", t.ellipsis, [_shape(ffi, a, depth - 1) for a in t.args],
                _shape(ffi, t.result, depth - 1))
    if t.kind == "enum":
        return ("enum", ffi.sizeof(t), sorted(t.elements.items()))
    return (t.kind, t.cname, None if t.kind == "void" else ffi.sizeof(t))


def test_every_type_matches_cffis_own_parse(both):
    reference, compiled = both
    typedefs, structs, unions = compiled.list_types()
    assert len(typedefs) > 300 and len(structs) > 100  # wgpu.h, not an empty parse
    assert reference.list_types()[0] == typedefs
    for name in typedefs:
        assert _shape(reference, reference.typeof(name)) == \
            _shape(compiled, compiled.typeof(name)), name
        assert reference.sizeof(name) == compiled.sizeof(name) if \
            reference.typeof(name).kind not in ("function", "void") else True
    for decl in [f"struct {n}" for n in structs] + [f"union {n}" for n in unions]:
        name = decl
        assert _shape(reference, reference.typeof(decl)) == \
            _shape(compiled, compiled.typeof(decl)), name


def test_functions_and_constants_match(both, header):
    reference, compiled = both
    path = _lib_path()
    ref_lib, lib = reference.dlopen(path), compiled.dlopen(path)
    names = [n for n in dir(ref_lib) if n.startswith(("wgpu", "WGPU"))]
    assert len(names) > 500
    checked = 0
    for n in names:
        try:
            r = getattr(ref_lib, n)
        except NotImplementedError:  # typed constants: in-line mode cannot read them either
            continue
        c = getattr(lib, n)
        if isinstance(r, int):
            assert r == c, n
        else:
            assert _shape(reference, reference.typeof(r)) == \
                _shape(compiled, compiled.typeof(c)), n
        checked += 1
    assert checked > 500
    assert lib.wgpuGetVersion() == ref_lib.wgpuGetVersion()


def _lib_path() -> str:
    from wgpu._coreutils import get_library_filename

    return get_library_filename("libwgpu_native-release.so") if sys.platform.startswith("linux") \
        else pytest.skip("the test names the Linux library file")


@pytest.mark.parametrize("damage", ["truncate", "flip", "empty", "other-format", "not-json"])
def test_damaged_cache_files_are_rejected(header, damage):
    raw = prebuilt_ffi._encode(prebuilt_ffi._parse(header))
    assert prebuilt_ffi._decode(raw) is not None
    bad = {
        "truncate": raw[: len(raw) // 2],
        "flip": raw[:-10] + bytes([raw[-10] ^ 1]) + raw[-9:],
        "empty": b"",
        "other-format": raw.replace(b"iblkit-wgpu-ffi 1 ", b"iblkit-wgpu-ffi 2 ", 1),
        "not-json": b"iblkit-wgpu-ffi 1 x\n{",
    }[damage]
    assert prebuilt_ffi._decode(bad) is None


_PROBE = textwrap.dedent("""
    import json, sys
    {before}
    from iblkit.gpu import get_context, prebuilt_ffi
    ctx = get_context()
    import numpy as np
    import wgpu
    from iblkit.gpu.resources import buffer_from
    data = np.arange(64, dtype=np.uint32)
    buf = buffer_from(ctx, data, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    back = np.frombuffer(ctx.device.queue.read_buffer(buf), np.uint32)
    print(json.dumps({{"state": prebuilt_ffi.state, "pycparser": "pycparser" in sys.modules,
                      "roundtrip": bool((back == data).all())}}))
""")


def _probe(cache, before: str = "", **env_extra: str) -> dict:
    env = {**os.environ, "IBLKIT_CACHE_DIR": str(cache), **env_extra}
    out = subprocess.run([sys.executable, "-c", _PROBE.format(before=before)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.usefixtures("ctx")
def test_first_process_builds_later_ones_load_without_pycparser(tmp_path, header):
    cache = tmp_path / "cache"
    first = _probe(cache)
    assert first == {"state": "built", "pycparser": True, "roundtrip": True}
    path = cache / prebuilt_ffi.CATEGORY / prebuilt_ffi.cache_path(header).name
    assert prebuilt_ffi._decode(path.read_bytes()) is not None
    second = _probe(cache)
    assert second == {"state": "prebuilt", "pycparser": False, "roundtrip": True}


@pytest.mark.usefixtures("ctx")
def test_a_corrupt_cache_file_is_rebuilt(tmp_path, header):
    cache = tmp_path / "cache"
    _probe(cache)
    path = cache / prebuilt_ffi.CATEGORY / prebuilt_ffi.cache_path(header).name
    path.write_bytes(path.read_bytes()[:1000])
    assert _probe(cache)["state"] == "built"
    assert _probe(cache)["state"] == "prebuilt"


@pytest.mark.usefixtures("ctx")
def test_an_unusable_cache_folder_is_left_alone(tmp_path):
    user = tmp_path / "my-files"  # a mistyped IBLKIT_CACHE_DIR: not empty, not a cache
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    got = _probe(user)
    assert got["state"] == "built" and got["roundtrip"]
    assert sorted(p.name for p in user.iterdir()) == ["notes.txt"]


@pytest.mark.usefixtures("ctx")
def test_wgpu_imported_first_keeps_its_own_ffi(tmp_path):
    got = _probe(tmp_path / "cache", before="import wgpu.backends.wgpu_native")
    assert got["state"] == "wgpu imported before iblkit" and got["roundtrip"]
    assert not (tmp_path / "cache" / prebuilt_ffi.CATEGORY).exists()


@pytest.mark.usefixtures("ctx")
def test_a_header_mismatch_falls_back_to_wgpus_parse(tmp_path):
    before = ("import iblkit.gpu.prebuilt_ffi as p; real = p._header_text; "
              "p._header_text = lambda: real() + '\\ntypedef int iblkit_extra;'")
    got = _probe(tmp_path / "cache", before=before)
    assert got["state"].startswith("fell back (_Mismatch") and got["roundtrip"]
