"""`bake_environment`: the bake as a plan (lookup, build, write, manifest) and its GPU stages.

Every cache key comes from :class:`iblkit.ibl.recipe.ProductKeys`. These groups hit or miss
independently:

- cubemaps (skybox, irradiance, prefiltered), keyed by the source's key and the cube recipe;
- the BRDF LUT, keyed by its recipe alone;
- the alias table, keyed by the source's key and its recipe;
- the ``sh`` block (a small JSON entry), keyed by the source's key;
- with ``recipe.sheen``, the Charlie cube ("sheen", keyed like the cubemaps, resolved BC6H
  encoder included) and the sheen LUT (keyed by its recipe), each on its own: a bake without
  sheen keeps its keys and bytes;
- with engine targets (``targets=``, :mod:`iblkit.targets`), each target's files, keyed by the
  source's key, the target's name, version and schedule: the default (``khronos``, the
  products above) keeps its keys and bytes.

A bake looks every group up, builds what is missing (on a miss the source is uploaded once and
every GPU stage, every target's specular chain included, is recorded into one command encoder
and submitted together), writes the new entries into the cache, and places them with the
manifest last. The grey fallback runs the same lookup, write and manifest steps. The recipe
and its digests are in :mod:`iblkit.ibl.recipe`, the KTX2 products in :mod:`iblkit.ibl.products`,
the manifest in :mod:`iblkit.ibl.manifest`, the bake folder in :mod:`iblkit.ibl.outputs` and
the GPU's opening and compiles in :mod:`iblkit.ibl.warmup`.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.cache import Cache
from iblkit.errors import IblkitError, InputError, UsageError
from iblkit.formats import VkFormat
from iblkit.ibl import products as prod
from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source
from iblkit.ibl.manifest import Manifest, ProductEntry, Quality, Source, TargetRecord, Timings
from iblkit.ibl.outputs import output_name, place_outputs
from iblkit.ibl.recipe import (
    BC6H_QUALITIES,
    FORMAT_VERSION,
    LARGE_FACE_SIZE,
    BakeRecipe,
    ProductKeys,
    bc6h_encoder_for,
    kernels_needed,
)
from iblkit.ibl.warmup import GpuOpening, Primer, await_compile
from iblkit.io.ktx2 import Ktx2Texture, decode_ktx2
from iblkit.names import safe_stem
from iblkit.targets.profile import (
    FALLBACK_SCHEDULE,
    SpecularSchedule,
    TargetBake,
    check_file_name,
)
from iblkit.timing import StageClock, peak_rss_mib, startup_ms

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext
    from iblkit.ibl.bake_gates import BakeGates

__all__ = ["BC6H_QUALITIES", "FORMAT_VERSION", "BakeRecipe", "EnvironmentBake",
           "bake_environment"]

log = logging.getLogger("iblkit.bake")
#: A source whose skybox face is this many times smaller than the prefiltered base is
#: reported: most of the chain's bytes then hold upsampled texels.
TINY_SOURCE_RATIO = 8

CATEGORY = "ibl"
CUBE_PRODUCTS = ("skybox", "irradiance", "prefiltered")
PRODUCTS = (*CUBE_PRODUCTS, "brdf_lut", "alias_table")

#: Progress callback: (stage, event) with event "start" or "done".
Progress = Callable[[str, str], None]


@dataclass
class EnvironmentBake:
    """The result of a bake: product paths, the manifest, and lazy access to decoded data.

    ``record`` is the typed manifest of a bake made by this process; ``loaded`` the JSON of
    one read from a bake folder (see ``runtime.lighting.bake_from_folder``).
    """

    paths: dict[str, Path]
    manifest_path: Path | None
    fallback: bool
    cache_hits: dict[str, bool] = field(default_factory=dict)
    record: Manifest | None = None
    loaded: dict[str, Any] | None = None
    #: Engine targets' files: target -> relative name -> path (in its sub-folder, or the
    #: cache entry without ``output_dir``).
    target_paths: dict[str, dict[str, Path]] = field(default_factory=dict)

    @property
    def manifest(self) -> dict[str, Any]:
        """The manifest's JSON object, as ``manifest.json`` holds it."""
        return self.record.to_dict() if self.record is not None else dict(self.loaded or {})

    @property
    def prefiltered_mip_count(self) -> int:
        return self.texture("prefiltered").level_count

    def texture(self, product: str) -> Ktx2Texture:
        """The product's KTX2 contents (read on first use)."""
        return self._textures[product]

    @cached_property
    def _textures(self) -> _LazyTextures:
        return _LazyTextures(self.paths)

    def pixels(self, product: str, level: int = 0) -> np.ndarray:
        """Decoded float32 data of one level: (faces, h, w, channels)."""
        from iblkit.ibl.decode import decode_level

        return decode_level(self.texture(product), level)

    def alias_table(self) -> Any:
        from iblkit.ibl.alias import AliasTable

        if "alias_table" not in self.paths:
            raise InputError("alias table", "this bake has none (fallback products)")
        return AliasTable.load(self.paths["alias_table"])


class _LazyTextures(dict):
    def __init__(self, paths: dict[str, Path]) -> None:
        super().__init__()
        self._paths = paths

    def __missing__(self, product: str) -> Ktx2Texture:
        if product not in self._paths or product == "alias_table":
            raise KeyError(product)
        tex = decode_ktx2(self._paths[product].read_bytes(), str(self._paths[product]))
        self[product] = tex
        return tex


