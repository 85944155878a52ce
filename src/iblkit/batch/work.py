"""One batch item, the same on every executor: stage the outputs, then move them into place.

A worker writes an item's outputs into a private staging folder and renames them into the
output folder only once the item is complete, so a worker killed mid-item leaves nothing
but its staging folder (removed when the batch ends) and the retry writes the same bytes.

A worker sees the driver's output folder when the batch's marker file is there (a shared
filesystem); otherwise it stages in a local temporary folder and returns the files' bytes,
which the driver places. Inputs are read in place when the worker sees the same content
(same XXH3-128), else fetched from the driver (Ray's object store).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from iblkit.batch.spec import BatchItem
from iblkit.cache import content_hash
from iblkit.codecs.encoder import is_gpu_encoder
from iblkit.errors import IblkitError, InputError
from iblkit.limits import OUT_OF_MEMORY
from iblkit.text import printable
from iblkit.texture.options import TextureOptions

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import GpuBatcher
    from iblkit.ibl.bake_gates import BakeGates
    from iblkit.texture.process import TextureResult

#: Test hook: ``KIND=MARKER,...``; the first item of KIND to reach the hook creates MARKER
#: and SIGKILLs its own worker after staging its outputs (a worker killed mid-item).
KILL_ENV = "IBLKIT_BATCH_KILL_ONCE"
#: Test hook, same form: the first item of KIND creates MARKER once its worker has the input,
#: then waits HOLD_S seconds before processing it, so a test can take its node away mid-item
#: (set only in that node's environment).
HOLD_ENV = "IBLKIT_BATCH_HOLD_ONCE"
HOLD_S = 60.0


@dataclass(frozen=True)
class Task:
    """An item with everything a worker needs, picklable."""

    item: BatchItem
    out_dir: str  # the batch output folder as the driver sees it
    marker: str  # file name in out_dir that proves a worker sees the same folder
    staging: str  # staging folder name inside out_dir
    recipe: Any = None  # BakeRecipe for env items
    texture_options: TextureOptions = field(default_factory=TextureOptions)
    use_cache: bool = True
    source_hash: str | None = None  # None: read the path as it is (local executor)
    targets: tuple[str, ...] | None = None  # engine targets of env items (None: the products)

    def __post_init__(self) -> None:  # a mapping of settings becomes TextureOptions
        object.__setattr__(self, "texture_options", TextureOptions.of(self.texture_options))


def output_rel(item: BatchItem) -> str:
    """Where an item's outputs go, relative to the batch output folder."""
    return f"env/{item.name}" if item.kind == "env" else f"textures/{item.name}.ktx2"


def run_task(task: Task, fetch: Callable[[], bytes] | None = None,
             batcher: GpuBatcher | None = None, gates: BakeGates | None = None
             ) -> dict[str, Any]:
    """Process one item: ``{"record": {...}, "files": {rel: bytes} or None}``.

    ``batcher``: the GPU submissions a texture shares with the executor's other textures
    (not part of the task: it lives in the process that holds the GPU; same bytes);
    ``gates``: the pipeline an env item's bake shares with the executor's other bakes.
    Failures of the item (an :class:`IblkitError`, or a bug) become the record's one-line
    ``error``; only a dying worker escapes, for the executor to retry.
    """
    t0 = time.perf_counter()
    item = task.item
    record: dict[str, Any] = {
        "input": item.label, "kind": item.kind, "role": item.role, "name": item.name,
        "outputs": [], "cache_hit": False, "seconds": 0.0, "encoder": None, "format": None,
        "adapter": None, "error": item.error, "node": socket.gethostname(),
        "input_shipped": False, "chunk": None,  # the Ray executor's GPU chunks set it
        "targets": None,  # env items baked for engine targets: their names
    }
    files = None
    if item.error is None:
        out = Path(task.out_dir)
        shared = (out / task.marker).is_file()
        base = out / task.staging if shared else None
        if base is not None:
            base.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="iblkit-item-", dir=base) as tmp:
            try:
                src = _input(task, fetch, Path(tmp), record)
                if _first(HOLD_ENV, item.kind):
                    time.sleep(HOLD_S)
                staged = _process(task, src, Path(tmp) / "out", record, batcher, gates)
                if _first(KILL_ENV, item.kind):
                    os.kill(os.getpid(), signal.SIGKILL)
                rel = output_rel(item)
                record["outputs"] = _listing(staged, rel)
                if shared:
                    place(staged, out / rel)
                else:
                    files = {r: (staged / r[len(rel) + 1:] if staged.is_dir() else staged)
                             .read_bytes() for r in record["outputs"]}
            except IblkitError as exc:
                record["error"] = printable(exc)
            except MemoryError:
                record["error"] = printable(f"{item.label}: {OUT_OF_MEMORY}")
            except Exception as exc:  # a bug: report it, keep the batch going
                last = traceback.extract_tb(exc.__traceback__)[-1]
                record["error"] = printable(f"internal error: {type(exc).__name__}: {exc} "
                                            f"({Path(last.filename).name}:{last.lineno})")
    if record["error"] is not None:
        record["outputs"] = []
    record["seconds"] = round(time.perf_counter() - t0, 4)
    return {"record": record, "files": files}


