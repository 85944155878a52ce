"""The bake folder's ``manifest.json``: the typed record, invalidation, and verification.

:class:`Manifest` is what a bake reports, built from the textures it holds in memory (a
product file is hashed, streamed, but never decoded back); ``to_dict()`` is the JSON. Each
product entry records ``file`` (a plain name in the bake folder), ``bytes`` and
``xxh3_128`` (the content hash of the file as written). :func:`verify_bake` checks every
product against it; ``iblkit info --verify DIR`` prints its lines.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import stat
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from iblkit.cache import content_hash
from iblkit.errors import FormatError, IblkitError, InputError
from iblkit.ibl.recipe import BakeRecipe
from iblkit.io.files import not_regular
from iblkit.io.ktx2 import SUPERCOMPRESSION_ZSTD, Ktx2Texture, stored_ratio
from iblkit.text import printable

if TYPE_CHECKING:
    from iblkit.gpu.device import AdapterInfo

MANIFEST_NAME = "manifest.json"
#: NAME_MAX of the common file systems: a longer product name cannot be a file.
MAX_NAME_BYTES = 255
_HEX32 = frozenset("0123456789abcdef")


def _present(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """The pairs whose value is set, in order: absent fields stay out of the JSON."""
    return {k: v for k, v in pairs if v is not None}


@dataclass
class ProductEntry:
    """One product file: its name in the bake folder, size, hash, and texture description."""

    file: str
    bytes: int
    xxh3_128: str | None = None
    format: str | None = None  # the texture fields are None for the alias table
    width: int | None = None
    height: int | None = None
    faces: int | None = None
    levels: int | None = None
    supercompression: str | None = None
    zstd_ratio: float | None = None
    #: The sub-folder holding ``file`` (``--target khronos``); None: the bake folder itself.
    folder: str | None = None

    @classmethod
    def of(cls, path: Path, tex: Ktx2Texture | None) -> ProductEntry:
        """The entry of ``path``, described from ``tex`` (None: not a texture)."""
        from iblkit.cache import content_hash
        from iblkit.formats import format_info

        # streamed: the products are not read back whole (8k: 128 MB)
        entry = cls(file=path.name, bytes=path.stat().st_size, xxh3_128=content_hash(path))
        if tex is not None:
            entry.format = format_info(tex.vk_format).name
            entry.width, entry.height = tex.width, tex.height
            entry.faces, entry.levels = tex.face_count, tex.level_count
            if tex.supercompression == SUPERCOMPRESSION_ZSTD:
                entry.supercompression = "zstd"
                entry.zstd_ratio = round(stored_ratio(path.read_bytes()), 4)
        return entry

    def to_dict(self) -> dict[str, Any]:
        return _present(list(asdict(self).items()))


@dataclass
class TargetRecord:
    """One engine target's files (``manifest.targets``): its version and sub-folder, whether
    the files came from the cache, the specular chain baked for it, and each file's size and
    XXH3-128 (filled in as the files are placed)."""

    version: str
    folder: str
    cache_hit: bool
    files: dict[str, dict[str, Any]] = field(default_factory=dict)
    specular: dict[str, Any] | None = None

    @classmethod
    def of(cls, found: Any) -> TargetRecord:
        """From a bake's ``TargetFiles`` (the target, its files, the hit, its schedule)."""
        s = found.schedule
        return cls(version=found.target.version, folder=found.target.name,
                   cache_hit=found.cache_hit, files={name: {} for name in found.paths},
                   specular={"face_size": s.face_size, "levels": s.levels,
                             "roughness": list(s.roughness)})

    def to_dict(self) -> dict[str, Any]:
        return _present([("version", self.version), ("folder", self.folder),
                         ("cache_hit", self.cache_hit), ("specular", self.specular),
                         ("files", {k: dict(v) for k, v in self.files.items()})])


@dataclass
class Source:
    """The input: its path and hash, size and format, or the error a fallback replaced."""

    path: str
    hash: str | None = None
    width: int | None = None
    height: int | None = None
    format: str | None = None
    error: str | None = None
    layout: str | None = None  # equirect, faces, cross-h, cross-v, ktx2 (bake_source.py)
    rotate: float | None = None  # degrees about +Y
    nonfinite: str | None = None  # the loader's NaN/Inf policy

    def to_dict(self) -> dict[str, Any]:
        return _present(list(asdict(self).items()))


@dataclass
class Quality:
    """What the bake measured: clamps, BC6H RMSLE per product, the irradiance mean."""

    negatives_clamped: int | None = None
    nonfinite_repaired: int | None = None
    clamped_texels: int | None = None
    rmsle: dict[str, float] | None = None
    irradiance_mean: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return _present(list(asdict(self).items()))


def _ms(d: dict[str, float]) -> dict[str, float]:
    return {k: round(v, 3) for k, v in d.items()}