def bake_environment(
    path: str | Path | None,
    *,
    output_dir: str | Path | None = None,
    recipe: BakeRecipe | None = None,
    use_cache: bool = True,
    fallback: bool = False,
    cache: Cache | None = None,
    progress: Progress | None = None,
    adapter: str | None = None,
    source: SourceOptions | None = None,
    targets: str | Sequence[str] | None = None,
    name: str | None = None,
    gates: BakeGates | None = None,
) -> EnvironmentBake:
    """Bake the IBL products of an equirect HDR (.hdr or .exr) or a cube input.

    Products go to the cache; with ``output_dir`` they are also written there with a
    ``manifest.json``. With ``fallback=True`` an HDR that cannot be loaded gives 1×1 grey
    cubemaps (and a warning and ``manifest.fallback``) instead of an error. ``source``
    picks the input's layout (equirect, six faces, cross, KTX2 cube), the NaN/Inf policy and
    a rotation about +Y (``iblkit.ibl.bake_source``). ``targets`` names engine targets
    (``iblkit.targets``: a comma list or names, e.g. ``["khronos", "bevy"]``): each target's
    files then go to ``output_dir/<target>/`` (``khronos`` holds the products), still with
    one ``manifest.json`` in ``output_dir``; without it the products go to ``output_dir``.
    ``name`` is the stem of the targets' file names (default: the input's file stem).
    ``gates`` (:class:`iblkit.ibl.bake_gates.BakeGates`, shared by a batch's bakes on their
    threads) bound the maps held in memory.
    """
    notify = progress or (lambda stage, event: None)
    clock = StageClock(notify)
    with clock.active():  # pipeline waits and the upload report to it from below
        with clock.stage("setup"):
            recipe = recipe or BakeRecipe()
            recipe.validate()
            chosen = TargetChoice.of(targets, recipe)
        plan = _Plan(recipe=recipe, cache=cache or Cache(), use_cache=use_cache,
                     targets=chosen, notify=notify, clock=clock, adapter=adapter,
                     opts=source or SourceOptions(), output_dir=output_dir, name=name,
                     gates=gates)
        return plan.run(path, fallback)


@dataclass(frozen=True)
class TargetChoice:
    """The targets of one bake: whether they get sub-folders, whether the bake's own products
    (``khronos``) are among them, and the engine targets beside."""

    folders: bool
    products: bool
    engines: tuple[Any, ...] = ()

    @classmethod
    def of(cls, targets: str | Sequence[str] | None, recipe: BakeRecipe) -> TargetChoice:
        if targets is None:
            return cls(folders=False, products=True)
        from iblkit.targets import DEFAULT_TARGET, get_target, parse_targets

        names = parse_targets(targets)
        if recipe.sheen and DEFAULT_TARGET not in names:
            raise UsageError("--sheen", f"the sheen products belong to the {DEFAULT_TARGET} "
                             "target; add it to the targets")
        engines = tuple(get_target(n) for n in names if n != DEFAULT_TARGET)
        return cls(folders=True, products=DEFAULT_TARGET in names, engines=engines)

    @property
    def products_folder(self) -> str | None:
        from iblkit.targets import DEFAULT_TARGET

        return DEFAULT_TARGET if self.folders else None


@dataclass
class _Found:
    """What the bake holds so far: product files (cache entries), their textures (the manifest
    reads no file back), which groups were cache hits, and each engine target's files."""

    files: dict[str, Path] = field(default_factory=dict)
    textures: dict[str, Ktx2Texture] = field(default_factory=dict)
    hits: dict[str, bool] = field(default_factory=dict)
    targets: dict[str, TargetFiles] = field(default_factory=dict)
    sh: dict[str, Any] | None = None


@dataclass(frozen=True)
class _Needs:
    """What the lookup left to build: the product groups and the engine targets missed."""

    main: bool  # skybox, irradiance, prefiltered
    sheen: bool
    brdf_lut: bool
    sheen_lut: bool
    alias_table: bool
    sh: bool
    targets: list[Any]
    compress: bool

    @classmethod
    def of(cls, found: _Found, targets: TargetChoice, recipe: BakeRecipe) -> _Needs:
        hits, products = found.hits, targets.products
        return cls(main=products and not hits["cubemaps"],
                   sheen=recipe.sheen and products and not hits["sheen"],
                   brdf_lut=products and not hits["brdf_lut"],
                   sheen_lut=recipe.sheen and products and not hits["sheen_lut"],
                   alias_table=products and not hits["alias_table"], sh=found.sh is None,
                   targets=[t for t in targets.engines if t.name not in found.targets],
                   compress=recipe.compress)

    @property
    def cubes(self) -> bool:
        """A GPU submission: the products' cubes, the sheen cube or a target's chain."""
        return self.main or self.sheen or bool(self.targets)

    @property
    def bc6h(self) -> bool:
        return self.compress and (self.main or self.sheen)

    @property
    def source(self) -> bool:
        """Whether the source's pixels must be loaded."""
        return self.cubes or self.alias_table or self.sh


