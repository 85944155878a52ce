"""Safe output file names from untrusted text (glTF image names and URIs, input file names).

:func:`safe_stem` turns any string into one plain file-name stem that stays inside the output
folder on POSIX and Windows: no separators, no ``..``, no drive or UNC prefix, no control or
reserved characters, no reserved device name, and short enough for ``NAME_MAX`` with room for
an extension, a de-duplication suffix and a temporary-file prefix.
"""

from __future__ import annotations

import re
import unicodedata

import xxhash

#: Longest stem in UTF-8 bytes: leaves room for ``.ktx2``, ``_normal_12`` and the temp prefix.
MAX_STEM_BYTES = 200
FALLBACK = "texture"
_UNSAFE = re.compile(r'[<>:"/\\|?*]')
# Windows device names, with or without an extension ("CON.png" is the console too)
_RESERVED = re.compile(r"(CON|PRN|AUX|NUL|CLOCK\$|COM[0-9¹²³]|LPT[0-9¹²³])(\..*)?",
                       re.IGNORECASE)


def safe_stem(name: str, fallback: str = FALLBACK) -> str:
    """A safe file-name stem derived from ``name`` (``fallback`` when nothing usable is left).

    Only the last path component (``/`` or ``\\``) counts; control and format characters and
    ``<>:"|?*`` become ``_``; leading and trailing dots and spaces go; reserved device names get
    a ``_`` prefix; a stem longer than :data:`MAX_STEM_BYTES` is cut and given a hash of the
    whole ``name``, so distinct long names stay distinct.
    """
    text = str(name)
    last = re.split(r"[/\\]", text)[-1]
    cleaned = "".join("_" if _is_unprintable(ch) else ch for ch in last)
    cleaned = _UNSAFE.sub("_", cleaned).strip(" .")
    if not cleaned:
        cleaned = fallback
    if _RESERVED.fullmatch(cleaned):
        cleaned = f"_{cleaned}"
    raw = cleaned.encode("utf-8", "surrogateescape")
    if len(raw) > MAX_STEM_BYTES:
        tag = xxhash.xxh3_64(text.encode("utf-8", "surrogateescape")).hexdigest()
        head = raw[: MAX_STEM_BYTES - len(tag) - 1].decode("utf-8", "ignore").rstrip(" .")
        cleaned = f"{head}-{tag}"
    return cleaned


def _is_unprintable(ch: str) -> bool:
    # control, format (bidi overrides), surrogate, private and unassigned; line separators
    cat = unicodedata.category(ch)
    return cat[0] == "C" or cat in ("Zl", "Zp")
