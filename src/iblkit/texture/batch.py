"""Many textures at once: folders (role from the file name), glTF assets, parallel processing.

Textures run in a thread pool: the block encoders release the GIL and share one pool of
strip workers, and numpy releases it in the filters. On the GPU path the workers' chains share
submissions through one :class:`~iblkit.codecs.gpu_batch.GpuBatcher` (a texel budget per
submission), so while the GPU encodes some textures the workers load, filter and write others.
Entries are de-duplicated by (source hash, role) before anything runs, so two entries never
write the same cache file at the same time; a duplicate gets a copy of its twin's output.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

from iblkit.atomic import atomic_write_bytes
from iblkit.cache import Cache, content_hash
from iblkit.codecs.gpu_batch import GpuBatcher
from iblkit.errors import InputError, UsageError
from iblkit.io.files import check_regular
from iblkit.limits import naming_memory_errors
from iblkit.names import safe_stem
from iblkit.text import printable
from iblkit.texture.alpha import AlphaUse, gltf_alpha_uses, texture_alpha_use
from iblkit.texture.encoders import resolve_encoder
from iblkit.texture.gltf import gltf_images, load_gltf
from iblkit.texture.gltf_roles import single_channel_roles
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import process_texture
from iblkit.texture.processes import plan_textures
from iblkit.texture.roles import Role, TextureResult, as_role

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tga")
#: Most textures in flight by default: one per core up to this. Their memory is bounded by
#: ``io.memory.TEXTURES`` (a texture waits until its modelled peak fits beside the others'),
#: not by fewer threads; past this the GIL, not the cores, limits the host's share: on a
#: 16-core H100 host 48 textures of 1024² ran at 15.2 / 19.1 / 20.6 / 13.4 textures/s with
#: 4 / 6 / 8 / 16 threads (2026-12-25, docs/benchmarks.md).
MAX_DEFAULT_JOBS = 8


def default_jobs() -> int:
    """Textures in flight when the caller does not say: one per core, at most
    :data:`MAX_DEFAULT_JOBS`."""
    return min(MAX_DEFAULT_JOBS, os.cpu_count() or 1)

_NAME_ROLES = {
    Role.COLOR: {"basecolor", "albedo", "diffuse", "emissive", "emission", "color", "colour"},
    Role.NORMAL: {"normal", "normals", "nrm", "norm"},
    # one channel of data: BC4
    Role.MASK: {
        "roughness", "rough", "metallic", "metalness", "ao", "occlusion", "height",
        "displacement", "opacity", "mask",
    },
    Role.LINEAR: {"orm", "arm", "rma", "mra", "linear"},  # packed channels
}


@dataclass(frozen=True)
class TextureItem:
    """One texture to process: a file, its role, an output stem and a display label."""

    path: Path
    role: Role
    name: str | None = None
    label: str | None = None
    image_index: int | None = None  # glTF images[] index, for glTF sources
    alpha: AlphaUse | None = None  # what the glTF materials say about its alpha


def infer_role(filename: str) -> Role | None:
    """Role from a file name's words, the last recognised word winning
    (``rock_basecolor.png`` → color, ``rock_ambient_occlusion.png`` → linear)."""
    stem = Path(filename).stem.lower()
    words = [w for w in re.split(r"[^a-z0-9]+", stem) if w]
    joined = "".join(words)
    for word in reversed(words):
        for role, names in _NAME_ROLES.items():
            if word in names:
                return role
    if "basecolor" in joined:  # base_color, Base-Color
        return Role.COLOR
    return None


def folder_items(folder: str | Path) -> tuple[list[TextureItem], list[str]]:
    """Images directly in ``folder`` with roles from their names; unknown names become notes."""
    root = Path(folder)
    items, notes = [], []
    try:
        files = sorted(root.iterdir())
    except OSError as exc:
        raise InputError(root, f"cannot list folder: {exc.strerror or exc}") from exc
    for file in files:
        try:
            usable = file.suffix.lower() in IMAGE_SUFFIXES and file.is_file()
        except OSError as exc:
            raise InputError(file, f"cannot read: {exc.strerror or exc}") from exc
        if not usable:
            continue
        role = infer_role(file.name)
        if role is None:
            notes.append(f"{file.name}: role not recognised from the file name, skipped")
        else:
            items.append(TextureItem(file, role))
    return items, notes


def gltf_items(path: str | Path, scratch: Path) -> tuple[list[TextureItem], list[str]]:
    """Items of a .gltf/.glb; embedded images are written into ``scratch`` first."""
    p = Path(path)
    images, notes = gltf_images(p)
    images = single_channel_roles(p, images)
    uses = gltf_alpha_uses(load_gltf(p)[0])
    items = []
    for img in images:
        alpha = texture_alpha_use(uses, img.image_index, img.role)
        if img.path is not None:
            items.append(TextureItem(img.path, Role(img.role), img.name, None, img.image_index,
                                     alpha))
        else:
            file = scratch / f"image{img.image_index}{img.suffix}"
            if not file.exists():
                atomic_write_bytes(file, img.data or b"")
            label = f"{p}#images[{img.image_index}]"
            items.append(TextureItem(file, Role(img.role), img.name, label, img.image_index,
                                     alpha))
    return items, notes


def _output_names(items: Sequence[TextureItem]) -> list[str]:
    """Safe output stems (see :func:`~iblkit.names.safe_stem`: names come from untrusted
    assets), with the role appended where one name has several roles (``rock.png`` as colour
    and linear → ``rock_color``, ``rock_linear``). Names are compared ignoring case, as on
    case-insensitive file systems."""
    bases = [safe_stem(it.name or it.path.stem) for it in items]
    roles: dict[str, set[Role]] = {}
    for b, it in zip(bases, items, strict=True):
        roles.setdefault(b.casefold(), set()).add(it.role)
    return [
        b if len(roles[b.casefold()]) == 1 else f"{b}_{it.role.value}"
        for b, it in zip(bases, items, strict=True)
    ]


def _identity(item: TextureItem, source_hash: str) -> tuple[object, ...]:
    """What decides an entry's output: its bytes, role and material alpha use."""
    return source_hash, item.role, item.alpha