@dataclass
class _Plan:
    """One bake: lookup → build → write → manifest, shared by the GPU bake and the fallback."""

    recipe: BakeRecipe
    cache: Cache
    use_cache: bool
    targets: TargetChoice
    notify: Progress
    clock: StageClock
    adapter: str | None
    opts: SourceOptions
    output_dir: str | Path | None
    name: str | None = None  # the targets' file-name stem (None: the input's stem)
    gates: BakeGates | None = None  # a batch's memory bound (None: a bake on its own)
    keys: ProductKeys | None = None
    kind: str | None = None  # the resolved BC6H encoder, once known
    background: dict[str, float] = field(default_factory=dict)
    gpu_ms: dict[str, float] = field(default_factory=dict)

    def timed(self, stage: str, announce: bool = True) -> Any:
        return self.clock.stage(stage, announce=announce)

    # -- the GPU bake ------------------------------------------------------------------------

    def run(self, path: str | Path | None, fallback: bool) -> EnvironmentBake:
        from iblkit.gpu import get_context

        recipe = self.recipe
        src = Path(path) if path is not None else None
        try:
            with self.timed("hash"):
                if src is None:
                    raise InputError("environment", "no path given")
                probe = probe_source(src, self.opts)
                warnings = _source_warnings(src, probe.width, probe.height, probe.layout)
        except InputError as exc:
            if not fallback:
                raise
            with self.timed("open_gpu", announce=False):
                ctx = get_context(self.adapter)
            return self.fallback(ctx, exc)

        # the input's header is usable: a worker thread opens the GPU now, beside the cache
        # lookup and the HDR's load (its decode mostly frees the GIL), and then compiles the
        # kernels the lookup finds missing
        with self.timed("warm", announce=False):
            opening = GpuOpening(get_context, self.adapter, self.background)

        def gpu() -> GpuContext:
            with self.timed("open_gpu", announce=False):  # what is left of the opening
                return opening.result()

        choice = recipe.bc6h_encoder if recipe.compress else "gpu"

        def encoder_kind() -> str:  # "auto" needs the adapter: waits for the opening
            if self.kind is None:
                self.kind = (bc6h_encoder_for(choice, gpu().info.adapter_type)
                             if choice == "auto" else choice)
            return self.kind

        self.kind = None if choice == "auto" else choice
        stem = safe_stem(self.name or src.stem)
        try:
            with self.timed("cache_lookup", announce=False):
                from iblkit.ibl.recipe import face_size_for  # cubemap would wait for wgpu

                face = recipe.face_size or face_size_for(probe.width)
                _warn_tiny_source(src, probe.width, probe.height, face, recipe)
                if face > LARGE_FACE_SIZE:  # WebGPU promises 8192, a driver may offer less
                    _check_face_fits(opening.result(), face)
                self.keys = ProductKeys(recipe, probe.key, face)
                found = self.lookup(encoder_kind, stem)
                quality = Quality()
                source = Source(path=str(src), hash=probe.hash, width=probe.width,
                                height=probe.height, layout=probe.layout,
                                rotate=self.opts.rotate, nonfinite=self.opts.nonfinite)
        except BaseException:
            opening.compile([])  # nothing to compile: let the worker finish
            raise
        need = _Needs.of(found, self.targets, recipe)
        # on a CPU driver the worker also compiles the BC6H encoder by a first dispatch
        def gpu_encodes(ctx: GpuContext) -> bool:
            return bc6h_encoder_for(choice, ctx.info.adapter_type) == "gpu"

        primer = Primer(wanted=gpu_encodes) if need.bc6h else None
        with self.timed("warm", announce=False):
            opening.compile(lambda ctx: kernels_needed(
                recipe, cubes=need.cubes, lut=need.brdf_lut, sheen_lut=need.sheen_lut,
                bc6h=need.bc6h, encoder="gpu" if gpu_encodes(ctx) else "cpu"), primer,
                then=(lambda: _warm_taps(recipe, face)) if need.main else None)
        if need.source:
            with contextlib.ExitStack() as held:
                if self.gates is not None:  # room for this map among the batch's
                    with self.timed("batch_wait", announce=False):
                        held.enter_context(self.gates.hold(probe.width * probe.height))
                try:
                    with self.timed("load"):
                        # an EXR stays half (uploaded as half; alias reads it)
                        img = load_source(src, probe, self.opts)
                except InputError as exc:
                    if not fallback:
                        raise
                    held.close()
                    return self.fallback(gpu(), exc)
                # the alias table and SH need only the pixels: they start now, beside the
                # GPU's opening, the upload, the recording and the GPU work
                with _HostJobs(self, img.pixels, src, found, need) as host:
                    ctx = gpu()
                    host.start_luts(ctx)  # before the cubes: the queue runs the LUT first
                    quality.negatives_clamped = img.negatives_clamped
                    if self.opts.nonfinite == "repair":
                        quality.nonfinite_repaired = img.nonfinite_repaired
                    source.format = img.source_format
                    self.build_from_source(ctx, img.pixels, src, found, quality, primer, stem,
                                           need, encoder_kind, host)
                with self.timed("free", announce=False):
                    del img
        ctx = gpu()
        if self.targets.products:
            self.build_luts(ctx, found)  # what a worker did not build (no source needed)
        with self.timed("manifest", announce=False):
            manifest = self.manifest(ctx, face, source, found, quality, fallback=False)
            if recipe.compress and self.targets.products:
                manifest.bc6h_encoder = encoder_kind()
            _extra_timings(manifest.timings, ctx, self.clock, self.background)
            manifest.sh, manifest.warnings = found.sh, warnings
            if face > LARGE_FACE_SIZE:
                manifest.resources = {"peak_rss_mib": round(peak_rss_mib(), 1),
                                      "total_wall_ms": round(manifest.timings.total_wall, 3)}
        return self.finish(found, manifest, fallback=False)

    # -- lookup ------------------------------------------------------------------------------

    def lookup(self, encoder_kind: Callable[[], str], stem: str) -> _Found:
        """Every group's cache entries (a broken one counts as a miss and is rebuilt)."""
        found = _Found()
        keys, recipe, cache = self.keys, self.recipe, self.cache
        assert keys is not None
        if self.use_cache:
            from iblkit.ibl.bake_sh import cached_sh

            found.sh = cached_sh(cache, keys.sh)
            for target in self.targets.engines:
                cached = _cached_target(cache, self.target_key(target, stem))
                if cached is not None:
                    found.targets[target.name] = TargetFiles(
                        target, cached, cache_hit=True, schedule=_schedule_of(target, recipe))
        if not self.targets.products:  # only the engine targets' files are wanted
            return found
        hits = found.hits
        hits.update({"cubemaps": False, "brdf_lut": False, "alias_table": False,
                     **dict.fromkeys(("sheen", "sheen_lut") if recipe.sheen else (), False)})
        self.lookup_luts(found)
        if not self.use_cache:
            return found
        # with "auto" both encoders' entries may exist; only a hit needs the adapter now, a
        # miss resolves it when the GPU is needed anyway
        kinds = [self.kind] if self.kind else ["gpu", "cpu"]
        if any(cache.get(CATEGORY, keys.cube(CUBE_PRODUCTS[0], k), ".ktx2") for k in kinds):
            hit = _cached_cubes(cache, keys, encoder_kind())
            if hit is not None:
                found.files.update(hit[0])
                found.textures.update(hit[1])
                hits["cubemaps"] = True
        table = cache.get(CATEGORY, keys.alias_table, ".bin")
        if table and prod.valid_alias(table):
            found.files["alias_table"], hits["alias_table"] = table, True
        if recipe.sheen:
            # like the cubemaps: the adapter is asked for only when an entry exists
            if self.kind is None and any(cache.get(CATEGORY, keys.sheen(k), ".ktx2")
                                         for k in ("gpu", "cpu")):
                encoder_kind()
            if self.kind is not None:
                self._lookup_texture(found, "sheen", keys.sheen(self.kind))
        return found

    def lookup_luts(self, found: _Found) -> None:
        """The BRDF LUT (and the sheen LUT): they do not depend on the source."""
        assert self.keys is not None
        for name in ("brdf_lut", *(("sheen_lut",) if self.recipe.sheen else ())):
            found.hits[name] = False
            if self.use_cache:
                self._lookup_texture(found, name, self.keys.lut(name))

    def _lookup_texture(self, found: _Found, name: str, key: str) -> None:
        entry = self.cache.get(CATEGORY, key, ".ktx2")
        tex = prod.read_cached_ktx2(entry)
        if entry and tex is not None:
            found.files[name], found.textures[name], found.hits[name] = entry, tex, True

    def target_key(self, target: Any, stem: str) -> str:
        assert self.keys is not None
        sched = _schedule_of(target, self.recipe) if self.keys.source_key else FALLBACK_SCHEDULE
        return self.keys.target(target.name, target.version, sched, stem)

    # -- build and write ---------------------------------------------------------------------

    def build_from_source(self, ctx: GpuContext, rgb: np.ndarray, src: Path, found: _Found,
                          quality: Quality, primer: Primer | None, stem: str, need: _Needs,
                          encoder_kind: Callable[[], str], host: _HostJobs) -> None:
        """The missing groups that need the source's pixels: the GPU cubes (products and the
        targets' chains, one submission); ``host`` builds the alias table, SH and LUTs
        beside them on workers."""
        keys = self.keys
        assert keys is not None
        main, sheen, missing = need.main, need.sheen, need.targets
        floats = None
        if need.cubes:
            kind = encoder_kind() if (main or sheen) else "gpu"
            schedules = _distinct_schedules(missing, self.recipe)
            built, ms, floats = _bake_cubes(ctx, rgb, keys.face_size, self.recipe,
                                            self.timed, quality, primer, encoder=kind,
                                            main=main, sheen=sheen, schedules=schedules)
            self.gpu_ms.update(ms)
            with self.timed("write"):
                for name, tex in built.items():
                    key = keys.sheen(kind) if name == "sheen" else keys.cube(name, kind)
                    self.write_texture(found, name, tex, key)
        host.collect()
        if floats is not None and missing:
            assert found.sh is not None
            sh = np.asarray(found.sh["radiance"], np.float64)
            for target in missing:
                sched = _schedule_of(target, self.recipe)
                bake = TargetBake(name=stem, skybox=floats.skybox, specular=floats.chains[sched],
                                  schedule=sched, irradiance=floats.irradiance, sh_radiance=sh,
                                  zstd=self.recipe.zstd)
                self.write_target(found, target, bake, stem)

    def write_texture(self, found: _Found, name: str, tex: Ktx2Texture, key: str) -> None:
        data, found.textures[name] = prod.encode(tex, self.recipe)
        found.files[name] = self.cache.put(CATEGORY, key, ".ktx2", data)

    def write_target(self, found: _Found, target: Any, bake: TargetBake, stem: str) -> None:
        """A target's files (its own conversion, no GPU), into the cache under its key."""
        with self.timed(f"target_{target.name}"):
            files = target.files(bake)
        with self.timed("write"):
            paths = _put_target(self.cache, self.target_key(target, stem), target.name, files)
        found.targets[target.name] = TargetFiles(target, paths, cache_hit=False,
                                                 schedule=bake.schedule)

    def lut_names(self) -> tuple[str, ...]:
        return ("brdf_lut", *(("sheen_lut",) if self.recipe.sheen else ()))

    def build_luts(self, ctx: GpuContext, found: _Found,
                   background: dict[str, float] | None = None) -> _Found:
        """The BRDF LUT and (with sheen) the sheen LUT, when the lookup missed them and no
        worker built them. With ``background`` (on a worker) the time goes there, not to
        this bake's stages."""
        assert self.keys is not None
        builders = {"brdf_lut": _bake_lut, "sheen_lut": _bake_sheen_lut}
        timed = self.timed if background is None else _timed_into(background)
        for name in self.lut_names():
            if found.hits.get(name) or name in found.files:
                continue
            tex, ms = builders[name](ctx, self.recipe, timed)
            self.gpu_ms.update(ms)
            with timed("write"):
                self.write_texture(found, name, tex, self.keys.lut(name))
        return found

    # -- the fallback ------------------------------------------------------------------------

    def fallback(self, ctx: GpuContext, error: InputError) -> EnvironmentBake:
        """1×1 grey cubemaps (skybox, irradiance, one-mip prefiltered, and sheen with
        ``recipe.sheen``), the usual LUTs, and each engine target's files of that grey."""
        log.warning("FALLBACK: %s; using 1x1 grey (%.1f) environment products", error,
                    prod.FALLBACK_GREY)
        recipe = self.recipe
        self.keys = ProductKeys(recipe, None, 1)
        found = _Found()
        if self.targets.products:
            for name, tex in prod.fallback_cubes(sheen=recipe.sheen).items():
                data, found.textures[name] = recipe.encode(tex), prod.as_stored(tex, recipe)
                key = self.keys.sheen("gpu") if name == "sheen" else self.keys.cube(name, "gpu")
                found.files[name] = self.cache.put(CATEGORY, key, ".ktx2", data)
            found.hits.update(cubemaps=False, brdf_lut=False, alias_table=False)
            # The LUTs do not depend on the environment: the fallback still ships real ones.
            self.lookup_luts(found)
            self.build_luts(ctx, found)
        stem = safe_stem(self.name or Path(str(error.what)).stem, "environment")
        grey = prod.fallback_target_bake(stem, recipe.zstd)
        for target in self.targets.engines:
            self.write_target(found, target, grey, stem)
        manifest = self.manifest(ctx, 1, Source(path=str(error.what), error=str(error)),
                                 found, Quality(), fallback=True)
        return self.finish(found, manifest, fallback=True)

    # -- manifest and the bake folder --------------------------------------------------------

    def manifest(self, ctx: GpuContext, face: int, source: Source, found: _Found,
                 quality: Quality, *, fallback: bool) -> Manifest:
        recipe, order = self.recipe, [*PRODUCTS, "sheen", "sheen_lut"]
        if recipe.sheen:  # imported only when needed: the module costs a bake without sheen
            from iblkit.ibl.sheen import manifest_block

        files = {name: found.files[name] for name in order if name in found.files}
        found.files = files
        return Manifest(
            fallback=fallback, source=source, recipe=recipe, face_size=face, adapter=ctx.info,
            cache_hits=dict(found.hits),
            sheen=manifest_block(recipe.lut_size) if recipe.sheen and self.targets.products
            else None,
            products={name: ProductEntry.of(p, found.textures.get(name))
                      for name, p in files.items()},
            timings=Timings(gpu=dict(self.gpu_ms), wall=dict(self.clock.ms),
                            total_wall=(time.perf_counter() - self.clock.start) * 1e3),
            quality=quality,
            targets=self.target_records(found))

    def target_records(self, found: _Found) -> dict[str, TargetRecord] | None:
        """``manifest.targets``: khronos (the products) and each engine target, in order."""
        if not self.targets.folders:
            return None
        from iblkit.targets import DEFAULT_TARGET

        out = {}
        if self.targets.products:
            sched = (FALLBACK_SCHEDULE if self.keys is None or self.keys.source_key is None
                     else SpecularSchedule.linear(self.recipe.prefilter_size,
                                                  self.recipe.prefilter_mips))
            out[DEFAULT_TARGET] = TargetRecord(
                version="products", folder=DEFAULT_TARGET,
                cache_hit=all(found.hits.values()), specular={
                    "face_size": sched.face_size, "levels": sched.levels,
                    "roughness": list(sched.roughness)},
                files={output_name(p): {} for p in found.files})
        for t in self.targets.engines:
            out[t.name] = TargetRecord.of(found.targets[t.name])
        return out

    def finish(self, found: _Found, manifest: Manifest, *, fallback: bool) -> EnvironmentBake:
        folder = self.targets.products_folder
        if folder is not None and manifest.products:
            for entry in manifest.products.values():
                entry.folder = folder
        placed = place_outputs(found.files, manifest, self.output_dir,
                               targets={n: t.paths for n, t in found.targets.items()},
                               products_folder=folder)
        return EnvironmentBake(paths=placed.products, record=manifest,
                               manifest_path=placed.manifest, fallback=fallback,
                               cache_hits=found.hits, target_paths=placed.targets)


