"""Seeded mutation fuzzing of one iblkit reader, run in its own interpreter by the tests.

``python fuzz_worker.py READER SEED CASES WORKDIR SAMPLE...`` mutates the valid SAMPLE files
(bit flips, byte overwrites, truncation, splices, inflated size fields, non-UTF-8
EXR channel names), feeds each mutant to
the reader and prints one JSON object: per case the mutation, the outcome and the seconds it
took, plus the process's peak RSS. A separate process keeps a crash or a runaway allocation
from taking pytest down, and makes the peak a property of this reader alone. Each case is
also appended to WORKDIR/progress.txt before it runs, so a crash names its input.
"""

from __future__ import annotations

import json
import random
import re
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path

from peak import peak_mb  # beside this script

from iblkit.errors import FormatError, InputError

_U32_VALUES = (0, 1, 2, 3, 255, 4096, 32768, 65535, 65536, 1 << 20, 1 << 24, 1 << 28,
               0x7FFFFFFF, 0x80000000, 0xFFFFFFFE, 0xFFFFFFFF)
_U64_VALUES = (0, 1, 1 << 32, 1 << 40, (1 << 63) - 1, (1 << 64) - 1)


def _ktx2_fields(data: bytes) -> list[tuple[int, int]]:
    """(offset, bytes) of every size or count field: header words and the level index."""
    fields = [(o, 4) for o in range(12, 48, 4)] + [(48, 4), (52, 4), (56, 4), (60, 4)]
    fields += [(64, 8), (72, 8)]
    levels = struct.unpack_from("<I", data, 40)[0] if len(data) >= 44 else 0
    for i in range(min(levels, 16)):
        fields += [(80 + 24 * i + k, 8) for k in (0, 8, 16)]
    return fields


def _exr_fields(data: bytes) -> list[tuple[int, int]]:
    """Attribute sizes, data/display windows, chunk counts and the channel list's numbers."""
    fields = []
    for m in re.finditer(rb"([A-Za-z]+)\x00([a-z0-9]+)\x00", data[:4096]):
        size_at = m.end()
        fields.append((size_at, 4))
        if m[2] in (b"box2i", b"int"):
            fields += [(size_at + 4 + k, 4) for k in range(0, 16 if m[2] == b"box2i" else 4, 4)]
        if m[2] == b"chlist":
            fields += [(size_at + 4 + 2 + k, 4) for k in (0, 8, 12)]  # type, x/y sampling
    return fields


def _alias_fields(data: bytes) -> list[tuple[int, int]]:
    return [(8, 4), (12, 4), (16, 4), (20, 4), (24, 4), (28, 4)]


