"""LDR loading: shared PBR textures, every mode round trip, to_rgba, and rejects."""

from __future__ import annotations

import io
import struct
import time
import tracemalloc
import zlib
from pathlib import Path

import imagecodecs
import numpy as np
import pytest
from PIL import Image

from iblkit.errors import InputError
from iblkit.io import ldr
from iblkit.io.ldr import LdrImage, load_ldr, to_rgba
from testenv import DATA

# the full material (1024²) or the repository's subset (256²): the same maps, smaller
SIZE = DATA.pbr_size

RNG = np.random.default_rng(3)


def save(path: Path, im: Image.Image, fmt: str, **kw) -> Path:
    im.save(path, fmt, **kw)
    return path


def png_chunk(kind: bytes, payload: bytes) -> bytes:
    body = kind + payload
    return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))


def with_chunk_after_ihdr(png: bytes, chunk: bytes) -> bytes:
    return png[:33] + chunk + png[33:]  # signature (8) + IHDR chunk (25)


# --- shared data ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "shape", "depth", "alpha"),
    [
        ("basecolor", (SIZE, SIZE, 3), 8, False),
        ("normal", (SIZE, SIZE, 4), 16, True),
        ("roughness", (SIZE, SIZE, 1), 16, False),
        ("ambient_occlusion", (SIZE, SIZE, 1), 16, False),
        ("metallic", (16, 16, 1), 8, False),
    ],
)
def test_shared_pbr_textures(name: str, shape: tuple, depth: int, alpha: bool) -> None:
    path = DATA.pbr_map(name)
    img = load_ldr(path)
    assert img.pixels.shape == shape and img.bit_depth == depth and img.has_alpha == alpha
    assert img.pixels.dtype == (np.uint16 if depth == 16 else np.uint8)
    assert img.pixels.flags.c_contiguous and img.path == path
    assert img.srgb_hint is None  # these files carry no sRGB/gAMA chunk


def test_shared_normal_map_keeps_16_bits() -> None:
    img = load_ldr(DATA.pbr_map("normal"))
    # Pillow reduces 16-bit RGBA to its high bytes: ours must agree there and keep the low bytes.
    with Image.open(DATA.pbr_map("normal")) as im:
        high = np.asarray(im.convert("RGBA"))
    np.testing.assert_array_equal((img.pixels >> 8).astype(np.uint8), high)
    assert len(np.unique(img.pixels[..., 0] & 0xFF)) > 64
    n = img.pixels[..., :3].astype(np.float64) / 65535 * 2 - 1
    assert abs(np.median(np.linalg.norm(n, axis=-1)) - 1) < 0.02  # tangent-space unit normals


def test_shared_grey16_matches_pillow() -> None:
    for name in ("roughness", "ambient_occlusion"):
        path = DATA.pbr_map(name)
        with Image.open(path) as im:
            assert im.mode == "I;16"  # Pillow decodes 16-bit grey losslessly
            ref = np.asarray(im).astype(np.uint16)
        np.testing.assert_array_equal(load_ldr(path).pixels[..., 0], ref)


def test_shared_metallic_is_zero() -> None:
    assert not load_ldr(DATA.pbr_map("metallic")).pixels.any()


# --- synthetic round trips -----------------------------------------------------------------


MODES_8BIT = [("L", 1), ("LA", 2), ("RGB", 3), ("RGBA", 4)]


@pytest.mark.parametrize(
    ("fmt", "mode", "channels"),
    [("PNG", *m) for m in MODES_8BIT] + [("TGA", *m) for m in MODES_8BIT if m[0] != "LA"],
)
def test_8bit_modes_round_trip(tmp_path: Path, fmt: str, mode: str, channels: int) -> None:
    # (Pillow writes no grey+alpha TGA.)
    arr = RNG.integers(0, 256, (7, 11, channels), dtype=np.uint8)
    im = Image.fromarray(arr[..., 0] if channels == 1 else arr, mode)
    img = load_ldr(save(tmp_path / f"x.{fmt.lower()}", im, fmt))
    np.testing.assert_array_equal(img.pixels, arr)
    assert img.bit_depth == 8 and img.has_alpha == (channels in (2, 4))


def test_tga_rle_round_trip(tmp_path: Path) -> None:
    arr = np.repeat(RNG.integers(0, 256, (5, 3, 4), dtype=np.uint8), 4, axis=1)
    path = save(tmp_path / "r.tga", Image.fromarray(arr, "RGBA"), "TGA", compression="tga_rle")
    np.testing.assert_array_equal(load_ldr(path).pixels, arr)