#: Cores from which the alias table, SH and the LUTs each get a worker of their own; below,
#: one worker does them in turn (on 2 cores three jobs beside the upload, whose fill threads
#: are on the path to the GPU, slowed a 12-map batch by 2-14 %).
HOST_JOB_CORES = 4


def host_job_workers() -> int:
    from iblkit import chunked

    return 3 if chunked.threads >= HOST_JOB_CORES else 1


class _HostJobs:
    """The bake's host work that needs no GPU result, on workers from the moment its inputs
    exist: the alias table and SH from the loaded pixels (numpy, mostly outside the GIL; each
    also splits its passes over the shared host pool), and the LUTs once the context is open
    (with a worker of their own, submitted before the cubes, so their read-back waits for
    them alone). Each writes its cache entry on its worker; the time goes to ``background``,
    the wait for them to the ``alias_wait`` and ``lut_wait`` stages."""

    def __init__(self, plan: _Plan, rgb: np.ndarray, src: Path, found: _Found,
                 need: _Needs) -> None:
        self.plan, self.found = plan, found
        keys, cache = plan.keys, plan.cache
        assert keys is not None
        self.pool = ThreadPoolExecutor(max_workers=host_job_workers(),
                                       thread_name_prefix="iblkit-bake-host")
        self.alias = self.sh = self.luts = None
        if need.alias_table:
            self.alias = self.pool.submit(_build_alias, rgb, src, cache, keys.alias_table,
                                          plan.notify, plan.background)
        if found.sh is None:
            from iblkit.ibl.bake_sh import build_sh

            self.sh = self.pool.submit(build_sh, rgb, cache, keys.sh, plan.background)

    def start_luts(self, ctx: GpuContext) -> None:
        plan, found = self.plan, self.found
        if not plan.targets.products or all(found.hits.get(n) for n in plan.lut_names()):
            return
        self.luts = self.pool.submit(plan.build_luts, ctx, _Found(hits=dict(found.hits)),
                                     plan.background)

    def collect(self) -> None:
        """Wait for the jobs and take their results into the bake's ``found``."""
        found, timed = self.found, self.plan.timed
        if self.alias is not None:
            with timed("alias_wait", announce=False):
                found.files["alias_table"] = self.alias.result()
            self.alias = None
        if self.sh is not None:
            with timed("alias_wait", announce=False):
                found.sh = self.sh.result()
            self.sh = None
        if self.luts is not None:
            with timed("lut_wait", announce=False):
                built: _Found = self.luts.result()
            self.luts = None
            for name in self.plan.lut_names():
                if name in built.files:
                    found.files[name], found.textures[name] = built.files[name], \
                        built.textures[name]

    def __enter__(self) -> _HostJobs:
        return self

    def __exit__(self, *exc: object) -> None:
        # on an error, the workers finish (their cache entries are whole) before it goes on
        self.pool.shutdown(wait=True, cancel_futures=True)


