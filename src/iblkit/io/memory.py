"""Peak-memory models of the input paths, computed from headers before anything is decoded.

A small hostile file can declare a huge image; the readers' own checks count what one
decoded image takes, but a path holds more at once: float copies, the cube's six faces and
the equirect built from them, the bake's alias table, a texture's mip chain, encoder and
quality buffers. Each function here returns the bytes the path needs at its peak, from the
sizes the headers declare, and :func:`check` refuses more than the one limit
(``IBLKIT_MAX_IMAGE_BYTES``, default :data:`~iblkit.limits.DEFAULT_MAX_SOURCE_BYTES`), so an
input is refused in one line before its first large allocation.

The coefficients are bytes per pixel of the path's stages as the code holds them (float32
RGB = 12, the alias build beside the equirect, etc.); those measured rather than counted
(the texture pipeline, which streams its levels a band of rows at a time) were measured on
the 2-core VM and rounded up. The
``test_the_*_model_bounds_a_real_*`` tests in ``tests/test_memory_models.py`` measure real
runs (cube faces, a cross, KTX2 cubes, a texture) and fail when one exceeds its model, so a
pipeline that grows shows up there. Not counted: the bake's own
products (its cubes, at most 2048² by default, a fixed amount whatever the input) and memory
a GPU driver holds outside the process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from iblkit.budget import Budget
from iblkit.limits import DEFAULT_MAX_SOURCE_BYTES, ENV_VAR, max_image_bytes

#: The float32 RGB image the bake works on.
RGB32 = 12
#: The alias table's build beside it (benchmarks.md: +432 MB over an 8192 x 4096 input on 2
#: threads, +462 MB on 16, i.e. up to 14 bytes a pixel) and the table itself.
ALIAS = 16
#: The equirect's upload: the GPU's RGBA16F copy (host memory on a CPU driver such as
#: lavapipe) and the fill blocks.
UPLOAD = 8
#: The equirect bake's stage: the image, the alias build and the upload, per source pixel.
BAKE = RGB32 + ALIAS + UPLOAD
#: cube_to_equirect's row blocks: up to 2^20 samples (2 x 2 per equirect pixel) of indices,
#: coordinates, values and their mean, at most this many bytes each (float64 directions,
#: the major-axis temporaries, int64 indices, the gathered values).
RESAMPLE_SAMPLE = 128
#: A KTX2 cube's row blocks (up to 2^18 texels): BC6H's bit planes and partitions, the
#: small-float channel words, at most this many bytes a texel (64 MiB a block).
KTX2_BLOCK_TEXEL = 256
#: The LDR loaders' row blocks: up to 2^20 float values, the sRGB decode's copies of each.
LDR_BLOCK_VALUE = 32
#: Bytes per source pixel of the texture pipeline by role, over the file (measured peaks on
#: the 2-core VM at 2048² and 4096², 8- and 16-bit, up to RGBA16, rounded up by half again,
#: docs/input.md): the decoded pixels and the decoder's copy while loading; then the pixels,
#: the uint8 levels for the encoder (5.3 a pixel with the mips), the floats of the level
#: below the one being made (a quarter of it; the base's floats exist only a band of rows at
#: a time, texture/rows.py), the blocks, one decoded level for the quality figures, and a
#: normal map's true unit normals below the base (4 a pixel) for its angular error.
TEXTURE = {"color": 16, "linear": 20, "normal": 24, "mask": 16}
#: BC1 also encodes and decodes the BC7 base level for comparison.
TEXTURE_BC1_EXTRA = 4
#: What the texture pipeline holds whatever the size: its bands of rows (at most
#: ``rows.BAND_TEXELS`` texels, or 32 rows of a wider image) and their temporaries, the
#: strip threads' buffers.
TEXTURE_FIXED = 32 << 20
#: An ORM pack's inputs: each decoded (RGBA16 at most), the decoder's copy of the one being
#: read; then the packed pixels (RGB16 at most) beside them.
ORM_INPUT = 8
ORM_PACKED = 6


@dataclass(frozen=True)
class Need:
    """What a path needs at its peak, in bytes, and the stage that peaks (for the message)."""

    bytes: int
    stage: str


def limit(max_bytes: int | None = None) -> int:
    """The limit the models are checked against."""
    return max_image_bytes(max_bytes, default=DEFAULT_MAX_SOURCE_BYTES)


def check(what: object, need: Need, max_bytes: int | None = None) -> None:
    """Refuse ``need`` above the limit: ``InputError(what, "decoded data would need N bytes
    at its peak (<stage>), more than the limit of L (set IBLKIT_MAX_IMAGE_BYTES ...)")``."""
    from iblkit.errors import InputError

    cap = limit(max_bytes)
    if need.bytes > cap:
        raise InputError(what, f"decoded data would need {need.bytes} bytes at its peak "
                               f"({need.stage}), more than the limit of {cap} (set {ENV_VAR} "
                               "to allow more)")


def equirect_bake(width: int, height: int, decoded: int) -> Need:
    """An equirect source: its decoded samples and the float image while loading, then the
    bake's image, alias build and upload."""
    px = width * height
    load = decoded + RGB32 * px
    bake = BAKE * px
    return Need(max(load, bake), "loading the map" if load > bake else
                f"the bake's image, alias table and upload at {BAKE} bytes a pixel")


def cube_bake(face: int, layout: str, reading: int) -> Need:
    """A cube input of face size ``face``: ``reading`` is what reading it holds at its peak
    (a face file beside the six float faces, the cross image and the faces cut from it, the
    KTX2 data and the faces decoded from it); then the six float faces with the 4F x 2F
    equirect built from them, and the equirect bake."""
    f2 = face * face
    faces = 6 * RGB32 * f2
    equirect = 8 * f2  # 4F x 2F pixels
    stages = {
        f"reading the {layout} input": reading,
        "six float faces and the equirect built from them":
            faces + RGB32 * equirect + RESAMPLE_SAMPLE * min(1 << 20, 4 * equirect),
        f"the bake of the {4 * face}x{2 * face} equirect": BAKE * equirect,
    }
    stage = max(stages, key=stages.__getitem__)
    return Need(stages[stage], stage)


def ldr_decode(path: Path, width: int, height: int) -> int:
    """A PNG/JPEG/TGA read to float32 RGB: the file, its 8- or 16-bit pixels (up to RGBA16),
    the float image and the conversion's row blocks."""
    px = width * height
    return _file_size(path) + (8 + RGB32) * px + LDR_BLOCK_VALUE * min(1 << 20, 3 * px)


def hdr_decode(decoded: int, width: int, height: int) -> int:
    """An EXR/.hdr read to float32 RGB: ``decoded`` (what the reader counts: every part's
    samples at 4 bytes, or a .hdr's RGBE and float image) and the float image."""
    return decoded + RGB32 * width * height


def ktx2_cube_decode(file_bytes: int, levels_bytes: int, face: int) -> int:
    """A KTX2 cube: the file, every level as decoded from zstd, the six float faces decoded
    from level 0 in row blocks (the decoders' temporaries), and the sanitising masks (two
    bytes a value)."""
    texels = 6 * face * face
    return (file_bytes + levels_bytes + (RGB32 + 6) * texels
            + KTX2_BLOCK_TEXEL * min(1 << 18, texels))


def texture(path: Path, role: str, width: int, height: int, fmt: str = "auto") -> Need:
    """A material texture of ``role``: the file, the pipeline's bytes per pixel and its
    fixed bands."""
    bpp = TEXTURE.get(role, max(TEXTURE.values())) + (TEXTURE_BC1_EXTRA if fmt == "bc1" else 0)
    return Need(_file_size(path) + bpp * width * height + TEXTURE_FIXED,
                f"the {role} texture pipeline at {bpp} bytes a pixel")


def orm_pack(inputs: list[tuple[Path, int, int]]) -> Need:
    """An ORM pack of ``(path, width, height)`` inputs: every input decoded together and the
    packed pixels at the largest one's size, then the linear texture pipeline on them (the
    inputs are let go first)."""
    files = sum(_file_size(p) for p, _, _ in inputs)
    pixels = [w * h for _, w, h in inputs]
    most = max(pixels)
    packing = (files + ORM_INPUT * (sum(pixels) + most) + ORM_PACKED * most
               + TEXTURE_FIXED)
    bpp = TEXTURE["linear"]
    pipeline = bpp * most + TEXTURE_FIXED
    if packing > pipeline:
        return Need(packing, f"the {len(inputs)} ORM inputs decoded together and packed")
    return Need(pipeline, f"the {len(inputs)} ORM inputs' packed texture at {bpp} bytes a "
                          "pixel")


def _file_size(path: Path) -> int:
    try:
        return os.stat(path).st_size
    except OSError:
        return 0  # the reader reports it


def check_texture(path: str | os.PathLike[str], role: str, fmt: str = "auto",
                  max_bytes: int | None = None) -> Need:
    """Refuse a texture whose pipeline would need more than the limit (header only); else
    what it needs."""
    from iblkit.io.ldr import probe_ldr

    p = Path(path)
    w, h = probe_ldr(p)
    need = texture(p, role, w, h, fmt)
    check(p, need, max_bytes)
    return need


def check_orm(paths: list[Path], max_bytes: int | None = None) -> Need:
    """Refuse an ORM pack whose inputs together would need more than the limit; else what
    it needs."""
    from iblkit.io.ldr import probe_ldr

    sizes = [(p, *probe_ldr(p)) for p in paths]
    need = orm_pack(sizes)
    check(" + ".join(str(p) for p in paths), need, max_bytes)
    return need


#: The texture pipelines of this process (``produce``, on a cache miss: from the load to the
#: write), each reserving its model's peak within the limit one texture is checked against:
#: textures on many threads together stay where one alone may go.
TEXTURES = Budget(limit, wait_stage="memory wait")
