"""Issue 19 item 3: small hostile files cannot make a reader allocate more than the limit."""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import zstandard

from iblkit.errors import FormatError, InputError, UsageError
from iblkit.formats import VkFormat
from iblkit.io.hdr import load_hdr, probe_hdr
from iblkit.io.ktx2 import Ktx2Texture, decode_ktx2, encode_ktx2, read_ktx2
from iblkit.limits import DEFAULT_MAX_IMAGE_BYTES, ENV_VAR, max_image_bytes, parse_byte_count
from reference.hostile import multipart_exr, run_measured, zstd_bomb_ktx2

PEAK_MB = 256


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "iblkit", *args], capture_output=True,
                          text=True, env=env, timeout=120)


@pytest.fixture(scope="module")
def bomb_ktx2(tmp_path_factory) -> Path:
    """The issue's file: 33 KB on disk, one zstd level of 8192² RGBA32F (1 GiB) inside."""
    path = zstd_bomb_ktx2(tmp_path_factory.mktemp("bomb") / "bomb.ktx2")
    assert path.stat().st_size < 64 << 10
    return path


@pytest.fixture(scope="module")
def multipart_bomb(tmp_path_factory) -> Path:
    """The issue's file: part 0 is 32x16, part 1 32768x16384 RGB half (3 GiB decoded)."""
    return multipart_exr(tmp_path_factory.mktemp("bomb") / "parts.exr",
                         [(32, 16), (32768, 16384)])