def _warn_tiny_source(src: Path, width: int, height: int, face: int, recipe: BakeRecipe
                      ) -> None:
    if face * TINY_SOURCE_RATIO < recipe.prefilter_size:
        # not an error (a constant sky is a valid environment), but never silent
        log.warning("%s: a %d×%d source gives %d² skybox faces; the %d² prefiltered chain is "
                    "mostly upsampled from them (a smaller --prefilter-size, e.g. %d, loses "
                    "nothing)", src, width, height, face, recipe.prefilter_size,
                    max(1, min(face * TINY_SOURCE_RATIO, recipe.prefilter_size)))


def _schedule_of(target: Any, recipe: BakeRecipe) -> SpecularSchedule:
    sched = target.schedule(recipe)
    sched.validate()
    return sched


def _distinct_schedules(targets: list[Any], recipe: BakeRecipe
                        ) -> dict[SpecularSchedule, str]:
    """Each distinct schedule once (targets with the same one share a chain), with the pass
    label of its first target."""
    out: dict[SpecularSchedule, str] = {}
    for t in targets:
        out.setdefault(_schedule_of(t, recipe), f"prefilter_{t.name}")
    return out


def _cached_cubes(cache: Cache, keys: ProductKeys, kind: str
                  ) -> tuple[dict[str, Path], dict[str, Ktx2Texture]] | None:
    """The cube products of encoder ``kind`` if all exist and parse (a broken one is rebuilt)."""
    found = {p: cache.get(CATEGORY, keys.cube(p, kind), ".ktx2") for p in CUBE_PRODUCTS}
    if not all(found.values()):
        return None
    cached: dict[str, Ktx2Texture] = {}
    for p in CUBE_PRODUCTS:  # stops at the first broken entry
        tex = prod.read_cached_ktx2(found[p])
        if tex is None:
            return None
        cached[p] = tex
    return found, cached  # type: ignore[return-value]


