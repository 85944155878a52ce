"""glTF / GLB material images and roles, folder role inference."""

from __future__ import annotations

import base64
import io
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from iblkit.cache import Cache
from iblkit.errors import FormatError, InputError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.batch import folder_items, infer_role, process_path
from iblkit.texture.gltf import gltf_images


def png_bytes(value: int, size: int = 8) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((size, size, 3), value, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def material_doc(images: list[dict]) -> dict:
    """Material 0: baseColor=img0, metallicRoughness=occlusion=img1 (ORM), normal=img2,
    emissive=img0 again; material 1 reuses img1 as occlusion only."""
    return {
        "asset": {"version": "2.0"},
        "images": images,
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}, {"source": 1, "sampler": 0}],
        "samplers": [{}],
        "materials": [
            {
                "pbrMetallicRoughness": {
                    "baseColorTexture": {"index": 0},
                    "metallicRoughnessTexture": {"index": 1},
                },
                "occlusionTexture": {"index": 1},
                "normalTexture": {"index": 2},
                "emissiveTexture": {"index": 0},
            },
            {"occlusionTexture": {"index": 3}},
        ],
    }


def make_glb(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def test_gltf_roles_and_dedup(tmp_path):
    (tmp_path / "tex").mkdir()
    for name, v in (("albedo", 200), ("orm", 90), ("my normal", 128)):
        (tmp_path / "tex" / f"{name}.png").write_bytes(png_bytes(v))
    images = [{"uri": "tex/albedo.png"}, {"uri": "tex/orm.png"}, {"uri": "tex/my%20normal.png"}]
    path = tmp_path / "scene.gltf"
    path.write_text(json.dumps(material_doc(images)))
    found, notes = gltf_images(path)
    assert notes == []
    assert [(g.image_index, g.role) for g in found] == [(0, "color"), (1, "linear"), (2, "normal")]
    assert found[2].path == tmp_path / "tex" / "my normal.png"

    results, _ = process_path(path, output_dir=tmp_path / "out", cache=Cache(tmp_path / "c"))
    assert [(Path(r.source).name, r.role) for r in results] == [
        ("albedo.png", "color"), ("orm.png", "linear"), ("my normal.png", "normal")
    ]
    assert [r.vk_format for r in results] == ["BC7_SRGB_BLOCK", "BC7_UNORM_BLOCK",
                                              "BC5_UNORM_BLOCK"]


def test_glb_buffer_view_and_data_uri(tmp_path):
    a, b = png_bytes(10), png_bytes(240)
    normal = png_bytes(128)
    binary = a + b"\0" * (-len(a) % 4) + b
    off_b = len(a) + (-len(a) % 4)
    doc = material_doc([
        {"bufferView": 0, "mimeType": "image/png", "name": "base"},
        {"bufferView": 1, "mimeType": "image/png"},
        {"uri": "data:image/png;base64," + base64.b64encode(normal).decode()},
    ])
    doc["buffers"] = [{"byteLength": len(binary)}]
    doc["bufferViews"] = [
        {"buffer": 0, "byteOffset": 0, "byteLength": len(a)},
        {"buffer": 0, "byteOffset": off_b, "byteLength": len(b)},
    ]
    path = tmp_path / "model.glb"
    path.write_bytes(make_glb(doc, binary))
    found, _ = gltf_images(path)
    assert [g.data for g in found] == [a, b, normal]
    assert [g.role for g in found] == ["color", "linear", "normal"]

    results, _ = process_path(path, output_dir=tmp_path / "o", cache=Cache(tmp_path / "c"))
    assert [r.source for r in results] == [f"{path}#images[{j}]" for j in range(3)]
    assert [r.output.name for r in results] == ["base.ktx2", "model_image1.ktx2",
                                                "model_image2.ktx2"]
    for r in results:
        assert read_ktx2(r.output).width == 8


def test_bad_glb_and_missing_image(tmp_path):
    bad = tmp_path / "bad.glb"
    good = make_glb({"asset": {}}, b"")
    bad.write_bytes(good[:12] + struct.pack("<II", 400, 0x4E4F534A) + b"{}")
    with pytest.raises(FormatError, match="truncated"):
        gltf_images(bad)
    missing = tmp_path / "m.gltf"
    missing.write_text(json.dumps(material_doc([{"uri": "nope.png"}] * 3)))
    with pytest.raises(InputError, match="does not exist"):
        gltf_images(missing)
    junk = tmp_path / "j.gltf"
    junk.write_text("{not json")
    with pytest.raises(FormatError):
        gltf_images(junk)


@pytest.mark.parametrize(
    ("name", "role"),
    [
        ("rock_basecolor.png", "color"), ("Rock_Base_Color.jpg", "color"),
        ("wood_albedo.png", "color"), ("lamp_emissive.png", "color"),
        ("t_diffuse.tga", "color"), ("brick_normal.png", "normal"), ("brick-nrm.png", "normal"),
        ("x_roughness.png", "mask"), ("x_metallic.png", "mask"), ("x_ao.png", "mask"),
        ("ceramic_small_diamond_ambient_occlusion.png", "mask"), ("x_ORM.png", "linear"),
        ("x_height.png", "mask"), ("x_mask.png", "mask"), ("leaf_opacity.png", "mask"),
        ("x_arm.png", "linear"), ("photo.png", None),
    ],
)
def test_infer_role(name, role):
    got = infer_role(name)
    assert (got.value if got else None) == role


def test_folder_skips_unknown_with_note(tmp_path):
    for name in ("a_basecolor.png", "a_normal.png", "readme.txt", "holiday.png"):
        (tmp_path / name).write_bytes(png_bytes(50))
    items, notes = folder_items(tmp_path)
    assert [(i.path.name, i.role.value) for i in items] == [
        ("a_basecolor.png", "color"), ("a_normal.png", "normal")
    ]
    assert len(notes) == 1 and "holiday.png" in notes[0]
