"""What a batch SPEC names: a folder, a glob, a .txt/.json list, or .gltf/.glb files.

Environment maps (.hdr, .exr) are baked; images are material textures whose role comes from
the file name (as ``iblkit textures`` infers it) or from a glTF material slot. Every entry
becomes one :class:`BatchItem` with a unique output name; an entry that cannot be used
becomes an item that already carries its error, so one bad entry never stops the others.
"""

from __future__ import annotations

import itertools
import json
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from iblkit.errors import InputError
from iblkit.io.files import MAX_TEXT_BYTES, glob_files, not_regular, read_error, read_input
from iblkit.names import safe_stem
from iblkit.texture.alpha import AlphaUse
from iblkit.texture.batch import IMAGE_SUFFIXES, gltf_items, infer_role

ENV_SUFFIXES = (".hdr", ".exr")
GLTF_SUFFIXES = (".gltf", ".glb")
_GLOB_CHARS = set("*?[")
#: (kind, path, label, role, error, output stem before de-duplication, material alpha use)
_Raw = tuple[str, Path, str, "str | None", "str | None", str, "AlphaUse | None"]


@dataclass(frozen=True)
class BatchItem:
    """One unit of work: bake an environment map (``kind == "env"``) or compress a texture."""

    kind: str  # "env" or "texture"
    path: Path
    name: str  # output stem, unique per kind (ignoring case)
    label: str  # what the report calls the input
    role: str | None = None  # texture role value
    error: str | None = None  # set when the entry cannot be processed at all
    #: what a glTF asset's materials say about the texture's alpha (OPAQUE: ignore; MASK,
    #: BLEND: keep, with MASK's cut-offs), as ``iblkit textures`` uses it; None elsewhere
    alpha: AlphaUse | None = None


def collect(spec: str | Path, scratch: Path) -> tuple[list[BatchItem], list[str]]:
    """Items and notes (skipped entries) of ``spec``; embedded glTF images go into ``scratch``.

    Raises :class:`InputError` only when the SPEC itself cannot be read.
    """
    text = str(spec)
    p = Path(spec)
    try:
        files = _spec_files(text, p)
    except OSError as exc:  # a name too long for the file system ...
        raise read_error(p, exc) from exc
    raw: list[_Raw] = []
    notes: list[str] = []
    for i, f in enumerate(files):
        raw += _entries(f, scratch / f"gltf{i}", notes)
    return _named(raw), notes


def _spec_files(text: str, p: Path) -> list[Path]:
    if _GLOB_CHARS & set(text) and not os.path.lexists(p):
        files = glob_files(text)  # loop-free and depth-bounded, unlike glob.glob
        if not files:
            raise InputError(text, "the glob matches no file")
    elif p.is_dir():
        files = sorted(f for f in p.iterdir() if f.is_file())
    elif p.suffix.lower() in (".txt", ".json"):
        files = _listed(p)
    elif p.suffix.lower() in GLTF_SUFFIXES or p.suffix.lower() in ENV_SUFFIXES:
        files = [p]
    elif not p.exists():
        raise InputError(p, "no such file or folder")
    else:
        raise InputError(p, "expected a folder, a glob, a .txt or .json list, or .gltf/.glb")
    return files


def _listed(p: Path) -> list[Path]:
    """Paths of a text list (one per line, ``#`` comments) or a JSON array of strings;
    relative paths are relative to the list's folder."""
    try:
        text = read_input(p, MAX_TEXT_BYTES, "the list").decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(p, f"cannot read the list: {exc}") from exc
    if p.suffix.lower() == ".json":
        try:
            entries = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(p, f"not valid JSON: {exc.msg} at line {exc.lineno}") from exc
        except RecursionError:
            raise InputError(p, "not valid JSON: nested too deeply") from None
        if not isinstance(entries, list) or not all(isinstance(e, str) for e in entries):
            raise InputError(p, "expected a JSON array of path strings")
    else:
        entries = [ln.strip() for ln in text.splitlines()]
        entries = [e for e in entries if e and not e.startswith("#")]
    if not entries:
        raise InputError(p, "the list names no file")
    return [p.parent / e for e in entries]


def _entries(f: Path, scratch: Path, notes: list[str]
             ) -> list[_Raw]:
    """(kind, path, label, role, error) of one file of the SPEC."""
    suffix = f.suffix.lower()
    unusable = _not_regular(f)
    if unusable is not None and suffix in (*ENV_SUFFIXES, *IMAGE_SUFFIXES, *GLTF_SUFFIXES):
        kind = "env" if suffix in ENV_SUFFIXES else "texture"
        return [(kind, f, str(f), None, unusable, f.stem, None)]  # a FIFO is never opened
    if suffix in ENV_SUFFIXES:
        return [("env", f, str(f), None, None, f.stem, None)]
    if suffix in IMAGE_SUFFIXES:
        role = infer_role(f.name)
        if role is None:
            notes.append(f"{f.name}: role not recognised from the file name, skipped")
            return []
        return [("texture", f, str(f), role.value, None, f.stem, None)]
    if suffix in GLTF_SUFFIXES:
        try:
            scratch.mkdir(parents=True, exist_ok=True)
            items, more = gltf_items(f, scratch)
        except InputError as exc:  # the whole line: it may name a file the asset refers to
            return [("texture", f, str(f), None, str(exc), f.stem, None)]
        notes += more
        return [("texture", it.path, it.label or str(it.path), it.role.value, None,
                 it.name or it.path.stem, it.alpha)
                for it in items]
    try:
        is_dir, exists = f.is_dir(), f.exists()
    except OSError as exc:  # a name too long for the file system, a loop of symlinks
        return [("texture", f, str(f), None, str(read_error(f, exc)), f.stem, None)]
    if is_dir:
        notes.append(f"{f}: a folder, skipped (name its files, or give it as the SPEC)")
    elif not exists:
        return [("texture", f, str(f), None, "no such file", f.stem, None)]
    else:
        notes.append(f"{f.name}: not an environment map, image or glTF asset, skipped")
    return []


def _not_regular(f: Path) -> str | None:
    """The item error for an entry that exists but is no regular file or folder (a FIFO, a
    device, a socket), None otherwise."""
    try:
        mode = os.stat(f).st_mode
    except (OSError, ValueError):
        return None  # missing: reported below, or by the reader
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return str(not_regular(f, mode))


def _named(raw: list[_Raw]) -> list[BatchItem]:
    """Unique output names per kind: the stem, then the stem and role, then the stem and the
    first free number (any count: each stem remembers where its numbers stopped)."""
    taken: set[tuple[str, str]] = set()
    next_number: dict[tuple[str, str], int] = {}
    items = []
    for kind, path, label, role, error, stem, alpha in raw:
        base = safe_stem(stem)
        key = (kind, base.casefold())
        start = next_number.get(key, 2)
        candidates = itertools.chain([base] + ([f"{base}_{role}"] if role else []),
                                     (f"{base}_{n}" for n in itertools.count(start)))
        for name in candidates:
            if (kind, name.casefold()) not in taken:
                break
        if name.startswith(f"{base}_") and name[len(base) + 1:].isdigit():
            next_number[key] = int(name[len(base) + 1:]) + 1
        taken.add((kind, name.casefold()))
        items.append(BatchItem(kind, path, name, label, role, error, alpha))
    return items