def _check_clashes(items: Sequence[TextureItem], names: Sequence[str],
                   hashes: Sequence[str]) -> None:
    """Two different textures must never write one output name (ignoring case): refused
    before any work, the same way in one run as across runs (an output is always named after
    its source)."""
    first: dict[str, int] = {}
    for i, n in enumerate(names):
        j = first.setdefault(n.casefold(), i)
        if _identity(items[j], hashes[j]) != _identity(items[i], hashes[i]):
            a, b = (printable(items[k].label or str(items[k].path)) for k in (j, i))
            raise UsageError(f"{n}.ktx2", f"{a} and {b} would both be written to it; "
                             "rename one, or process them in separate runs")


def process_textures(
    items: Iterable[TextureItem | tuple[str | Path, Role | str]],
    jobs: int | None = None,
    progress: Callable[[TextureResult], None] | None = None,
    options: TextureOptions | None = None,
    *,
    output_dir: str | Path | None = None,
    cache: Cache | None = None,
    use_cache: bool = True,
    gpu_batch: GpuBatcher | bool = True,
    processes: bool | None = None,
) -> list[TextureResult]:
    """Process textures in parallel; results come back in the order of ``items``.

    ``options`` (a :class:`TextureOptions`, None: the defaults; as in
    :func:`process_texture`) apply to every texture. ``processes``: where the textures
    run (:mod:`iblkit.texture.processes`): ``None`` in worker processes when they encode on
    a real GPU (not a CPU driver), are enough to pay for the workers' start (or the workers
    run already) and ``gpu_batch`` is not a batcher, else on threads of this process;
    ``True``/``False`` say so. ``jobs``: textures at once (default: one per
    core, at most 16 in processes and 8 on threads). ``gpu_batch`` (threads): on the GPU
    encoders, ``True`` shares submissions between textures (a :class:`GpuBatcher` with the
    default texel budget), ``False`` gives each texture its own, a :class:`GpuBatcher` is
    used as it is (shared with other calls, e.g. ORM packs; the caller closes it); in
    processes each texture has its own. The bytes are the same every way.

    ``progress`` is called once per finished texture (from worker threads). The first
    failure is raised once the running textures have finished.
    """
    opts = TextureOptions.given(options)
    todo = [
        it if isinstance(it, TextureItem) else TextureItem(Path(it[0]), as_role(it[1]))
        for it in items
    ]
    cache = cache if cache is not None else Cache()
    names = _output_names(todo)
    for it in todo:
        if not os.path.lexists(it.path):
            raise InputError(it.path, "no such file")
        check_regular(it.path)  # a folder, a FIFO, a device: one line before any work
    hashes = [content_hash(it.path) for it in todo]
    _check_clashes(todo, names, hashes)
    first: dict[tuple[object, ...], int] = {}
    for i, it in enumerate(todo):
        first.setdefault(_identity(it, hashes[i]), i)
    unique = sorted(set(first.values()))
    plan = plan_textures({i: (todo[i].path, as_role(todo[i].role).value, opts.format)
                          for i in unique}, processes,
                         resolve_encoder(opts.encoder, opts.preset), jobs,
                         isinstance(gpu_batch, GpuBatcher), default_jobs())
    log.info("%d textures, %d at once on %s", len(unique), min(plan.at_once, len(unique)),
             "worker processes" if plan.in_processes else "threads")
    with shared_submissions(not plan.in_processes and gpu_batch, opts.encoder,
                            opts.preset) as batcher:

        def run_one(i: int) -> TextureResult:
            it = todo[i]
            one = partial(process_texture, it.path, it.role, opts, output_dir=output_dir,
                          cache=cache, use_cache=use_cache, name=names[i], label=it.label,
                          source_hash=hashes[i], alpha_use=it.alpha)
            with naming_memory_errors(it.label or it.path):
                res = plan.run(i, one, here=partial(one, batcher=batcher))
            if progress is not None:
                progress(res)
            return res

        with ThreadPoolExecutor(max_workers=max(1, min(plan.at_once, len(unique) or 1))) as pool:
            futures = {i: pool.submit(run_one, i) for i in plan.order()}
            results = {i: f.result() for i, f in futures.items()}

    out = []
    for i, it in enumerate(todo):
        twin = first[_identity(it, hashes[i])]
        if twin == i:
            out.append(results[i])
            continue
        out.append(_copy_twin(results[twin], it, names[i], output_dir))
        if progress is not None:
            progress(out[-1])
    return out