def _check_face_fits(ctx: GpuContext, face: int) -> None:
    most = ctx.limits.get("max-texture-dimension-2d", 8192)
    if face > most:
        raise UsageError(f"--face-size {face}",
                         f"adapter {ctx.info.name} allows 2D textures up to {most} texels")


def _source_warnings(src: Path, width: int, height: int, layout: str = "equirect"
                     ) -> list[str]:
    from iblkit.ibl.source_checks import source_warnings

    found = source_warnings(src, width, height) if layout == "equirect" else []
    for w in found:  # a cube input is resampled to 2:1 by iblkit itself
        log.warning("%s", w)
    return found


def _timed_into(background: dict[str, float]) -> Callable[..., Any]:
    """A ``timed`` for the LUT worker: each stage's time added to ``background`` (its
    ``write`` as ``lut_write``)."""

    @contextlib.contextmanager
    def timed(stage: str, announce: bool = True) -> Any:
        name = "lut_write" if stage == "write" else stage
        t0 = time.perf_counter()
        try:
            yield
        finally:
            background[name] = background.get(name, 0.0) + (time.perf_counter() - t0) * 1e3

    return timed


def _extra_timings(t: Timings, ctx: GpuContext, clock: StageClock,
                   background: dict[str, float]) -> None:
    """Start-up, device opening and the work of other threads, beside the wall stages."""
    fresh = getattr(ctx, "created_at", 0.0) >= clock.start or getattr(ctx, "opened_early", False)
    ctx.opened_early = False  # reported once: by the first bake after the early opening
    done_at = getattr(ctx, "compiled_at", {})
    compiles = {k: round(v, 3) for k, v in getattr(ctx, "compile_ms", {}).items()
                if done_at.get(k, 0.0) >= clock.start}  # this bake's compiles only
    t.startup = startup_ms(clock.start)
    t.open_gpu = {k: round(v, 3) for k, v in ctx.open_ms.items()} if fresh else {}
    t.background = {**{k: round(v, 3) for k, v in background.items()}, "compile": compiles}


def _build_alias(rgb: np.ndarray, src: Path, cache: Cache, key: str, notify: Progress,
                 background: dict[str, float]) -> Path:
    """Runs on a worker thread: its time goes to ``background``, not the bake's stages."""
    from iblkit.ibl.alias import AliasTable

    notify("alias_table", "start")
    t0 = time.perf_counter()
    table_bytes = AliasTable.from_equirect(rgb, str(src)).to_bytes()
    path = cache.put(CATEGORY, key, ".bin", table_bytes)
    background["alias_table"] = (time.perf_counter() - t0) * 1e3
    notify("alias_table", "done")
    return path