def textures_on_gpu(options: TextureOptions) -> bool:
    """Whether textures with these ``texture_options`` encode on this process's GPU (and so
    gain from a shared :class:`GpuBatcher`); a failure to resolve (no device, a preset
    without a GPU form) says no: each item then reports it."""
    from iblkit.texture.encoders import resolve_encoder

    try:
        processor = resolve_encoder(options.encoder, options.preset)
    except IblkitError:
        return False
    return processor == "gpu"


def _input(task: Task, fetch: Callable[[], bytes] | None, tmp: Path,
           record: dict[str, Any]) -> Path:
    p = task.item.path
    if task.source_hash is None:
        return p
    try:
        if p.is_file() and content_hash(p) == task.source_hash:
            return p
    except (OSError, IblkitError):
        pass
    if fetch is None:
        raise InputError(p, "not readable on this worker and not shipped")
    local = tmp / f"input{p.suffix.lower()}"
    local.write_bytes(fetch())
    record["input_shipped"] = True
    return local


def _process(task: Task, src: Path, staged: Path, record: dict[str, Any],
             batcher: GpuBatcher | None = None, gates: BakeGates | None = None) -> Path:
    """Run the item into ``staged``; the staged output (the env folder, the KTX2 file)."""
    item = task.item
    if item.kind == "env":
        from iblkit import bake_environment

        bake = bake_environment(src, output_dir=staged, recipe=task.recipe,
                                use_cache=task.use_cache, targets=task.targets,
                                name=item.name, gates=gates)
        targets = bake.manifest.get("targets", {})
        record["cache_hit"] = (all(bake.cache_hits.values())
                               and all(t["cache_hit"] for t in targets.values()))
        if task.targets is not None:
            record["targets"] = list(targets)
        record["adapter"] = bake.manifest["adapter"]["name"]
        recipe = bake.manifest["recipe"]
        record["encoder"] = (f"BC6H {recipe['bc6h_quality']} ({recipe['bc6h_encoder']})"
                             if recipe["compress"] else "RGBA16F")
        record["format"] = _vk_name(bake.manifest["products"].get("skybox", {}).get("format"))
        return staged
    from iblkit import process_texture

    staged.mkdir()
    res = process_texture(src, item.role or "", task.texture_options, output_dir=staged,
                          name=item.name, label=item.label, use_cache=task.use_cache,
                          batcher=batcher, alpha_use=item.alpha)
    record["cache_hit"] = res.cache_hit
    record["encoder"] = res.encoder  # the one that wrote the file (on a hit: the cached one)
    record["format"] = res.vk_format
    record["adapter"] = _texture_adapter(res, batcher)
    return staged / f"{item.name}.ktx2"


def _vk_name(short: str | None) -> str | None:
    """The Vulkan name of a manifest's short format name (``BC6H_UFLOAT`` →
    ``BC6H_UFLOAT_BLOCK``), as textures report theirs."""
    from iblkit.formats import VkFormat, format_info, is_known_format

    return next((vk.name for vk in VkFormat if is_known_format(vk)
                 and format_info(vk).name == short), None)


def _texture_adapter(res: TextureResult, batcher: GpuBatcher | None) -> str:
    """The adapter a texture's GPU block encoder ran on; ``cpu`` for the CPU encoders and
    for cache hits (nothing was encoded)."""
    if res.cache_hit or not is_gpu_encoder(res.encoder):
        return "cpu"
    if batcher is not None:
        return str(batcher.ctx.info.name)
    from iblkit.gpu import get_context

    return str(get_context().info.name)  # the context the encoder itself took


def _listing(staged: Path, rel: str) -> list[str]:
    if staged.is_dir():  # a bake folder: its products, and each target's sub-folder
        return sorted(f"{rel}/{f.relative_to(staged).as_posix()}" for f in staged.rglob("*")
                      if f.is_file())
    return [rel]


def place(staged: Path, target: Path) -> None:
    """Move a staged file or folder to ``target`` by rename (a previous one is replaced)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if staged.is_dir() and target.is_dir():
        old = staged.with_name(staged.name + ".old")
        os.replace(target, old)
        os.replace(staged, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staged, target)


def _inner(r: str, rel: str) -> Path:
    """The path of output ``r`` inside its item's folder ``rel``: plain names only (a file
    or a target's sub-folder and a file), never leaving the folder."""
    parts = r[len(rel) + 1:].split("/") if r.startswith(rel + "/") else []
    if not 1 <= len(parts) <= 2 or any(p in ("", ".", "..") or "\\" in p for p in parts):
        raise InputError(r, f"not an output of {rel}")
    return Path(*parts)


def place_files(files: dict[str, bytes], out: Path, staging: str, rel: str) -> None:
    """The driver's side of a worker that did not see ``out``: write, then place."""
    base = out / staging
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="iblkit-item-", dir=base))
    try:
        staged = tmp / "out"
        if len(files) == 1 and rel in files:
            staged.write_bytes(files[rel])
        else:
            staged.mkdir()
            for r, data in files.items():
                inner = _inner(r, rel)
                (staged / inner).parent.mkdir(parents=True, exist_ok=True)
                (staged / inner).write_bytes(data)
        place(staged, out / rel)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _first(var: str, kind: str) -> bool:
    """Whether this is the first item of ``kind`` to claim the marker that ``var`` names."""
    for entry in filter(None, os.environ.get(var, "").split(",")):
        want, _, marker = entry.partition("=")
        if want != kind or not marker:
            continue
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return False
        return True
    return False