def test_palette_expanded(tmp_path: Path) -> None:
    palette = RNG.integers(0, 256, (256, 3), dtype=np.uint8)
    idx = RNG.integers(0, 256, (6, 9), dtype=np.uint8)
    im = Image.fromarray(idx, "P")
    im.putpalette(palette.tobytes())
    img = load_ldr(save(tmp_path / "p.png", im, "PNG"))
    np.testing.assert_array_equal(img.pixels, palette[idx])
    assert not img.has_alpha
    # With a transparent index the image gains an alpha channel.
    img = load_ldr(save(tmp_path / "pt.png", im, "PNG", transparency=int(idx[0, 0])))
    assert img.pixels.shape == (6, 9, 4)
    np.testing.assert_array_equal(img.pixels[..., :3], palette[idx])
    np.testing.assert_array_equal(img.pixels[..., 3], np.where(idx == idx[0, 0], 0, 255))


@pytest.mark.parametrize("sixteen", [False, True])
@pytest.mark.parametrize("channels", [1, 3])
def test_colour_key_becomes_alpha(tmp_path: Path, channels: int, sixteen: bool) -> None:
    dtype = np.uint16 if sixteen else np.uint8
    arr = RNG.integers(0, 4, (6, 7, channels)).astype(dtype)  # few values: the key recurs
    key = arr[0, 0]
    png = imagecodecs.png_encode(arr[..., 0] if channels == 1 else arr)
    fmt = ">" + ("H" if sixteen else "xB") * channels  # tRNS samples are always 2 bytes
    path = tmp_path / "k.png"
    path.write_bytes(with_chunk_after_ihdr(png, png_chunk(b"tRNS", struct.pack(fmt, *key))))
    img = load_ldr(path)
    assert img.pixels.shape == (6, 7, channels + 1) and img.has_alpha
    np.testing.assert_array_equal(img.pixels[..., :channels], arr)
    transparent = (arr == key).all(axis=-1)
    np.testing.assert_array_equal(
        img.pixels[..., -1], np.where(transparent, 0, np.iinfo(dtype).max)
    )


def test_bilevel_becomes_grey(tmp_path: Path) -> None:
    bits = RNG.integers(0, 2, (5, 12)).astype(bool)
    img = load_ldr(save(tmp_path / "b.png", Image.fromarray(bits), "PNG"))
    np.testing.assert_array_equal(img.pixels[..., 0], bits * np.uint8(255))


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_16bit_png_round_trip(tmp_path: Path, channels: int) -> None:
    arr = RNG.integers(0, 65536, (9, 10, channels), dtype=np.uint16)
    path = tmp_path / "w.png"
    path.write_bytes(imagecodecs.png_encode(arr[..., 0] if channels == 1 else arr))
    img = load_ldr(path)
    np.testing.assert_array_equal(img.pixels, arr)
    assert img.bit_depth == 16 and img.pixels.dtype == np.uint16


def test_16bit_grey_written_by_pillow(tmp_path: Path) -> None:
    arr = RNG.integers(0, 65536, (8, 5), dtype=np.uint16)
    im = Image.frombytes("I;16", (5, 8), arr.astype("<u2").tobytes())
    path = save(tmp_path / "g.png", im, "PNG")
    np.testing.assert_array_equal(load_ldr(path).pixels[..., 0], arr)


@pytest.mark.parametrize("mode", ["L", "RGB", "CMYK"])
def test_jpeg(tmp_path: Path, mode: str) -> None:
    y, x = np.mgrid[0:32, 0:48]
    smooth = (128 + 60 * np.sin(x / 8.0) * np.cos(y / 6.0)).astype(np.uint8)
    channels = {"L": 1, "RGB": 3, "CMYK": 4}[mode]
    arr = np.stack([smooth] * channels, axis=-1)
    im = Image.fromarray(arr[..., 0] if channels == 1 else arr, mode)
    path = save(tmp_path / "j.jpg", im, "JPEG", quality=95)
    img = load_ldr(path)
    with Image.open(path) as ref:
        expect = np.asarray(ref.convert("L" if mode == "L" else "RGB"))
    assert img.pixels.shape == (32, 48, 1 if mode == "L" else 3)
    np.testing.assert_array_equal(img.pixels.reshape(expect.shape), expect)
    if mode != "CMYK":  # CMYK -> RGB is not the identity; the rest stays near the source
        assert np.abs(img.pixels.astype(int) - arr.astype(int)).max() <= 8
    assert img.srgb_hint is None