def test_limit_parsing(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert max_image_bytes() == DEFAULT_MAX_IMAGE_BYTES == 1 << 29
    assert [parse_byte_count(t) for t in ("1024", "2G", "2GiB", "512m", " 3 kb ")] == [
        1024, 2 << 30, 2 << 30, 512 << 20, 3 << 10]
    monkeypatch.setenv(ENV_VAR, "1T")
    assert max_image_bytes() == 1 << 40
    assert max_image_bytes(5) == 5  # the argument wins over the environment
    for bad in ("", "0", "-5", "lots", "1.5G", "2X"):
        with pytest.raises(UsageError, match=ENV_VAR):
            parse_byte_count(bad)
    with pytest.raises(UsageError):
        max_image_bytes(0)


def test_ktx2_bomb_info_is_one_line_and_small(bomb_ktx2):
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    run = _cli("info", str(bomb_ktx2), env=env)
    assert run.returncode == 1
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith(f"iblkit: error: {bomb_ktx2}: decoded data would need "
                               f"{8192 * 8192 * 16} bytes, more than the limit")
    measured = run_measured(f"""
        from iblkit.io.ktx2 import read_ktx2
        read_ktx2({str(bomb_ktx2)!r})
    """, env=env)
    assert measured["error"][0] == "FormatError"
    assert measured["peak_mb"] <= PEAK_MB


def test_ktx2_bomb_refused_from_bytes_too(bomb_ktx2):
    with pytest.raises(FormatError, match="more than the limit of 536870912"):
        decode_ktx2(bomb_ktx2.read_bytes(), "bomb", max_bytes=DEFAULT_MAX_IMAGE_BYTES)


def _zstd_texture(side: int) -> bytes:
    """A ``side``² RGBA32F texture whose level compresses well (a repeated ramp)."""
    level = np.tile(np.arange(side * 4, dtype=np.float32), side).tobytes()
    tex = Ktx2Texture(VkFormat.R32G32B32A32_SFLOAT, side, side, 1, [level])
    return encode_ktx2(tex, zstd_level=1)


def test_ktx2_limit_override(tmp_path, monkeypatch):
    path = tmp_path / "t.ktx2"
    path.write_bytes(_zstd_texture(256))  # 1 MiB decoded
    need = 256 * 256 * 16
    with pytest.raises(FormatError, match=f"need {need} bytes, more than the limit of {need - 1}"):
        read_ktx2(path, max_bytes=need - 1)
    assert len(read_ktx2(path, max_bytes=need).levels[0]) == need
    monkeypatch.setenv(ENV_VAR, str(need - 1))
    with pytest.raises(FormatError, match="more than the limit"):
        read_ktx2(path)
    monkeypatch.setenv(ENV_VAR, "1M")
    assert len(read_ktx2(path).levels[0]) == need


def test_ktx2_file_larger_than_limit_is_not_read(tmp_path):
    path = tmp_path / "huge.ktx2"
    path.write_bytes(_zstd_texture(64))
    with path.open("ab") as fh:
        fh.truncate(path.stat().st_size + (40 << 20))  # sparse: no disk or memory cost
    tracemalloc.start()
    try:
        with pytest.raises(FormatError, match=r"file is \d+ bytes, more than the limit of 1048576"):
            read_ktx2(path, max_bytes=1 << 20)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20


def test_zstd_level_is_decoded_without_a_second_copy():
    data = _zstd_texture(1024)  # 16 MiB level
    raw = 1024 * 1024 * 16
    tracemalloc.start()
    try:
        tex = decode_ktx2(data, "t")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(tex.levels[0]) == raw
    # one output buffer plus the file bytes; a chunk list joined at the end needed 2x raw
    assert len(data) < raw // 8
    assert peak < raw + 2 * len(data) + (1 << 20)
    cctx = zstandard.ZstdCompressor(level=1, write_content_size=False)
    frame = cctx.compress(tex.levels[0])
    assert zstandard.frame_content_size(frame) == -1  # no declared size: the cap bounds it
    assert zstandard.ZstdDecompressor().decompress(frame, max_output_size=raw) == tex.levels[0]


def test_multipart_exr_bomb_is_refused_small(multipart_bomb):
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    measured = run_measured(f"""
        from iblkit.io.hdr import load_hdr
        load_hdr({str(multipart_bomb)!r})
    """, env=env)
    assert measured["error"][0] == "InputError", measured
    assert "part 1" in measured["error"][1]
    assert "\n" not in measured["error"][1]
    assert measured["peak_mb"] <= PEAK_MB
    with pytest.raises(InputError, match="part 1: size 32768x16384 exceeds the limit"):
        probe_hdr(multipart_bomb)


def test_exr_bytes_limit_counts_every_part(tmp_path, monkeypatch):
    path = multipart_exr(tmp_path / "two.exr", [(64, 32), (64, 64)])
    # 4 bytes per sample, 3 channels: part 0 24 KiB, part 1 48 KiB
    need = (64 * 32 + 64 * 64) * 3 * 4
    with pytest.raises(InputError, match=f"need {need} bytes, more than the limit of {need - 1}"):
        load_hdr(path, max_bytes=need - 1)
    assert load_hdr(path, max_bytes=need).pixels.shape == (32, 64, 3)
    monkeypatch.setenv(ENV_VAR, str(need - 1))
    with pytest.raises(InputError, match="more than the limit"):
        probe_hdr(path)


def test_environment_maps_get_the_larger_source_limit(tmp_path, monkeypatch) -> None:
    """A 9000² RGB EXR (972 MB as counted: over the KTX2 default, a plausible HDRI) passes the
    header checks; the same declared size as KTX2 data would not."""
    import struct

    from helpers import write_exr
    from iblkit.limits import DEFAULT_MAX_SOURCE_BYTES

    monkeypatch.delenv(ENV_VAR, raising=False)
    path = Path(write_exr(tmp_path / "big.exr", np.ones((8, 8, 3), np.float32)))
    data = bytearray(path.read_bytes())
    tag = b"dataWindow\x00box2i\x00"
    at = data.find(tag) + len(tag) + 4
    data[at + 8 : at + 16] = struct.pack("<ii", 8999, 8999)  # xMax, yMax
    path.write_bytes(bytes(data))
    need = 9000 * 9000 * 3 * 4
    assert DEFAULT_MAX_IMAGE_BYTES < need < DEFAULT_MAX_SOURCE_BYTES
    assert probe_hdr(path) == (9000, 9000)
    with pytest.raises(InputError, match="more than the limit"):
        probe_hdr(path, max_bytes=DEFAULT_MAX_IMAGE_BYTES)


def _png_header_only(path: Path, width: int, height: int) -> Path:
    """A PNG whose IHDR declares ``width`` x ``height`` RGBA8 and whose pixel data is a stub."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + \
            struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) +
                     chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))
    return path


def test_a_texture_declaring_too_many_pixels_is_refused_from_its_header(tmp_path):
    """The texture path's model (issue 33: float copies, mips, encoder and quality buffers)
    refuses a 20000² texture from its header; the reader alone counts its 16 bytes a pixel."""
    from iblkit import process_texture
    from iblkit.io.ldr import BYTES_PER_PIXEL, load_ldr
    from iblkit.io.memory import TEXTURE, TEXTURE_FIXED

    png = _png_header_only(tmp_path / "bomb.png", 20000, 20000)
    need = png.stat().st_size + 20000 * 20000 * TEXTURE["color"] + TEXTURE_FIXED  # 6.4 GB
    tracemalloc.start()
    try:
        with pytest.raises(InputError, match=f"decoded data would need {need} bytes"):
            process_texture(png, "color", output_dir=tmp_path)
        with pytest.raises(InputError, match=f"decoded data would need "
                                             f"{20000 * 20000 * BYTES_PER_PIXEL} bytes"):
            load_ldr(png, max_bytes=4 << 30)
        assert tracemalloc.get_traced_memory()[1] < 16 << 20  # nothing the size of the image
    finally:
        tracemalloc.stop()


def test_texture_limit_follows_the_variable_and_the_argument(tmp_path, monkeypatch):
    from PIL import Image

    from iblkit.io.ldr import load_ldr

    png = tmp_path / "t.png"
    Image.new("RGBA", (256, 256), (10, 20, 30, 255)).save(png)  # 1 MiB as counted
    monkeypatch.setenv(ENV_VAR, "512K")
    with pytest.raises(InputError, match="set IBLKIT_MAX_IMAGE_BYTES to allow more"):
        load_ldr(png)
    assert load_ldr(png, max_bytes=1 << 20).pixels.shape == (256, 256, 4)
    monkeypatch.delenv(ENV_VAR)
    assert load_ldr(png).pixels.shape == (256, 256, 4)