def _inflate_rgbe(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    """Replace the resolution line's numbers (the RGBE size fields) with hostile ones."""
    m = re.search(rb"\n([-+][XY]) (\d+) ([-+][XY]) (\d+)", data)
    if m is None:
        return "no-resolution", data
    choices = (0, 1, 7, 8, 32767, 32768, 65536, 65537, 16384, 999999999)
    a, b = rng.choice(choices), rng.choice(choices)
    line = b"\n%s %d %s %d" % (m[1], a, m[3], b)
    return f"inflate resolution {a} {b}", data[: m.start()] + line + data[m.end() :]


def mutate(data: bytes, rng: random.Random, reader: str) -> tuple[str, bytes]:
    kind = rng.choice(("flip", "flip", "bytes", "truncate", "splice", "inflate", "inflate"))
    buf = bytearray(data)
    if kind == "flip":
        bits = rng.randint(1, 8)
        for _ in range(bits):
            i = rng.randrange(len(buf) * 8)
            buf[i // 8] ^= 1 << (i % 8)
        return f"flip {bits} bits", bytes(buf)
    if kind == "bytes":
        at = rng.randrange(len(buf))
        n = rng.randint(1, 8)
        fill = rng.choice((b"\x00", b"\xff", bytes([rng.randrange(256)])))
        buf[at : at + n] = fill * n
        return f"set {n} bytes at {at} to {fill.hex()}", bytes(buf)
    if kind == "truncate":
        cut = rng.randrange(len(buf))
        return f"truncate to {cut}", bytes(buf[:cut])
    if kind == "splice":  # repeat or drop a run: shifts every later offset
        at, n = rng.randrange(len(buf)), rng.randint(1, 64)
        if rng.random() < 0.5:
            return f"drop {n} at {at}", bytes(buf[:at] + buf[at + n :])
        return f"repeat {n} at {at}", bytes(buf[: at + n] + buf[at : at + n] + buf[at + n :])
    if reader == "hdr":
        return _inflate_rgbe(data, rng)
    if reader == "exr" and rng.random() < 0.25:  # names the bindings decode as UTF-8
        names = [m.start(1) for m in re.finditer(rb"\x00([A-Za-z])\x00", data[:4096])]
        at = rng.choice(names)
        buf[at] = rng.randrange(0x80, 0x100)
        return f"name byte at {at} = {buf[at]:#x}", bytes(buf)
    fields = {"ktx2": _ktx2_fields, "exr": _exr_fields, "alias": _alias_fields}[reader](data)
    fields = [(o, w) for o, w in fields if o + w <= len(buf)]
    if not fields:
        return "no-fields", data
    at, width = rng.choice(fields)
    value = rng.choice(_U64_VALUES if width == 8 else _U32_VALUES)
    if width == 4 and rng.random() < 0.3:  # also small multiples of what was there
        value = (struct.unpack_from("<I", buf, at)[0] * rng.choice((2, 16, 4096))) & 0xFFFFFFFF
    struct.pack_into("<Q" if width == 8 else "<I", buf, at, value)
    return f"field at {at} = {value}", bytes(buf)


def _reader(name: str, workdir: Path) -> tuple[Callable[[bytes], object], type[Exception]]:
    if name == "ktx2":
        from iblkit.io.ktx2 import decode_ktx2, read_ktx2

        path = workdir / "case.ktx2"

        def load_ktx2(data: bytes) -> object:
            if len(data) % 2:  # half the cases through the file reader's header-first path
                path.write_bytes(data)
                return read_ktx2(path)
            return decode_ktx2(data, "case")

        return load_ktx2, FormatError
    if name == "alias":
        from iblkit.ibl.alias import AliasTable

        return (lambda data: AliasTable.from_bytes(data, "case")), FormatError
    from iblkit.io.hdr import load_hdr

    target = workdir / f"case.{name}"

    def load(data: bytes) -> object:
        target.write_bytes(data)  # the HDR readers take paths
        return load_hdr(target, nonfinite="repair")

    return load, InputError


def main(argv: list[str]) -> None:
    reader, seed, cases, workdir = argv[0], int(argv[1]), int(argv[2]), Path(argv[3])
    samples = [Path(p).read_bytes() for p in argv[4:]]
    load, expected = _reader(reader, workdir)
    rng = random.Random(f"{reader}-{seed}")
    results = []
    with (workdir / "progress.txt").open("w") as progress:
        for data in samples:  # every sample must load as it is
            load(data)
        for i in range(cases):
            which = rng.randrange(len(samples))
            what, data = mutate(samples[which], rng, reader)
            progress.write(f"{i} sample {which}: {what}\n")
            progress.flush()
            t0 = time.perf_counter()
            try:
                load(data)
                outcome = "ok"
            except expected:
                outcome = "rejected"
            except Exception as exc:  # the failure the test reports
                outcome = f"escaped {type(exc).__name__}: {exc}"[:300]
            results.append({"case": i, "sample": which, "mutation": what, "outcome": outcome,
                            "seconds": time.perf_counter() - t0})
    peak = peak_mb()
    print(json.dumps({"results": results, "peak_mb": peak}))


if __name__ == "__main__":
    main(sys.argv[1:])