@pytest.mark.parametrize(
    ("chunk", "hint"),
    [
        (png_chunk(b"sRGB", b"\x00"), True),
        (png_chunk(b"gAMA", struct.pack(">I", 45455)), True),
        (png_chunk(b"gAMA", struct.pack(">I", 100000)), False),
        (png_chunk(b"gAMA", struct.pack(">I", 70000)), None),
    ],
)
def test_srgb_hint(tmp_path: Path, chunk: bytes, hint: bool | None) -> None:
    bio = io.BytesIO()
    Image.new("RGB", (3, 2), (10, 20, 30)).save(bio, "PNG")
    path = tmp_path / "h.png"
    path.write_bytes(with_chunk_after_ihdr(bio.getvalue(), chunk))
    assert load_ldr(path).srgb_hint is hint


# --- to_rgba -------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_to_rgba(dtype) -> None:
    top = np.iinfo(dtype).max
    g = np.array([[[1], [2]]], dtype)
    cases = {
        1: (g, [[[1, 1, 1, top], [2, 2, 2, top]]]),
        2: (np.concatenate([g, g + 5], -1), [[[1, 1, 1, 6], [2, 2, 2, 7]]]),
        3: (np.array([[[1, 2, 3], [4, 5, 6]]], dtype), [[[1, 2, 3, top], [4, 5, 6, top]]]),
        4: (np.array([[[1, 2, 3, 9], [4, 5, 6, 8]]], dtype), [[[1, 2, 3, 9], [4, 5, 6, 8]]]),
    }
    for channels, (px, expect) in cases.items():
        img = LdrImage(px, 8 * px.itemsize, Path("x"), channels in (2, 4), None)
        out = to_rgba(img)
        assert out.dtype == dtype and out.shape == (1, 2, 4)
        np.testing.assert_array_equal(out, np.array(expect, dtype))
        assert not np.shares_memory(out, px)


# --- rejects -------------------------------------------------------------------------------