@dataclass
class Timings:
    """``timings_ms``: GPU passes, the call's wall stages and, for a GPU bake, the rest.

    ``startup``, ``open_gpu`` and ``background`` are None for a fallback bake.
    """

    gpu: dict[str, float] = field(default_factory=dict)
    wall: dict[str, float] = field(default_factory=dict)
    total_wall: float = 0.0
    startup: dict[str, Any] | None = None
    open_gpu: dict[str, float] | None = None
    background: dict[str, Any] | None = None
    unattributed: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return _present([("gpu", _ms(self.gpu)), ("gpu_timed", bool(self.gpu)),
                         ("wall", _ms(self.wall)), ("total_wall", round(self.total_wall, 3)),
                         ("startup", self.startup), ("open_gpu", self.open_gpu),
                         ("background", self.background),
                         ("unattributed", None if self.unattributed is None
                          else round(self.unattributed, 3))])


@dataclass
class Manifest:
    """What a bake made, from what, with which settings, on which adapter, how fast."""

    fallback: bool
    source: Source
    recipe: BakeRecipe
    face_size: int  # the recipe's, or the one chosen from the source's width
    adapter: AdapterInfo
    cache_hits: dict[str, bool]
    products: dict[str, ProductEntry]
    timings: Timings
    quality: Quality = field(default_factory=Quality)
    iblkit: str = ""
    versions: dict[str, str] = field(default_factory=dict)
    sh: dict[str, Any] | None = None  # order-2 SH of the source (ibl/sh.py), None: fallback
    warnings: list[str] = field(default_factory=list)
    #: Faces above 2048 only: peak resident memory (process high-water mark) and wall time.
    resources: dict[str, float] | None = None
    #: The BC6H encoder the recipe's choice resolved to ("gpu" or "cpu"); None: uncompressed.
    bc6h_encoder: str | None = None
    #: ``--sheen`` only: what the sheen products hold (ibl/sheen.py ``manifest_block``).
    sheen: dict[str, Any] | None = None
    #: ``--target`` only: the targets (``khronos`` included) and their files, by name.
    targets: dict[str, TargetRecord] | None = None

    def __post_init__(self) -> None:
        if not self.iblkit or not self.versions:
            import numpy as np
            import wgpu

            from iblkit._version import __version__

            self.iblkit = self.iblkit or __version__
            self.versions = self.versions or {
                "iblkit": __version__, "wgpu": wgpu.__version__, "numpy": np.__version__,
                "python": platform.python_version()}

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``manifest.json`` (and ``iblkit bake --json``)."""
        return {
            "iblkit": self.iblkit,
            "fallback": self.fallback,
            "source": self.source.to_dict(),
            "recipe": self._recipe_dict(),
            "adapter": self.adapter.to_dict(),
            "versions": dict(self.versions),
            "cache_hits": dict(self.cache_hits),
            "products": {k: v.to_dict() for k, v in self.products.items()},
            "timings_ms": self.timings.to_dict(),
            "quality": self.quality.to_dict(),
            "sh": self.sh,
            "warnings": list(self.warnings),
            **({"resources": dict(self.resources)} if self.resources is not None else {}),
            **({"sheen": dict(self.sheen)} if self.sheen is not None else {}),
            **({"targets": {k: v.to_dict() for k, v in self.targets.items()}}
               if self.targets is not None else {}),
        }

    def _recipe_dict(self) -> dict[str, Any]:
        """The recipe as baked: the face size and BC6H encoder it resolved to."""
        d = {**asdict(self.recipe), "face_size": self.face_size}
        if self.bc6h_encoder is None:
            d.pop("bc6h_encoder")
        else:
            d["bc6h_encoder"] = self.bc6h_encoder
            from iblkit.ibl.recipe import cpu_encoder_name

            d["bc6h_encoder_name"] = ("iblkit-wgsl" if self.bc6h_encoder == "gpu"
                                      else cpu_encoder_name(self.recipe.bc6h_quality))
        return d

    def to_json(self) -> bytes:
        return (json.dumps(self.to_dict(), indent=2) + "\n").encode()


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
    """The outcome for one product: ``status`` is ``ok``, ``mismatch``, ``missing`` or
    ``refused`` (a symlink, a FIFO or device, outside the folder, or in a target's sub-folder
    that is a symlink: never read)."""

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
    doc = read_manifest(path, "no manifest (not a bake folder, or an interrupted bake)")
    products = doc.get("products") if isinstance(doc, dict) else None
    targets = doc.get("targets") if isinstance(doc, dict) else None
    if not isinstance(products, dict) or not (products or targets):
        raise FormatError(path, "no 'products' object")
    checks = []
    seen: set[str] = set()
    for product, entry in products.items():
        file, expect = _entry(path, product, entry)
        folder = product_folder(path, product, entry)
        if folder:
            file = f"{folder}/{file}"
        seen.add(file)
        checks.append(_check_file(path.parent, product, file, expect))
    checks += _target_checks(path, targets, seen)
    return checks


def product_refusal(root: Path, file: str) -> tuple[str, str] | None:
    """Why the product ``file`` (a plain name, or ``<sub-folder>/<name>`` of ``--target``) of
    the bake folder ``root`` must not be read: ``("missing", "")`` or ``("refused", why)``,
    None for a regular file of its folder. A sub-folder that is a symlink is refused, not
    followed (it may point anywhere), as is a product that is not a regular file of its folder
    (:func:`_unsafe_product`). ``info --verify`` and the runtime loader both ask here."""
    target = root / file
    if target.parent != root and target.parent.is_symlink():
        return "refused", "its folder is a symlink"
    home = os.path.join(os.path.realpath(root), *Path(file).parts[:-1])
    return _unsafe_product(target, home)


def _check_file(root: Path, product: str, file: str, expect: str) -> ProductCheck:
    """``file`` checked in ``root``: refused or missing as :func:`product_refusal` says, else
    hashed."""
    target = root / file
    refused = product_refusal(root, file)
    if refused is not None:
        return ProductCheck(product, file, *refused)
    try:
        got = content_hash(target)
    except InputError as exc:  # swapped for a FIFO since the check, unreadable ...
        return ProductCheck(product, file, "refused", exc.why or str(exc))
    if got != expect:
        return ProductCheck(product, file, "mismatch", f"xxh3_128 {got}, manifest says {expect}")
    return ProductCheck(product, file, "ok")


def product_folder(path: Path, product: object, entry: object) -> str:
    """An entry's sub-folder (``--target khronos``): "" when absent, else a plain name (as
    ``file`` must be)."""
    folder = entry.get("folder") if isinstance(entry, dict) else None
    if folder is None:
        return ""
    return product_file(path, f"{product}.folder", {"file": folder})


def _target_checks(path: Path, targets: object, seen: set[str]) -> list[ProductCheck]:
    """Every file of ``manifest.targets`` (those already checked as products once)."""
    if targets is None:
        return []
    if not isinstance(targets, dict):
        raise FormatError(path, "'targets' is not an object")
    checks = []
    for name, record in targets.items():
        if not isinstance(record, dict) or not isinstance(record.get("files"), dict):
            raise FormatError(path, f"targets[{name!r}] has no 'files' object")
        folder = product_file(path, f"targets[{name!r}]", {"file": record.get("folder")})
        for rel, entry in record["files"].items():
            file, expect = _entry(path, f"{name}/{rel}", {**entry, "file": rel}
                                  if isinstance(entry, dict) else entry)
            if f"{folder}/{file}" not in seen:
                checks.append(_check_file(path.parent, str(name), f"{folder}/{file}", expect))
    return checks


def _unsafe_product(target: Path, folder_real: str) -> tuple[str, str] | None:
    """(status, detail) for a product that is not a regular file of ``folder_real`` itself:
    ``missing``, or ``refused`` for a symlink (it may point anywhere: /etc/passwd), a FIFO or
    device, or a path that resolves outside the folder; None for a product to hash."""
    try:
        info = os.lstat(target)
    except FileNotFoundError:
        return "missing", ""
    except OSError as exc:
        return "refused", f"cannot read: {(exc.strerror or str(exc)).lower()}"
    if stat.S_ISLNK(info.st_mode):
        return "refused", "a symlink (products are plain files in the bake folder)"
    if not stat.S_ISREG(info.st_mode):
        return "refused", not_regular(target, info.st_mode).why or ""
    if os.path.dirname(os.path.realpath(target)) != folder_real:
        return "refused", "resolves outside the bake folder"
    return None


def read_manifest(path: Path, missing: str) -> Any:
    """The parsed JSON of a manifest: a regular file of at most ``MAX_TEXT_BYTES``, nested
    no deeper than JSON allows here; every failure is one line naming ``path``
    (``missing`` says what an absent one means)."""
    from iblkit.io.files import MAX_TEXT_BYTES, read_input

    if not os.path.lexists(path):
        raise InputError(path, missing)
    data = read_input(path, MAX_TEXT_BYTES, "the manifest")
    try:
        return json.loads(data)
    except RecursionError:
        raise FormatError(path, "invalid JSON: nested too deeply") from None
    except ValueError as exc:  # also bad UTF-8
        raise FormatError(path, f"invalid JSON: {exc}") from exc


def product_file(path: Path, product: object, entry: object) -> str:
    """The ``file`` of a manifest entry, which must be a plain name inside the bake folder
    (a manifest may come from elsewhere: ``../x`` or ``/x`` must not point out of it)."""
    if not isinstance(entry, dict):
        raise FormatError(path, f"products[{product!r}] is not an object")
    file = entry.get("file")
    where = f"products[{printable(product)[:80]!r}].file"
    if not isinstance(file, str) or not file or file in (".", "..") or "/" in file \
            or "\\" in file or "\0" in file or (len(file) > 1 and file[1] == ":"):
        raise FormatError(path, f"{where} is not a plain file name")
    if len(file.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES:
        raise FormatError(path, f"{where} is {len(file)} characters long, not a file name "
                                f"(at most {MAX_NAME_BYTES} bytes)")
    return file


def _entry(path: Path, product: object, entry: object) -> tuple[str, str]:
    file = product_file(path, product, entry)
    expect = entry.get("xxh3_128")  # type: ignore[union-attr]
    if not isinstance(expect, str) or len(expect) != 32 or not set(expect) <= _HEX32:
        raise FormatError(path, f"products[{product!r}] has no xxh3_128 hash (re-bake to add)")
    return file, expect
