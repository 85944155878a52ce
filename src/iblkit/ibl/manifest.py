"""The bake folder's ``manifest.json``: invalidation before products change, and verification.

Each product entry records ``file`` (a plain name in the bake folder), ``bytes`` and
``xxh3_128`` (the content hash of the file as written). :func:`verify_bake` checks every
product against it; ``iblkit info --verify DIR`` prints its lines.
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

from iblkit.cache import content_hash
from iblkit.errors import FormatError, IblkitError, InputError

MANIFEST_NAME = "manifest.json"
_HEX32 = frozenset("0123456789abcdef")


def invalidate_manifest(path: Path) -> None:
    """Remove ``path`` (if any) and make the removal durable before products are replaced."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise IblkitError(path, f"cannot remove the old manifest: {exc.strerror or exc}") from exc
    with contextlib.suppress(OSError, AttributeError):  # not every platform can fsync a folder
        fd = os.open(path.parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@dataclass(frozen=True)
class ProductCheck:
    """The outcome for one product: ``status`` is ``ok``, ``mismatch`` or ``missing``."""

    product: str
    file: str
    status: str
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def verify_bake(folder: str | os.PathLike[str]) -> list[ProductCheck]:
    """Check every product listed in ``folder/manifest.json`` against its recorded hash.

    A missing, unreadable or malformed manifest (including one without hashes, written by an
    older iblkit) is an :class:`InputError`/:class:`FormatError`.
    """
    path = Path(folder) / MANIFEST_NAME
    try:
        doc = json.loads(path.read_bytes())
    except FileNotFoundError as exc:
        raise InputError(path, "no manifest (not a bake folder, or an interrupted bake)") from exc
    except OSError as exc:
        raise InputError(path, f"cannot read: {exc.strerror or exc}") from exc
    except (ValueError, RecursionError) as exc:
        raise FormatError(path, f"invalid JSON: {exc}") from exc
    products = doc.get("products") if isinstance(doc, dict) else None
    if not isinstance(products, dict) or not products:
        raise FormatError(path, "no 'products' object")
    checks = []
    for product, entry in products.items():
        file, expect = _entry(path, product, entry)
        target = path.parent / file
        if not target.is_file():
            checks.append(ProductCheck(product, file, "missing"))
            continue
        got = content_hash(target)
        if got != expect:
            checks.append(ProductCheck(product, file, "mismatch",
                                       f"xxh3_128 {got}, manifest says {expect}"))
        else:
            checks.append(ProductCheck(product, file, "ok"))
    return checks


def product_file(path: Path, product: object, entry: object) -> str:
    """The ``file`` of a manifest entry, which must be a plain name inside the bake folder
    (a manifest may come from elsewhere: ``../x`` or ``/x`` must not point out of it)."""
    if not isinstance(entry, dict):
        raise FormatError(path, f"products[{product!r}] is not an object")
    file = entry.get("file")
    if not isinstance(file, str) or not file or file in (".", "..") or "/" in file \
            or "\\" in file or "\0" in file or (len(file) > 1 and file[1] == ":"):
        raise FormatError(path, f"products[{product!r}].file is not a plain file name")
    return file


def _entry(path: Path, product: object, entry: object) -> tuple[str, str]:
    file = product_file(path, product, entry)
    expect = entry.get("xxh3_128")  # type: ignore[union-attr]
    if not isinstance(expect, str) or len(expect) != 32 or not set(expect) <= _HEX32:
        raise FormatError(path, f"products[{product!r}] has no xxh3_128 hash (re-bake to add)")
    return file, expect