@dataclass(eq=False)
class _Floats:
    """Float read-backs for the engine targets: the source cube's base level, the irradiance
    (E/π) and each distinct schedule's specular chain, RGB only."""

    skybox: np.ndarray
    irradiance: np.ndarray
    chains: dict[SpecularSchedule, list[np.ndarray]]


def _warm_taps(recipe: BakeRecipe, face: int) -> None:
    """The prefilter's taps, computed on the warm-up worker while the HDR loads."""
    from iblkit.gpu.textures import mip_count
    from iblkit.ibl.prefilter import PrefilterConfig, warm_taps

    warm_taps(PrefilterConfig(size=recipe.prefilter_size, mip_count=recipe.prefilter_mips,
                              samples=recipe.samples), face, mip_count(face))


def _bake_cubes(ctx: GpuContext, rgb: np.ndarray, face: int, recipe: BakeRecipe, timed: Any,
                quality: Quality, primer: Primer | None = None, *, encoder: str = "gpu",
                main: bool = True, sheen: bool = False,
                schedules: dict[SpecularSchedule, str] | None = None,
                ) -> tuple[dict[str, Ktx2Texture], dict[str, float], _Floats | None]:
    """Record every cube stage into one encoder, submit once, read back the products.

    ``main``: skybox, irradiance and prefiltered; ``sheen``: the Charlie cube, from the
    same source cube (a bake whose cubemaps were cached builds only that). With
    ``encoder="cpu"`` BC6H is not recorded: the half levels are read back and encoded by
    ispc-texcomp (codecs/bc6h_cpu.py). ``schedules``: the engine targets' specular chains
    (schedule -> pass label), prefiltered from the same source cube in the same submission
    (one equal to the products' chain is that chain) and read back as floats with the skybox
    and the irradiance.
    """
    schedules = schedules or {}
    gpu_bc6h = recipe.compress and encoder == "gpu"
    with timed("record"):
        from iblkit.codecs.bc6h_quality import bc6h_rmsle
        from iblkit.gpu.kernels import PassTimer
        from iblkit.gpu.resources import wait_idle
        from iblkit.gpu.textures import read_level
        from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
        from iblkit.ibl.irradiance import irradiance, pack_irradiance
        from iblkit.ibl.prefilter import PrefilterConfig, prefilter
        from iblkit.ibl.sheen import sheen_prefilter

        timer = PassTimer(ctx)
        command_encoder = ctx.device.create_command_encoder(label="bake")
        cube = equirect_to_cube(ctx, rgb, face, command_encoder=command_encoder, timer=timer)
        generate_cube_mips(ctx, cube.texture, command_encoder=command_encoder, timer=timer)
        config = PrefilterConfig(size=recipe.prefilter_size, mip_count=recipe.prefilter_mips,
                                 samples=recipe.samples)
        cubes: dict[str, Any] = {}  # the prefiltered chains to read back (and encode)
        if main or schedules:
            irr = irradiance(ctx, cube.texture, size=recipe.irradiance_size,
                             command_encoder=command_encoder, timer=timer)
        if main:
            cubes["prefiltered"] = prefilter(ctx, cube.texture, config,
                                             command_encoder=command_encoder, timer=timer)
        if sheen:
            cubes["sheen"] = sheen_prefilter(ctx, cube.texture,
                                             replace(config, samples=recipe.sheen_samples),
                                             command_encoder=command_encoder, timer=timer)
        products_chain = SpecularSchedule.linear(recipe.prefilter_size, recipe.prefilter_mips)
        chains: dict[SpecularSchedule, Any] = {}
        for sched, label in schedules.items():
            if main and sched == products_chain:  # the same taps, the same texels
                chains[sched] = cubes["prefiltered"]
                continue
            chains[sched] = prefilter(
                ctx, cube.texture, replace(config, size=sched.face_size, mip_count=sched.levels,
                                           roughness=sched.roughness),
                command_encoder=command_encoder, timer=timer, label=label)
        encoded: dict[str, Any] = {}
        if gpu_bc6h:
            from iblkit.codecs.bc6h import encode_bc6h

            if main:
                encoded["skybox"] = encode_bc6h(ctx, cube.texture, quality=recipe.bc6h_quality,
                                                mips=[0], command_encoder=command_encoder,
                                                timer=timer)
            for name, chain in cubes.items():
                encoded[name] = encode_bc6h(ctx, chain, quality=recipe.bc6h_quality,
                                            command_encoder=command_encoder, timer=timer)
        timer.resolve(command_encoder)
    await_compile(primer, timed)
    with timed("gpu"):
        ctx.queue.submit([command_encoder.finish()])
        wait_idle(ctx)
    products: dict[str, Ktx2Texture] = {}
    with timed("readback"):
        quality.clamped_texels = cube.clamped_texels
        if main or schedules:
            irr_level = read_level(ctx, irr, 0)
        if main:
            products["irradiance"] = prod.cube_texture(VkFormat.B10G11R11_UFLOAT_PACK32,
                                                       recipe.irradiance_size,
                                                       [pack_irradiance(irr_level)])
            quality.irradiance_mean = float(np.asarray(irr_level, np.float32)[..., :3].mean())
        floats = None
        if schedules:
            floats = _Floats(
                skybox=read_level(ctx, cube.texture, 0)[..., :3].copy(),
                irradiance=np.asarray(irr_level[..., :3], np.float32),
                chains={s: [read_level(ctx, tex, m)[..., :3].astype(np.float32)
                            for m in range(s.levels)] for s, tex in chains.items()})
        if main or cubes:
            _read_products(ctx, cube, cubes, encoded, recipe, timed, quality, products,
                           main=main, face=face, bc6h_rmsle=bc6h_rmsle)
    return products, timer.results(), floats


