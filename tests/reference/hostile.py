"""Small files that declare huge images (issue 19), built from the format specs, not iblkit.

Both builders stream their content, so making a file that decodes to gigabytes costs the test
only a few megabytes. ``run_measured`` runs code in a fresh interpreter and reports its peak
resident memory, which is what a user of ``iblkit`` would see.
"""

from __future__ import annotations

import functools
import json
import struct
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import zstandard

KTX2_IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"
VK_R32G32B32A32_SFLOAT = 109


def _rgba32f_dfd() -> bytes:
    """KDF 1.3 basic descriptor of R32G32B32A32_SFLOAT as libktx writes it."""
    samples = b"".join(
        struct.pack("<HBB4xII", 32 * i, 31, ch | 0xC0, 0xBF800000, 0x3F800000)
        for i, ch in enumerate((0, 1, 2, 15))
    )
    size = 24 + len(samples)
    block = struct.pack("<IIBBBBBBBBII", 0, 2 | (size << 16), 1, 1, 1, 0, 0, 0, 0, 0, 16, 0)
    return struct.pack("<I", 4 + size) + block + samples


def zstd_bomb_ktx2(path: Path, side: int = 8192) -> Path:
    """A one-level ``side``² RGBA32F KTX2 whose zero texels are one zstd frame (~33 KB at 8192)."""
    raw = side * side * 16
    chunk = bytes(1 << 20)
    cobj = zstandard.ZstdCompressor(level=1).compressobj(size=raw)
    frame = b"".join(cobj.compress(chunk) for _ in range(raw // len(chunk)))
    frame += cobj.compress(bytes(raw % len(chunk))) + cobj.flush()
    dfd = _rgba32f_dfd()
    dfd_offset = 80 + 24
    level_offset = dfd_offset + len(dfd)
    header = struct.pack(
        "<12s9I4I2Q", KTX2_IDENTIFIER, VK_R32G32B32A32_SFLOAT, 4, side, side, 0, 0, 1, 1, 2,
        dfd_offset, len(dfd), 0, 0, 0, 0,
    )
    index = struct.pack("<3Q", level_offset, len(frame), raw)
    path.write_bytes(header + index + dfd + frame)
    return path


def _attr(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def _exr_header(name: str, size: tuple[int, int], display: tuple[int, int], chunks: int) -> bytes:
    chlist = b"".join(c + b"\0" + struct.pack("<iB3xii", 1, 0, 1, 1) for c in (b"B", b"G", b"R"))
    box = struct.pack("<4i", 0, 0, size[0] - 1, size[1] - 1)
    shown = struct.pack("<4i", 0, 0, display[0] - 1, display[1] - 1)
    return b"".join((
        _attr("channels", "chlist", chlist + b"\0"),
        _attr("chunkCount", "int", struct.pack("<i", chunks)),
        _attr("compression", "compression", b"\x03"),  # ZIP, 16 scanlines per chunk
        _attr("dataWindow", "box2i", box),
        _attr("displayWindow", "box2i", shown),
        _attr("lineOrder", "lineOrder", b"\x00"),
        _attr("name", "string", name.encode()),
        _attr("pixelAspectRatio", "float", struct.pack("<f", 1.0)),
        _attr("screenWindowCenter", "v2f", struct.pack("<2f", 0.0, 0.0)),
        _attr("screenWindowWidth", "float", struct.pack("<f", 1.0)),
        _attr("type", "string", b"scanlineimage"),
    )) + b"\0"


@functools.lru_cache(maxsize=8)
def _zeros_zip(size: int) -> bytes:
    return zlib.compress(bytes(size), 9)


def multipart_exr(path: Path, parts: list[tuple[int, int]]) -> Path:
    """A multi-part scanline EXR: RGB half parts of the given (width, height), ZIP chunks of zeros.

    Every chunk of a part has the same content, so a 32768 x 16384 part is about a megabyte.
    All parts share part 0's display window, as OpenEXR requires.
    """
    headers, tables, payloads = [], [], []
    for i, (w, h) in enumerate(parts):
        chunks = -(-h // 16)
        headers.append(_exr_header(f"part{i}", (w, h), parts[0], chunks))
        tables.append(chunks)
        payloads.append([(y, _zeros_zip(w * 6 * min(16, h - y))) for y in range(0, h, 16)])
    head = b"\x76\x2f\x31\x01" + struct.pack("<I", 2 | 0x1000) + b"".join(headers) + b"\0"
    pos = len(head) + 8 * sum(tables)
    offsets, body = [], []
    for i, chunks in enumerate(payloads):
        for y, data in chunks:
            offsets.append(pos)
            piece = struct.pack("<iii", i, y, len(data)) + data
            body.append(piece)
            pos += len(piece)
    path.write_bytes(head + struct.pack(f"<{len(offsets)}Q", *offsets) + b"".join(body))
    return path


def run_measured(code: str, *, env: dict[str, str] | None = None) -> dict:
    """Run ``code`` in a fresh interpreter; its namespace's ``result`` comes back with ``peak_mb``
    (its own peak RSS) and ``error`` (the message of an exception that escaped, with its type)."""
    body = textwrap.indent(textwrap.dedent(code).strip(), "    ")
    script = (
        "import json, sys\n"
        "result, error = None, None\n"
        "try:\n" + body + "\n"
        "except BaseException as exc:\n"
        "    error = [type(exc).__name__, str(exc)]\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from peak import peak_mb\n"
        "peak = peak_mb()\n"
        "print(json.dumps({'result': result, 'error': error, 'peak_mb': peak}))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])