@contextlib.contextmanager
def shared_submissions(
    gpu_batch: GpuBatcher | bool, encoder: str, preset: str
) -> Iterator[GpuBatcher | None]:
    """The batcher a batch's GPU encoders share: ``gpu_batch`` itself when it is one (left
    open), a new one closed at the end when ``True`` and the textures go to the GPU, else
    None (one submission per texture, and the CPU encoders need none)."""
    if isinstance(gpu_batch, GpuBatcher):
        yield gpu_batch
        return
    if not gpu_batch or resolve_encoder(encoder, preset) != "gpu":
        yield None
        return
    with GpuBatcher() as batcher:
        yield batcher


def _copy_twin(
    twin: TextureResult, item: TextureItem, name: str, output_dir: str | Path | None
) -> TextureResult:
    t0 = time.perf_counter()
    target = twin.output
    if output_dir is not None:
        target = Path(output_dir) / f"{name}.ktx2"
        if target != twin.output:
            atomic_write_bytes(target, twin.output.read_bytes())
    return replace(
        twin, source=item.label or str(item.path), output=target, cache_hit=True,
        seconds=time.perf_counter() - t0,
    )


@contextlib.contextmanager
def collect_items(path: str | Path) -> Iterator[tuple[list[TextureItem], list[str]]]:
    """Items and notes of a folder or a .gltf/.glb; embedded glTF images live in a temporary
    folder until the ``with`` block ends."""
    p = Path(path)
    try:
        is_dir = p.is_dir()
    except OSError as exc:  # e.g. a parent folder we may not search
        raise InputError(p, f"cannot read: {exc.strerror or exc}") from exc
    if is_dir:
        yield folder_items(p)
    elif p.suffix.lower() in (".gltf", ".glb"):
        with tempfile.TemporaryDirectory(prefix="iblkit-gltf-") as scratch:
            yield gltf_items(p, Path(scratch))
    elif not p.exists():
        raise InputError(p, "no such file or folder")
    else:
        raise InputError(p, "expected a folder, a .gltf or a .glb file")


def process_path(
    path: str | Path,
    *,
    jobs: int | None = None,
    progress: Callable[[TextureResult], None] | None = None,
    **options: object,
) -> tuple[list[TextureResult], list[str]]:
    """A folder of images or a .gltf/.glb asset: (results, notes about skipped entries).

    ``options`` are passed to :func:`process_textures` (``options=``, a
    :class:`TextureOptions`; output_dir, cache, use_cache, gpu_batch).
    """
    with collect_items(path) as (items, notes):
        return process_textures(items, jobs, progress, **options), notes  # type: ignore[arg-type]
