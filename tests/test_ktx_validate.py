"""Every KTX2 variant iblkit writes passes Khronos' own ``ktx validate`` (KTX-Software 4.4.2),
and ``iblkit info`` agrees with ``ktx info`` on format, levels and key/values; Khronos' libktx
(pyktx, tests/helpers.py ``assert_libktx_agrees``) loads each to the same header and bytes.

The tool lives in ``shared/tools/ktx-4.4.2``, in the shared folder the tests' rule finds
(tests/testenv.py: ``$IBLKIT_SHARED_DIR``, else the nearest ``shared/`` with data in or above
the clone); without it these tests skip with the reason.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_info_agrees, assert_libktx_agrees, ktx, needs_ktx, validate
from iblkit.formats import VkFormat, full_mip_count, level_byte_size
from iblkit.io import ktx2
from iblkit.io.ktx2 import Ktx2Texture, encode_ktx2
from testenv import DATA

# Key/values iblkit's products carry besides the writer's own (JSON, as the texture cache does).
PRODUCT_KV = {"iblkit.quality": b'{"psnr_rgb":40.5}', "iblkit.recipe": b'{"recipe":1}'}


def synthetic(vk: VkFormat, faces: int, mips: bool, seed: int = 0) -> Ktx2Texture:
    """Random payload of the right sizes: the container rules do not look inside blocks.
    Float formats get zeros so that no NaN pattern appears (tools may warn about those)."""
    w = 24
    h = w if faces == 6 else 12
    count = full_mip_count(w, h) if mips else 1
    rng = np.random.default_rng(seed)
    levels = []
    for i in range(count):
        size = faces * level_byte_size(vk, w, h, i)
        raw = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        levels.append(bytes(size) if "FLOAT" in vk.name and "BC6H" not in vk.name else raw)
    return Ktx2Texture(int(vk), w, h, faces, levels, dict(PRODUCT_KV))


@needs_ktx
@pytest.mark.parametrize("zstd_level", [None, 3], ids=["plain", "zstd"])
@pytest.mark.parametrize("mips", [False, True], ids=["base", "mips"])
@pytest.mark.parametrize("faces", [1, 6], ids=["2d", "cube"])
@pytest.mark.parametrize("vk", list(VkFormat), ids=lambda v: v.name)
def test_every_variant_passes_ktx_validate(tmp_path, vk, faces, mips, zstd_level):
    path = tmp_path / "t.ktx2"
    path.write_bytes(encode_ktx2(synthetic(vk, faces, mips), zstd_level=zstd_level))
    validate(path)
    assert_info_agrees(path)


@pytest.mark.parametrize("zstd_level", [None, 3], ids=["plain", "zstd"])
@pytest.mark.parametrize("faces", [1, 6], ids=["2d", "cube"])
@pytest.mark.parametrize("vk", list(VkFormat), ids=lambda v: v.name)
def test_libktx_reads_every_variant_as_iblkit_does(tmp_path, vk, faces, zstd_level):
    """Without the ktx binary: libktx itself loads what iblkit writes (header, level index,
    zstd, key/values) to the same values and level bytes."""
    path = tmp_path / "t.ktx2"
    path.write_bytes(encode_ktx2(synthetic(vk, faces, True), zstd_level=zstd_level))
    assert_libktx_agrees(path)


def test_libktx_reads_the_golden_files_as_iblkit_does():
    golden = sorted((DATA.root / "ktx2-golden").glob("*.ktx2"))
    assert golden, f"no golden KTX2 files in {DATA.root / 'ktx2-golden'}"
    for path in golden:  # files written by libktx's own `ktx create` among them
        assert_libktx_agrees(path)


@needs_ktx
@pytest.mark.parametrize("vk", list(VkFormat), ids=lambda v: v.name)
def test_layout_equals_ktx_create(tmp_path, vk):
    """``ktx create --raw`` from the same level bytes, rebuilt by iblkit with the tool's own
    key/values, is byte-identical: DFD, key/value layout, padding and alignment are libktx's."""
    tex = synthetic(vk, 1, False, seed=3)
    raw = tmp_path / "level0.bin"
    raw.write_bytes(tex.levels[0])
    ref = tmp_path / "ref.ktx2"
    res = ktx(
        "create", "--raw", "--width", tex.width, "--height", tex.height,
        "--format", vk.name, "--assign-primaries", "bt709", raw, ref,
    )
    assert res.returncode == 0, res.stderr
    data = ref.read_bytes()
    theirs = ktx2.decode_ktx2(data, "ref.ktx2")
    assert theirs.levels == tex.levels
    assert ktx2._assemble(theirs, theirs.key_values, None) == data
