"""Every KTX2 variant iblkit writes passes Khronos' own ``ktx validate`` (KTX-Software 4.4.2),
and ``iblkit info`` agrees with ``ktx info`` on format, levels and key/values.

The tool lives in ``../shared/tools/ktx-4.4.2`` beside the repository; without it these tests
skip with the reason.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from iblkit.formats import VkFormat, full_mip_count, level_byte_size
from iblkit.io import ktx2
from iblkit.io.ktx2 import Ktx2Texture, describe, encode_ktx2, read_ktx2

KTX_TOOL = Path(__file__).resolve().parents[2] / "shared" / "tools" / "ktx-4.4.2" / "bin" / "ktx"
needs_ktx = pytest.mark.skipif(not KTX_TOOL.is_file(), reason=f"ktx tool absent: {KTX_TOOL}")

# Key/values iblkit's products carry besides the writer's own (JSON, as the texture cache does).
PRODUCT_KV = {"iblkit.quality": b'{"psnr_rgb":40.5}', "iblkit.recipe": b'{"recipe":1}'}
SCHEMES = {0: "KTX_SS_NONE", 2: "KTX_SS_ZSTD"}


def ktx(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(KTX_TOOL), *map(str, args)], capture_output=True, text=True, timeout=60, check=False
    )


# The one finding allowed: warning 7010 names every key outside the KTX* set, and iblkit's
# products carry their quality and recipe under "iblkit." keys on purpose (the spec allows
# custom keys; the warning is informational).
CUSTOM_KEY_WARNING = 7010


def validate(path: Path) -> None:
    """``ktx validate``: valid, no errors, and no warning but 7010 for iblkit.* keys."""
    res = ktx("validate", "--format", "json", path)
    report = json.loads(res.stdout) if res.stdout.strip() else {}
    assert res.returncode == 0 and report.get("valid") is True, (res.stdout, res.stderr)
    for msg in report["messages"]:
        allowed = msg["id"] == CUSTOM_KEY_WARNING and 'key "iblkit.' in msg["details"]
        assert allowed, msg


def ktx_info(path: Path) -> dict:
    res = ktx("info", "--format", "json", path)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def assert_info_agrees(path: Path) -> None:
    """``iblkit info`` (describe) against ``ktx info``: format, faces, levels, placement, kvd."""
    ours = describe(read_ktx2(path))
    theirs = ktx_info(path)
    head = theirs["header"]
    vk_name = VkFormat(ours["vkFormat"]).name
    assert head["vkFormat"] == f"VK_FORMAT_{vk_name}"
    assert (head["pixelWidth"], head["pixelHeight"]) == (ours["width"], ours["height"])
    assert head["faceCount"] == ours["faces"]
    assert head["levelCount"] == ours["levelCount"] == len(theirs["index"]["levels"])
    scheme = {"none": 0, "zstd": 2}[ours["supercompression"]]
    assert head["supercompressionScheme"] == SCHEMES[scheme]
    for mine, other in zip(ours["levels"], theirs["index"]["levels"], strict=True):
        assert other["byteOffset"] == mine["offset"]
        assert other["byteLength"] == mine["length"]
        assert other["uncompressedByteLength"] == mine["bytes"]
    # ktx info shows custom keys as their raw bytes, the NUL iblkit writes after values included
    kvd = {
        k: bytes(v).removesuffix(b"\0").decode() if isinstance(v, list) else v
        for k, v in theirs["keyValueData"].items()
    }
    assert kvd == ours["keyValues"]
    raw_values = [bytes(v) for v in theirs["keyValueData"].values() if isinstance(v, list)]
    assert all(v.endswith(b"\0") for v in raw_values)
    dfd = theirs["dataFormatDescriptor"]["blocks"][0]
    assert dfd["transferFunction"].endswith(ours["dfd"]["transfer"].upper())
    assert dfd["bytesPlane"][0] == ours["dfd"]["bytesPlane0"]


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
