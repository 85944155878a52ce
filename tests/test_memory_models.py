"""Issue 33 item 1: every input path's peak memory is modelled from headers
(``iblkit.io.memory``) and checked against the one limit before anything large is allocated.

Per path, a file of a few KB declaring a huge image is refused in one line, in a fresh
interpreter whose peak RSS stays at or below 256 MB; the model's numbers keep legitimate
inputs under the default (16k equirects, 4096-per-side cubes, 8192² textures); a small input
exactly at a lowered limit still loads and one byte less is refused; and measured peaks of
small real runs stay at or below their models, so a pipeline that grows is caught here.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zstandard

from helpers import png_header, write_exr
from iblkit.errors import InputError
from iblkit.io import memory
from iblkit.limits import DEFAULT_MAX_SOURCE_BYTES, ENV_VAR
from reference.hostile import run_measured

PEAK_MB = 256
FACES = ("px", "nx", "py", "ny", "pz", "nz")


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    return {**env, **extra}


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "iblkit", *args], capture_output=True,
                          text=True, timeout=300, env=env or _env())


def cube_ktx2(path: Path, vk: int, side: int, zstd: bool = True) -> Path:
    """A one-level ``side``² cube KTX2 of format ``vk`` whose texels are zeros in one zstd
    frame (kilobytes for any size): a small cube's file with its sizes raised."""
    from iblkit.formats import level_byte_size
    from iblkit.io.ktx2 import Ktx2Texture, encode_ktx2

    small = encode_ktx2(Ktx2Texture(vk, 8, 8, 6, [bytes(6 * level_byte_size(vk, 8, 8, 0))]),
                        zstd_level=3 if zstd else None)
    dfd_offset, dfd_length = struct.unpack_from("<2I", small, 48)
    raw = 6 * level_byte_size(vk, side, side, 0)
    cobj = zstandard.ZstdCompressor(level=1).compressobj(size=raw)
    chunk = bytes(1 << 20)
    frame = b"".join(cobj.compress(chunk) for _ in range(raw // len(chunk)))
    frame += cobj.compress(bytes(raw % len(chunk))) + cobj.flush()
    head = bytearray(small[:80])
    struct.pack_into("<2I", head, 20, side, side)
    struct.pack_into("<I", head, 40, 1)  # levelCount
    struct.pack_into("<2I", head, 56, 0, 0)  # no key/values
    dfd = small[dfd_offset:dfd_offset + dfd_length]
    struct.pack_into("<2I", head, 48, 104, len(dfd))
    index = struct.pack("<3Q", 104 + len(dfd), len(frame), raw)
    path.write_bytes(bytes(head) + index + dfd + frame)
    return path


# --- the model's numbers ---------------------------------------------------------------------


def test_legitimate_inputs_fit_the_default():
    """16k equirects keep baking: the model of a 16384 x 8192 RGBA float32 EXR (what the
    reader counts: 4 channels at 4 bytes) is 4.8 GB, under the 5 GiB default; so are the
    4096-per-side cubes that resample to it, 8192² textures of every role (BC1 too) and an
    ORM pack of three 8192² maps."""
    p16k = 16384 * 8192
    need = memory.equirect_bake(16384, 8192, 16 * p16k)
    assert need.bytes == memory.BAKE * p16k == 36 * p16k == 4_831_838_208
    assert need.bytes < DEFAULT_MAX_SOURCE_BYTES == 5 << 30
    f = 4096
    for layout, reading in (("faces", memory.hdr_decode(16 * f * f, f, f) + 72 * f * f),
                            ("cross", memory.RGB32 * 12 * f * f + 72 * f * f),
                            ("ktx2", memory.ktx2_cube_decode(12 << 10, 6 * 4 * f * f, f))):
        cube = memory.cube_bake(f, layout, reading)
        assert cube.bytes == memory.BAKE * 8 * f * f == need.bytes, layout  # the bake peaks
    for role, fmt in [(role, "auto") for role in memory.TEXTURE] + [("color", "bc1")]:
        need = memory.texture(Path("-"), role, 8192, 8192, fmt).bytes
        assert need <= 1.7e9 < DEFAULT_MAX_SOURCE_BYTES, (role, fmt)
    assert memory.orm_pack([(Path("-"), 8192, 8192)] * 3).bytes < DEFAULT_MAX_SOURCE_BYTES


def test_the_issues_bombs_exceed_the_default():
    f = 8192  # the 12 KB BC6H cube and the six 65 KB PNG faces
    assert memory.cube_bake(f, "ktx2", memory.ktx2_cube_decode(12 << 10, 6 * f * f, f)
                            ).bytes == 36 * 8 * f * f > DEFAULT_MAX_SOURCE_BYTES
    need = memory.texture(Path("-"), "color", 32768, 32768).bytes
    assert need == 16 * 32768**2 + memory.TEXTURE_FIXED > DEFAULT_MAX_SOURCE_BYTES
    # the audit's 16000² normal map, and its three 16000² ORM inputs
    assert memory.texture(Path("-"), "normal", 16000, 16000).bytes > DEFAULT_MAX_SOURCE_BYTES
    assert memory.orm_pack([(Path("-"), 16000, 16000)] * 3).bytes > DEFAULT_MAX_SOURCE_BYTES


# --- tiny files declaring huge images: one line, small peak ----------------------------------


def _refused_small(code: str, match: str, env: dict[str, str] | None = None) -> None:
    measured = run_measured(code, env=env or _env())
    assert measured["error"] is not None, measured
    kind, text = measured["error"]
    assert kind in ("InputError", "FormatError"), measured
    assert match in text, text
    assert measured["peak_mb"] <= PEAK_MB, measured


@pytest.fixture(scope="module")
def bombs(tmp_path_factory) -> dict[str, Path]:
    from iblkit.formats import VkFormat

    d = tmp_path_factory.mktemp("bombs")
    faces = d / "faces"
    faces.mkdir()
    for name in FACES:
        png_header(faces / f"{name}.png", 8192, 8192)
    out = {
        "bc6h cube": cube_ktx2(d / "bc6h.ktx2", VkFormat.BC6H_UFLOAT_BLOCK, 8192),
        "b10g11r11 cube": cube_ktx2(d / "b10.ktx2", VkFormat.B10G11R11_UFLOAT_PACK32, 8192),
        "faces": faces,
        "cross": png_header(d / "cross.png", 32768, 24576),
        "texture": png_header(d / "rock_basecolor.png", 32768, 32768),
    }
    for name in ("ao", "roughness", "metallic"):
        out[f"orm {name}"] = png_header(d / f"rock_{name}.png", 16000, 16000, mode=0)
    return out


def test_small_files_stay_small(bombs):
    for key in ("bc6h cube", "b10g11r11 cube"):
        assert bombs[key].stat().st_size < 64 << 10, key


@pytest.mark.parametrize("path", ["bc6h cube", "b10g11r11 cube", "faces", "cross"])
def test_a_cube_declaring_huge_faces_is_refused_small(path, bombs):
    layout = {"faces": "faces", "cross": "cross"}.get(path, "ktx2")
    _refused_small(f"""
        from pathlib import Path
        from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source
        opts = SourceOptions(layout={layout!r})
        load_source(Path({str(bombs[path])!r}), probe_source(Path({str(bombs[path])!r}), opts),
                    opts)
    """, "at its peak (the bake of the 32768x16384 equirect)")


def test_a_texture_declaring_a_huge_image_is_refused_small(bombs, tmp_path):
    _refused_small(f"""
        from iblkit import process_texture
        process_texture({str(bombs['texture'])!r}, "color", output_dir={str(tmp_path)!r})
    """, f"would need {os.path.getsize(bombs['texture']) + 16 * 32768**2 + memory.TEXTURE_FIXED}"
         " bytes at its peak (the color texture pipeline at 16 bytes a pixel)")


def test_orm_inputs_are_counted_together(bombs, tmp_path):
    paths = [str(bombs[f"orm {n}"]) for n in ("ao", "roughness", "metallic")]
    _refused_small(f"""
        from iblkit.texture.pack import pack_orm
        pack_orm(*{paths!r}, output_dir={str(tmp_path)!r})
    """, "the 3 ORM inputs decoded together and packed")
    run = _cli("texture", "--pack", "orm", *paths, "-o", str(tmp_path / "o"))
    assert run.returncode == 1
    (line,) = run.stderr.strip().splitlines()
    assert line.startswith(f"iblkit: error: {' + '.join(paths)}: decoded data would need")


def test_bake_cli_refuses_a_huge_cube_in_one_line(bombs, tmp_path):
    run = _cli("bake", str(bombs["bc6h cube"]), "-o", str(tmp_path / "out"), "--json")
    assert run.returncode == 1
    (line,) = run.stderr.strip().splitlines()
    assert line.startswith(f"iblkit: error: {bombs['bc6h cube']}: decoded data would need")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_an_equirect_over_a_lowered_limit_is_refused_small(tmp_path):
    """At the default every equirect the pixel limits allow (2^28) fits; with the limit
    lowered, a header declaring 8192 x 4096 is refused before the file is hashed or read."""
    from helpers import write_rgbe

    hdr = write_rgbe(tmp_path / "small.hdr", np.zeros((4, 8, 4), np.uint8))
    data = hdr.read_bytes().replace(b"-Y 4 +X 8", b"-Y 4096 +X 8192")
    hdr.write_bytes(data)
    _refused_small(f"""
        from pathlib import Path
        from iblkit.ibl.bake_source import SourceOptions, probe_source
        probe_source(Path({str(hdr)!r}), SourceOptions())
    """, "(the bake's image, alias table and upload at 36 bytes a pixel)",
        env=_env(**{ENV_VAR: "1G"}))


def test_manifest_and_list_reads_are_capped_small(tmp_path):
    (tmp_path / "bake").mkdir()
    with (tmp_path / "bake" / "manifest.json").open("wb") as fh:
        fh.truncate(400 << 20)
    with (tmp_path / "l.json").open("wb") as fh:
        fh.truncate(400 << 20)
    _refused_small(f"""
        from iblkit.ibl.manifest import verify_bake
        verify_bake({str(tmp_path / 'bake')!r})
    """, "the manifest is 419430400 bytes")
    _refused_small(f"""
        from iblkit.batch.spec import collect
        collect({str(tmp_path / 'l.json')!r}, {str(tmp_path / 's')!r})
    """, "the list is 419430400 bytes")


# --- at the limit: still works ---------------------------------------------------------------


def test_an_equirect_exactly_at_the_limit_loads(tmp_path, monkeypatch):
    from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source

    exr = Path(write_exr(tmp_path / "sky.exr", np.ones((64, 128, 3), np.float32)))
    need = memory.equirect_bake(128, 64, 3 * 4 * 128 * 64).bytes
    monkeypatch.setenv(ENV_VAR, str(need))
    probe = probe_source(exr, SourceOptions())
    assert load_source(exr, probe, SourceOptions()).pixels.shape == (64, 128, 3)
    monkeypatch.setenv(ENV_VAR, str(need - 1))
    with pytest.raises(InputError, match=f"would need {need} bytes at its peak"):
        probe_source(exr, SourceOptions())


def test_a_cube_exactly_at_the_limit_loads(tmp_path, monkeypatch):
    from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source

    faces = tmp_path / "faces"
    faces.mkdir()
    for name in FACES:
        write_exr(faces / f"{name}.exr", np.full((16, 16, 3), 0.5, np.float32))
    opts = SourceOptions(layout="faces")
    monkeypatch.delenv(ENV_VAR, raising=False)
    probe_source(faces, opts)
    # the model of this input, as the loader computes it
    from iblkit.io.cube_input import _image_probe

    reading = max(_image_probe(faces / f"{n}.exr")[2] for n in FACES) + 7 * 12 * 16 * 16
    need = memory.cube_bake(16, "faces", reading).bytes
    monkeypatch.setenv(ENV_VAR, str(need))
    probe = probe_source(faces, opts)
    assert load_source(faces, probe, opts).pixels.shape == (32, 64, 3)
    monkeypatch.setenv(ENV_VAR, str(need - 1))
    with pytest.raises(InputError, match=f"would need {need} bytes at its peak"):
        probe_source(faces, opts)


def test_a_bake_at_a_small_limit_works_end_to_end(tmp_path):
    """The CLI bakes a small map with the limit set just above its model (the bake's own
    products, read back as KTX2 against the same variable, stay under it too)."""
    exr = write_exr(tmp_path / "sky.exr", np.full((128, 256, 3), 0.25, np.float32))
    need = memory.equirect_bake(256, 128, 3 * 4 * 256 * 128).bytes
    run = _cli("bake", exr, "-o", str(tmp_path / "out"), "--json",
               env=_env(**{ENV_VAR: str(need)}))
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "out" / "manifest.json").is_file()
    run = _cli("bake", exr, "-o", str(tmp_path / "out2"), env=_env(**{ENV_VAR: str(need - 1)}))
    assert run.returncode == 1
    assert run.stderr.strip().splitlines()[-1].startswith(
        f"iblkit: error: {exr}: decoded data would need {need} bytes at its peak")


# --- the models bound what the code really holds ---------------------------------------------


def _measured_delta(setup: str, run: str) -> float:
    """MB the process's peak grows by running ``run`` after ``setup`` (fresh interpreter)."""
    measured = run_measured(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent / 'reference')!r})
        from peak import peak_mb
        {setup}
        base = peak_mb()
        {run}
        result = peak_mb() - base
    """, env=_env())
    assert measured["error"] is None, measured
    return measured["result"]


def test_the_cube_model_bounds_a_real_load(tmp_path):
    f = 256
    faces = tmp_path / "faces"
    faces.mkdir()
    rng = np.random.default_rng(1)
    for name in FACES:
        write_exr(faces / f"{name}.exr", rng.random((f, f, 3), np.float32))
    from iblkit.io.cube_input import _image_probe

    reading = max(_image_probe(faces / f"{n}.exr")[2] for n in FACES) + 7 * 12 * f * f
    model = memory.cube_bake(f, "faces", reading)
    delta = _measured_delta(
        "from pathlib import Path\n"
        "        from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source\n"
        "        opts = SourceOptions(layout='faces')",
        f"img = load_source(Path({str(faces)!r}), probe_source(Path({str(faces)!r}), opts), "
        "opts)")
    # the load and resampling stages (the bake's are the GPU's and the alias builder's)
    assert delta * 2**20 <= model.bytes, (delta, model)


TEXTURE_CASES = {  # role, channels, bit depth, format
    "colour RGBA8": ("color", 4, 8, "auto"),
    "colour RGB8 BC1": ("color", 3, 8, "bc1"),
    "normal RGB8": ("normal", 3, 8, "auto"),
    "normal RGBA16": ("normal", 4, 16, "auto"),
    "linear RGBA16": ("linear", 4, 16, "auto"),
    "mask grey8": ("mask", 1, 8, "auto"),
}


def _noise_png(path: Path, n: int, channels: int, bits: int, seed: int) -> Path:
    import imagecodecs

    rng = np.random.default_rng(seed)
    dtype = np.uint8 if bits == 8 else np.uint16
    px = rng.integers(0, np.iinfo(dtype).max, (n, n, channels), dtype=dtype, endpoint=True)
    if channels in (2, 4):
        px[..., -1] |= np.iinfo(dtype).max // 2 + 1  # translucent, never cut out
    path.write_bytes(imagecodecs.png_encode(px.squeeze(), level=1))
    return path


@pytest.mark.parametrize("case", TEXTURE_CASES)
def test_the_texture_model_bounds_a_real_encode(case, tmp_path):
    """A 1536² texture of each role (8- and 16-bit, BC1) peaks under its model; the model's
    per-pixel part is most of it at this size (the fixed bands are 32 MiB)."""
    role, channels, bits, fmt = TEXTURE_CASES[case]
    n = 1536
    png = _noise_png(tmp_path / f"rock_{role}.png", n, channels, bits, 2)
    warm = _noise_png(tmp_path / f"warm_{role}.png", 16, channels, bits, 3)
    model = memory.texture(png, role, n, n, fmt)
    opts = (f"{role!r}, TextureOptions(preset='fast', encoder='cpu', format={fmt!r}), "
            "use_cache=False")
    delta = _measured_delta(
        f"from iblkit import TextureOptions, process_texture\n"
        f"        process_texture({str(warm)!r}, {opts}, output_dir={str(tmp_path / 'w')!r})",
        f"process_texture({str(png)!r}, {opts}, output_dir={str(tmp_path / 'o')!r})")
    assert delta * 2**20 <= model.bytes, (delta, model.bytes / 2**20)


def test_the_orm_model_bounds_a_real_pack(tmp_path):
    n = 1536
    paths = [_noise_png(tmp_path / f"rock_{k}.png", n, 1, 8, i)
             for i, k in enumerate(("ao", "roughness", "metallic"))]
    warm = [_noise_png(tmp_path / f"warm_{k}.png", 16, 1, 8, i)
            for i, k in enumerate(("ao", "roughness", "metallic"))]
    model = memory.orm_pack([(p, n, n) for p in paths])
    opts = "TextureOptions(preset='fast', encoder='cpu'), use_cache=False"
    delta = _measured_delta(
        f"from iblkit import TextureOptions\n"
        f"        from iblkit.texture.pack import pack_orm\n"
        f"        pack_orm(*{[str(p) for p in warm]!r}, {opts}, "
        f"output_dir={str(tmp_path / 'w')!r})",
        f"pack_orm(*{[str(p) for p in paths]!r}, {opts}, output_dir={str(tmp_path / 'o')!r})")
    assert delta * 2**20 <= model.bytes, (delta, model.bytes / 2**20)


@pytest.mark.parametrize("fmt", ["BC6H_UFLOAT_BLOCK", "B10G11R11_UFLOAT_PACK32"])
def test_the_ktx2_cube_model_bounds_a_real_load(fmt, tmp_path):
    """A KTX2 cube's faces are decoded in row blocks straight into the float faces (the
    whole-level decode held the level as float32 RGBA and a copy: 6.5 GB for a 4096 B10G11R11
    cube whose model is 4.8 GB)."""
    from iblkit.formats import VkFormat
    from iblkit.io.cube_input import _probe_cube_ktx2

    f = 1024
    path = cube_ktx2(tmp_path / "cube.ktx2", VkFormat[fmt], f)
    head = _probe_cube_ktx2(path, memory.limit())
    model = memory.cube_bake(f, "ktx2", memory.ktx2_cube_decode(head.file_bytes,
                                                                  head.levels_bytes, f))
    delta = _measured_delta(
        "from pathlib import Path\n"
        "        from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source\n"
        "        opts = SourceOptions(layout='ktx2')",
        f"img = load_source(Path({str(path)!r}), probe_source(Path({str(path)!r}), opts), "
        "opts)")
    assert delta * 2**20 <= model.bytes, (delta, model.bytes / 2**20)


def test_the_cross_model_bounds_a_real_load(tmp_path):
    from PIL import Image

    from iblkit.io.cube_input import _image_probe

    f = 512
    cross = tmp_path / "cross.png"
    rng = np.random.default_rng(3)
    Image.fromarray((rng.random((3 * f, 4 * f, 3)) * 255).astype(np.uint8)).save(
        cross, compress_level=1)
    w, h, reading = _image_probe(cross)
    model = memory.cube_bake(f, "cross", max(reading, 12 * w * h + 72 * f * f))
    delta = _measured_delta(
        "from pathlib import Path\n"
        "        from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source\n"
        "        opts = SourceOptions(layout='cross')",
        f"img = load_source(Path({str(cross)!r}), probe_source(Path({str(cross)!r}), opts), "
        "opts)")
    assert delta * 2**20 <= model.bytes, (delta, model.bytes / 2**20)