def test_missing_directory_empty_and_not_an_image(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_ldr(tmp_path / "nope.png")
    with pytest.raises(InputError, match="directory"):
        load_ldr(tmp_path)
    (tmp_path / "e.png").write_bytes(b"")
    with pytest.raises(InputError, match="empty file"):
        load_ldr(tmp_path / "e.png")
    (tmp_path / "t.png").write_text("this is a text file, not an image at all\n")
    with pytest.raises(InputError, match="not a png, jpeg or tga image") as err:
        load_ldr(tmp_path / "t.png")
    assert err.value.what == str(tmp_path / "t.png")


def _encoded(fmt: str, sixteen: bool = False) -> bytes:
    if sixteen:
        return imagecodecs.png_encode(RNG.integers(0, 65536, (40, 40, 3), dtype=np.uint16))
    bio = io.BytesIO()
    Image.fromarray(RNG.integers(0, 256, (40, 40, 3), dtype=np.uint8)).save(bio, fmt)
    return bio.getvalue()


@pytest.mark.parametrize(
    ("fmt", "sixteen"), [("PNG", False), ("PNG", True), ("JPEG", False), ("TGA", False)]
)
def test_truncated(tmp_path: Path, fmt: str, sixteen: bool) -> None:
    data = _encoded(fmt, sixteen)
    for cut in (len(data) // 2, len(data) - 40):
        path = tmp_path / f"t{cut}"
        path.write_bytes(data[:cut])
        with pytest.raises(InputError) as err:
            load_ldr(path)
        assert err.value.what == str(path)


@pytest.mark.parametrize("sixteen", [False, True])
def test_corrupt_png_data(tmp_path: Path, sixteen: bool) -> None:
    data = bytearray(_encoded("PNG", sixteen))
    idat = data.find(b"IDAT")
    data[idat + 40] ^= 0xFF
    path = tmp_path / "c.png"
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match="corrupt"):
        load_ldr(path)


def _png_with_size(width: int, height: int) -> bytes:
    bio = io.BytesIO()
    Image.new("RGB", (4, 4)).save(bio, "PNG")
    data = bytearray(bio.getvalue())
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    return bytes(data)


@pytest.mark.parametrize(("w", "h"), [(100000, 100000), (40000, 4), (4, 32769)])
def test_absurd_size_fails_before_decoding(tmp_path: Path, w: int, h: int) -> None:
    path = tmp_path / "big.png"
    path.write_bytes(_png_with_size(w, h))
    tracemalloc.start()
    try:
        with pytest.raises(InputError, match=f"size {w}x{h} outside"):
            load_ldr(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 << 20
    assert Image.MAX_IMAGE_PIXELS is not None  # Pillow's own limit is restored afterwards


def test_absurd_jpeg_size(tmp_path: Path) -> None:
    data = bytearray(_encoded("JPEG"))
    sof = data.find(b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", 40000, 40000)
    path = tmp_path / "big.jpg"
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match="size 40000x40000 outside"):
        load_ldr(path)


def test_unsupported_mode(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = save(tmp_path / "f.png", Image.new("RGB", (2, 2)), "PNG")
    monkeypatch.setattr(ldr.Image, "open", lambda *a, **k: Image.new("F", (2, 2)))
    with pytest.raises(InputError, match="unsupported pixel mode F"):
        load_ldr(path)


def test_pillows_limit_survives_concurrent_decodes(tmp_path: Path) -> None:
    # Texture workers decode on threads; a save/restore per call lets an early finisher
    # restore None over Pillow's limit for the rest of the process.
    import threading

    from iblkit.io import ldr

    limit = Image.MAX_IMAGE_PIXELS
    inside = threading.Barrier(2)
    leave_first = threading.Event()
    seen_by_second: list[int | None] = []

    def first() -> None:
        with ldr._own_size_limit():
            inside.wait()
            leave_first.wait()

    def second() -> None:
        with ldr._own_size_limit():
            inside.wait()
            leave_first.set()  # the first leaves while the second is still decoding
            time.sleep(0.05)
            seen_by_second.append(Image.MAX_IMAGE_PIXELS)

    threads = [threading.Thread(target=f) for f in (first, second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert seen_by_second == [None]  # still lifted while the second decodes
    assert limit == Image.MAX_IMAGE_PIXELS


def interlaced_png(px: np.ndarray) -> bytes:
    """An Adam7-interlaced 8-bit PNG of (h, w, c) uint8 pixels (c = 1 to 4), written here
    (Pillow writes no interlaced PNGs)."""
    h, w, c = px.shape
    passes = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2),
              (0, 1, 1, 2))
    raw = b"".join(b"\0" + row.tobytes() for x0, y0, dx, dy in passes
                   for row in px[y0::dy, x0::dx] if row.size)
    ihdr = struct.pack(">IIBBBBB", w, h, 8, {1: 0, 2: 4, 3: 2, 4: 6}[c], 0, 0, 1)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", zlib.compress(raw))
            + png_chunk(b"IEND", b""))


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_plain_8bit_png_goes_to_libpng_with_pillows_samples(tmp_path, monkeypatch, channels):
    """Grey, grey + alpha, RGB and RGBA 8-bit PNGs are decoded by libpng (imagecodecs), to
    the samples Pillow decodes; interlaced ones (libpng warns on each) and keyed transparency
    stay with Pillow."""
    rng = np.random.default_rng(channels)
    px = rng.integers(0, 256, (37, 53, channels), dtype=np.uint8)
    calls = []
    real = ldr.imagecodecs.png_decode
    monkeypatch.setattr(ldr.imagecodecs, "png_decode", lambda d: calls.append(1) or real(d))
    plain = tmp_path / "plain.png"
    Image.fromarray(px[..., 0] if channels == 1 else px).save(plain)
    interlaced = tmp_path / "interlaced.png"
    interlaced.write_bytes(interlaced_png(px))
    for path, libpng in ((plain, True), (interlaced, False)):
        calls.clear()
        img = load_ldr(path)
        assert bool(calls) == libpng, path.name
        want = np.asarray(Image.open(path))
        assert np.array_equal(img.pixels, want.reshape(px.shape))
        assert np.array_equal(img.pixels, px)
        assert img.has_alpha == (channels in (2, 4))
    if channels in (1, 3):  # a tRNS colour key: Pillow turns it into alpha
        keyed = tmp_path / "keyed.png"
        key = int(px[0, 0, 0]) if channels == 1 else tuple(int(v) for v in px[0, 0])
        Image.fromarray(px[..., 0] if channels == 1 else px).save(keyed, transparency=key)
        calls.clear()
        img = load_ldr(keyed)
        assert not calls and img.has_alpha and img.pixels.shape[2] == channels + 1
