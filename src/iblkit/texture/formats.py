"""Which GPU format a texture gets: the role's default, or an explicit ``--format`` choice.

| role | auto (default) | bc1 | bc7 |
|---|---|---|---|
| color | BC7_SRGB | BC1_RGB_SRGB (opaque only) | BC7_SRGB |
| linear | BC7_UNORM | BC1_RGB_UNORM (opaque only) | BC7_UNORM |
| mask | BC4_UNORM (one channel) | - | - |
| normal | BC5_UNORM (X, Y) | - | - |

Each choice has its own cache-key suffix, so two formats of one source never share an entry.
Roles are plain strings here (``Role`` values) so this module does not import the pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass

from iblkit.errors import UsageError
from iblkit.formats import VkFormat

#: Values of ``--format`` / ``format=``.
FORMAT_CHOICES = ("auto", "bc7", "bc1")


@dataclass(frozen=True)
class Encoding:
    """A texture's GPU format, its block codec ("bc1", "bc4", "bc5", "bc7") and cache suffix."""

    vk_format: VkFormat
    codec: str
    suffix: str


_DEFAULTS = {
    "color": Encoding(VkFormat.BC7_SRGB_BLOCK, "bc7", "_bc7s"),
    "linear": Encoding(VkFormat.BC7_UNORM_BLOCK, "bc7", "_bc7u"),
    "mask": Encoding(VkFormat.BC4_UNORM_BLOCK, "bc4", "_bc4u"),
    "normal": Encoding(VkFormat.BC5_UNORM_BLOCK, "bc5", "_bc5u"),
}
_BC1 = {
    "color": Encoding(VkFormat.BC1_RGB_SRGB_BLOCK, "bc1", "_bc1s"),
    "linear": Encoding(VkFormat.BC1_RGB_UNORM_BLOCK, "bc1", "_bc1u"),
}


def encoding_for(role: str, fmt: str = "auto") -> Encoding:
    """The encoding of ``role`` under ``fmt``; a combination that makes no sense is a
    UsageError (BC1 and BC7 are for colour and linear data only)."""
    if fmt not in FORMAT_CHOICES:
        raise UsageError(f"format {fmt!r}", f"unknown format; expected one of {FORMAT_CHOICES}")
    if fmt == "auto":
        return _DEFAULTS[role]
    if role not in _BC1:
        why = f"the {role} role is always {_DEFAULTS[role].vk_format.name.removesuffix('_BLOCK')}"
        raise UsageError(f"format {fmt!r}", f"{why}; {fmt} is for the color and linear roles")
    return _BC1[role] if fmt == "bc1" else _DEFAULTS[role]
