"""What glTF material slots say beyond the de-duplicated image list of ``gltf.py``.

- An image that only ``occlusionTexture`` samples is read through its red channel alone, so
  it becomes a one-channel ``mask`` texture (BC4) instead of ``linear`` (BC7).
- A material whose ``occlusionTexture`` and ``metallicRoughnessTexture`` are different images
  can have them packed into one ORM texture (``--pack orm``, see ``texture/pack.py``).

Indices were already checked by ``gltf_images``; entries it skipped are ignored here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from iblkit.texture.gltf import GltfImage, load_gltf

OCCLUSION = "occlusionTexture"
METALLIC_ROUGHNESS = "metallicRoughnessTexture"


@dataclass(frozen=True)
class MaterialMaps:
    """The images[] index of each textured slot of one material."""

    index: int
    name: str
    slots: dict[str, int]


def material_maps(doc: dict) -> list[MaterialMaps]:
    """Slot → image index for every material (textures without a core source are left out)."""
    textures = doc.get("textures", [])
    out = []
    for m, material in enumerate(doc.get("materials", [])):
        if not isinstance(material, dict):
            continue
        slots = dict(material)
        slots.update(material.get("pbrMetallicRoughness", {}))
        found = {}
        for slot, ref in slots.items():
            if not slot.endswith("Texture") or not isinstance(ref, dict):
                continue
            t = ref.get("index")
            if isinstance(t, int) and 0 <= t < len(textures):
                source = textures[t].get("source")
                if isinstance(source, int):
                    found[slot] = source
        out.append(MaterialMaps(m, str(material.get("name") or f"material{m}"), found))
    return out


def occlusion_only_images(doc: dict) -> set[int]:
    """Images that occlusionTexture samples and no other slot of any material does."""
    occlusion, other = set(), set()
    for mat in material_maps(doc):
        for slot, image in mat.slots.items():
            (occlusion if slot == OCCLUSION else other).add(image)
    return occlusion - other


def single_channel_roles(path: Path, images: list[GltfImage]) -> list[GltfImage]:
    """``images`` with the occlusion-only ones turned from ``linear`` into ``mask``."""
    doc, _ = load_gltf(path)
    only = occlusion_only_images(doc)
    return [
        replace(img, role="mask") if img.role == "linear" and img.image_index in only else img
        for img in images
    ]
