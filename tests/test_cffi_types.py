"""The cffi type-parse shortcut gives the same types as cffi's own parse, from a short source."""

from __future__ import annotations

import cffi
import cffi.cparser
import pytest

from iblkit.gpu._cffi_types import speed_up_type_parsing, speed_up_wgpu

CDEF = """
typedef struct Inner { int a; float b; } Inner;
typedef struct Outer { Inner inner; const Inner* next; unsigned int count; } Outer;
typedef enum Mode { Mode_A = 0, Mode_B = 1 } Mode;
typedef uint32_t Flags;
typedef void (*Callback)(Outer const* outer, void* user);
struct Opaque;
typedef struct Opaque* OpaqueRef;
"""

DECLS = ["Inner *", "Outer[4]", "const Outer *", "Inner[]", "Mode *", "Flags *", "Callback",
         "OpaqueRef *", "struct Opaque *", "struct Later *", "uint32_t *", "int(*)(Inner *)",
         "char *", "Outer **"]


def _ffi(fast: bool) -> cffi.FFI:
    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    if fast:
        assert speed_up_type_parsing(ffi)
    return ffi


@pytest.mark.parametrize("decl", DECLS)
def test_same_type_as_cffi(decl):
    slow, fast = _ffi(False), _ffi(True)
    assert fast.getctype(fast.typeof(decl)) == slow.getctype(slow.typeof(decl))
    if "[]" not in decl and "(" not in decl and decl != "Callback":
        assert fast.sizeof(decl) == slow.sizeof(decl)


def test_structs_work_and_new_declarations_persist():
    ffi = _ffi(True)
    p = ffi.new("Outer *", {"inner": {"a": 3, "b": 0.5}, "count": 7})
    assert (p.inner.a, p.inner.b, p.count) == (3, 0.5, 7)
    ffi.typeof("struct Later *")  # declared by the parse itself
    assert "struct Later" in ffi._parser._declarations
    assert ffi.typeof("struct Later *") is ffi.typeof("struct Later*")


def test_unknown_names_still_fail():
    with pytest.raises(cffi.CDefError):
        _ffi(True).typeof("NoSuchType *")


def _parsed_lengths(monkeypatch) -> list[int]:
    seen: list[int] = []
    parser = cffi.cparser._get_parser()
    real = parser.parse

    def spy(text, *a, **k):
        seen.append(text.count("\n"))
        return real(text, *a, **k)

    monkeypatch.setattr(parser, "parse", spy)
    return seen


def test_wgpu_type_parse_sees_only_the_names_it_uses(monkeypatch):
    pytest.importorskip("wgpu")
    from wgpu.backends.wgpu_native._ffi import ffi

    from iblkit.gpu import prebuilt_ffi

    if prebuilt_ffi.state in ("prebuilt", "built"):  # a compiled FFI: types parse in C
        assert not speed_up_wgpu() and "pycparser" not in repr(type(ffi).__module__)
        assert ffi.sizeof("WGPUQuerySetDescriptor[3]") == 3 * ffi.sizeof("WGPUQuerySetDescriptor")
        return
    assert speed_up_wgpu()
    seen = _parsed_lengths(monkeypatch)
    # a type wgpu-py has probably not parsed yet in this process
    ffi.typeof("WGPUQuerySetDescriptor[3]")
    assert seen and max(seen) < 20  # without the shortcut: one line per typedef (hundreds)
    assert ffi.sizeof("WGPUQuerySetDescriptor[3]") == 3 * ffi.sizeof("WGPUQuerySetDescriptor")