def _read_products(ctx: GpuContext, cube: Any, cubes: dict[str, Any], encoded: dict[str, Any],
                   recipe: BakeRecipe, timed: Any, quality: Quality,
                   products: dict[str, Ktx2Texture], *, main: bool, face: int,
                   bc6h_rmsle: Callable[..., float]) -> None:
    """The skybox and prefiltered chains as KTX2 textures: BC6H (GPU or CPU) or RGBA16F."""
    mips = list(range(recipe.prefilter_mips))
    if recipe.compress:
        vk = VkFormat.BC6H_UFLOAT_BLOCK
        if encoded:
            if main:
                sky_levels = encoded["skybox"].read_levels(ctx)
            chains = {name: encoded[name].read_levels(ctx) for name in cubes}
        else:
            sky_levels, chains = _encode_cpu(ctx, cube.texture if main else None, cubes,
                                             recipe, timed)
        rmsle = dict(quality.rmsle or {})
        if main:
            rmsle["skybox"] = bc6h_rmsle(ctx, cube.texture, sky_levels, [0])
        for name, levels in chains.items():
            rmsle[name] = bc6h_rmsle(ctx, cubes[name], levels, mips)
        quality.rmsle = rmsle
    else:
        vk = VkFormat.R16G16B16A16_SFLOAT
        if main:
            sky_levels = prod.half_levels(ctx, cube.texture, 1)
        chains = {name: prod.half_levels(ctx, tex, len(mips)) for name, tex in cubes.items()}
    if main:
        products["skybox"] = prod.cube_texture(vk, face, sky_levels)
    for name, levels in chains.items():
        products[name] = prod.cube_texture(vk, recipe.prefilter_size, levels)


def _encode_cpu(ctx: GpuContext, sky: Any | None, chains: dict[str, Any], recipe: BakeRecipe,
                timed: Any) -> tuple[list[bytes], dict[str, list[bytes]]]:
    """BC6H levels from ispc-texcomp of the skybox's base (when ``sky`` is given) and of each
    prefiltered chain (prefiltered, sheen), all in one pool."""
    from iblkit.codecs.bc6h_cpu import encode_levels
    from iblkit.gpu.textures import read_level

    n = recipe.prefilter_mips
    halves = [read_level(ctx, sky, 0)] if sky is not None else []
    for tex in chains.values():
        halves += [read_level(ctx, tex, m) for m in range(n)]
    with timed("bc6h_cpu"):
        levels = encode_levels(halves, recipe.bc6h_quality)
    first = 1 if sky is not None else 0
    out = {name: levels[first + i * n:first + (i + 1) * n] for i, name in enumerate(chains)}
    return levels[:first], out


def _bake_lut(ctx: GpuContext, recipe: BakeRecipe, timed: Any
              ) -> tuple[Ktx2Texture, dict[str, float]]:
    from iblkit.gpu.kernels import PassTimer
    from iblkit.ibl.brdf_lut import brdf_lut_rg16

    timer = PassTimer(ctx)
    with timed("brdf_lut"):
        data = brdf_lut_rg16(ctx, size=recipe.lut_size, geometry=recipe.lut_geometry,
                             multiscatter=recipe.lut_layout == "multiscatter", timer=timer)
    return prod.lut_texture(data, recipe.lut_size), timer.results()


def _bake_sheen_lut(ctx: GpuContext, recipe: BakeRecipe, timed: Any
                    ) -> tuple[Ktx2Texture, dict[str, float]]:
    from iblkit.gpu.kernels import PassTimer
    from iblkit.ibl.sheen import sheen_lut_r16f

    timer = PassTimer(ctx)
    with timed("sheen_lut"):
        data = sheen_lut_r16f(ctx, size=recipe.lut_size, timer=timer)
    return prod.sheen_lut_texture(data, recipe.lut_size), timer.results()


def _cached_target(cache: Cache, key: str) -> dict[str, Path] | None:
    """A target's cached files (name -> entry) if its index and every file it lists are there
    with the recorded hashes; else None (the target is rebuilt)."""
    import json

    from iblkit.cache import content_hash

    raw = cache.read(CATEGORY, key, ".json")
    if raw is None:
        return None
    try:
        listed = json.loads(raw)["files"]
        out = {}
        for i, (name, digest_) in enumerate(listed):
            entry = cache.get(CATEGORY, f"{key}_{i}", ".bin")
            if entry is None or content_hash(entry) != digest_:
                return None
            out[str(name)] = entry
    except (ValueError, KeyError, TypeError):
        log.warning("ignoring unreadable cache entry %s", cache.path(CATEGORY, key, ".json"))
        return None
    return out


@dataclass(eq=False)
class TargetFiles:
    """An engine target's files in the cache (relative name -> entry) and whether they were
    all cache hits."""

    target: Any
    paths: dict[str, Path]
    cache_hit: bool
    schedule: SpecularSchedule


def _put_target(cache: Cache, key: str, target: str, files: dict[str, bytes]
                ) -> dict[str, Path]:
    """Write a target's files into the cache, its index last (a partial write is a miss)."""
    import json

    from iblkit.cache import content_hash

    if not files:
        raise IblkitError(f"target {target}", "made no files")
    out, listed = {}, []
    for i, (name, data) in enumerate(files.items()):
        check_file_name(target, name)
        out[name] = cache.put(CATEGORY, f"{key}_{i}", ".bin", data)
        listed.append([name, content_hash(bytes(data))])
    cache.put(CATEGORY, key, ".json", json.dumps({"files": listed}).encode())
    return out


