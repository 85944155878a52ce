"""`bake_environment`: cache groups, the GPU pipeline, fallback, outputs and the manifest.

Three cache groups hit or miss independently:

- cubemaps (skybox, irradiance, prefiltered), keyed by the HDR's hash and the cube recipe;
- the BRDF LUT, keyed by its recipe alone;
- the alias table, keyed by the HDR's hash and its recipe.

A recipe digest covers everything that changes the bytes (sizes, sample counts, encoder
settings, the format version and the WGSL sources of the kernels), so a changed parameter or
kernel never serves a stale file. On a miss the HDR is uploaded once and every GPU stage is
recorded into one command encoder and submitted together.
"""

from __future__ import annotations

import json
import logging
import platform
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import xxhash

from iblkit._version import __version__
from iblkit.atomic import atomic_place, atomic_write_bytes
from iblkit.cache import Cache, content_hash
from iblkit.errors import InputError, UsageError
from iblkit.formats import VkFormat
from iblkit.gpu.kernels import shader_source
from iblkit.ibl.bake_source import SourceOptions, load_source, probe_source
from iblkit.ibl.manifest import MANIFEST_NAME, invalidate_manifest
from iblkit.io.ktx2 import (
    SUPERCOMPRESSION_ZSTD,
    ZSTD_LEVELS,
    Ktx2Texture,
    decode_ktx2,
    encode_ktx2,
    stored_ratio,
)
from iblkit.timing import StageClock, section, startup_ms
from iblkit.timing import current as current_clock

log = logging.getLogger("iblkit.bake")
#: A source whose skybox face is this many times smaller than the prefiltered base is
#: reported: most of the chain's bytes then hold upsampled texels.
TINY_SOURCE_RATIO = 8

#: Bumped whenever the bytes of any product change for the same inputs and parameters.
FORMAT_VERSION = 1
CATEGORY = "ibl"
FALLBACK_GREY = 0.1
CUBE_PRODUCTS = ("skybox", "irradiance", "prefiltered")
PRODUCTS = (*CUBE_PRODUCTS, "brdf_lut", "alias_table")
BC6H_QUALITIES = ("fast", "default", "best")

_CUBE_SHADERS = ("common", "equirect_to_cube", "cube_downsample", "irradiance_clusters",
                 "irradiance", "prefilter")
_LUT_SHADERS = ("common", "brdf_lut")

#: Progress callback: (stage, event) with event "start" or "done".
Progress = Callable[[str, str], None]


@dataclass(frozen=True)
class BakeRecipe:
    """Everything that decides the bytes of the products."""

    face_size: int | None = None  # None: min(bit_ceil(W // 4), 2048)
    irradiance_size: int = 32
    prefilter_size: int = 512
    prefilter_mips: int = 10
    samples: int = 1024
    lut_size: int = 256
    lut_geometry: str = "smith-schlick"
    compress: bool = True
    bc6h_quality: str = "default"
    zstd: int | None = None  # zstd level 1..22 for every KTX2 product; None: no supercompression

    def validate(self) -> None:
        checks = [
            (self.face_size is None or (1 <= self.face_size <= 2048
                                        and self.face_size & (self.face_size - 1) == 0),
             f"face size {self.face_size} must be a power of two from 1 to 2048"),
            (1 <= self.samples <= 1 << 16, f"samples {self.samples} must be 1..65536"),
            (self.prefilter_size >= 1 and self.prefilter_size & (self.prefilter_size - 1) == 0,
             f"prefilter size {self.prefilter_size} must be a power of two"),
            (1 <= self.prefilter_mips <= self.prefilter_size.bit_length(),
             f"prefilter mips {self.prefilter_mips} must be 1..{self.prefilter_size.bit_length()}"),
            (4 <= self.irradiance_size <= 256, "irradiance size must be 4..256"),
            (4 <= self.lut_size <= 1024, "LUT size must be 4..1024"),
            (self.bc6h_quality in BC6H_QUALITIES,
             f"BC6H quality {self.bc6h_quality!r} must be one of {', '.join(BC6H_QUALITIES)}"),
            (self.zstd is None or (not isinstance(self.zstd, bool) and self.zstd in ZSTD_LEVELS),
             f"zstd level {self.zstd!r} must be an integer from 1 to 22"),
        ]
        for ok, why in checks:
            if not ok:
                raise UsageError("bake recipe", why)

    def cube_fields(self, face_size: int) -> dict[str, Any]:
        d = asdict(self)
        d["face_size"] = face_size
        for k in ("lut_size", "lut_geometry"):
            d.pop(k)
        if self.zstd is None:  # the digests of unsupercompressed bakes stay what they were
            d.pop("zstd")
        d["kernels"] = _sources_digest(_CUBE_SHADERS)
        if self.compress:
            d["encoder"] = _sources_digest(_bc6h_shaders())
        return {"format_version": FORMAT_VERSION, **d}

    def lut_fields(self) -> dict[str, Any]:
        d = {"format_version": FORMAT_VERSION, "size": self.lut_size,
             "geometry": self.lut_geometry, "kernels": _sources_digest(_LUT_SHADERS)}
        return d if self.zstd is None else {**d, "zstd": self.zstd}

    def encode(self, tex: Ktx2Texture) -> bytes:
        """The KTX2 bytes of a product, supercompressed as the recipe says."""
        return encode_ktx2(tex, zstd_level=self.zstd)


def alias_fields() -> dict[str, Any]:
    from iblkit.ibl import alias

    return {"format_version": FORMAT_VERSION, "alias_version": alias.VERSION}


def _bc6h_shaders() -> tuple[str, ...]:
    from iblkit.gpu.kernels import _raw_source

    names = ["bc6h_encode"]
    try:
        _raw_source("bc6h_common")
        names.append("bc6h_common")
    except FileNotFoundError:
        pass
    return tuple(names)


def _sources_digest(names: tuple[str, ...]) -> str:
    h = xxhash.xxh3_64()
    for name in names:
        h.update(shader_source(name).encode())
    return h.hexdigest()


def digest(fields: dict[str, Any]) -> str:
    """Short digest of a recipe: 12 hex characters of XXH3-64 over canonical JSON."""
    return xxhash.xxh3_64(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:12]


@dataclass
class EnvironmentBake:
    """The result of a bake: product paths, the manifest, and lazy access to decoded data."""

    paths: dict[str, Path]
    manifest: dict[str, Any]
    manifest_path: Path | None
    fallback: bool
    cache_hits: dict[str, bool] = field(default_factory=dict)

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
) -> EnvironmentBake:
    """Bake the IBL products of an equirect HDR (.hdr or .exr) or a cube input.

    Products go to the cache; with ``output_dir`` they are also written there with a
    ``manifest.json``. With ``fallback=True`` an HDR that cannot be loaded gives 1×1 grey
    cubemaps (and a warning and ``manifest["fallback"]``) instead of an error. ``source``
    picks the input's layout (equirect, six faces, cross, KTX2 cube), the NaN/Inf policy and
    a rotation about +Y (``iblkit.ibl.bake_source``).
    """
    notify = progress or (lambda stage, event: None)
    clock = StageClock(notify)
    with clock.active():  # pipeline waits and the upload report to it from below
        return _bake(path, output_dir, recipe, use_cache, fallback, cache, notify, adapter, clock,
                     source or SourceOptions())


def _bake(path: str | Path | None, output_dir: str | Path | None, recipe: BakeRecipe | None,
          use_cache: bool, fallback: bool, cache: Cache | None, notify: Progress,
          adapter: str | None, clock: StageClock, opts: SourceOptions) -> EnvironmentBake:
    with clock.stage("setup"):
        from iblkit.gpu import get_context

        recipe = recipe or BakeRecipe()
        recipe.validate()
        cache = cache or Cache()
    t_start, wall = clock.start, clock.ms

    def timed(stage: str, announce: bool = True) -> Any:
        return clock.stage(stage, announce=announce)

    def open_gpu() -> Any:
        with timed("open_gpu", announce=False):
            return get_context(adapter)

    src = Path(path) if path is not None else None
    try:
        with timed("hash"):
            if src is None:
                raise InputError("environment", "no path given")
            probe = probe_source(src, opts)
            src_hash, src_key, width, height = probe.hash, probe.key, probe.width, probe.height
            warnings = _source_warnings(src, width, height, probe.layout)
    except InputError as exc:
        if not fallback:
            raise
        return _bake_fallback(open_gpu(), exc, recipe, cache, output_dir, notify,
                              wall, t_start)

    # the input's header is usable: a worker thread opens the GPU now, beside the cache lookup
    # and the HDR's load (its decode mostly frees the GIL), and then compiles the kernels the
    # lookup finds missing
    background: dict[str, float] = {}
    with timed("warm", announce=False):
        opening = _GpuOpening(get_context, adapter, background)

    def gpu() -> Any:
        with timed("open_gpu", announce=False):  # what is left of the opening, if anything
            return opening.result()

    try:
        with timed("cache_lookup", announce=False):
            from iblkit.ibl.cubemap import face_size_for

            face = recipe.face_size or face_size_for(width)
            if face * TINY_SOURCE_RATIO < recipe.prefilter_size:
                # not an error (a constant sky is a valid environment), but never silent
                log.warning("%s: a %d×%d source gives %d² skybox faces; the %d² prefiltered "
                            "chain is mostly upsampled from them (a smaller --prefilter-size, "
                            "e.g. %d, loses nothing)", src, width, height, face,
                            recipe.prefilter_size,
                            max(1, min(face * TINY_SOURCE_RATIO, recipe.prefilter_size)))
            cube_key = f"{src_key}_{digest(recipe.cube_fields(face))}"
            lut_key = f"brdf_lut_{digest(recipe.lut_fields())}"
            alias_key = f"{src_key}_{digest(alias_fields())}_alias_table"
            from iblkit.ibl.bake_sh import build_sh, cached_sh, sh_key

            sh_k = sh_key(src_key)
            sh_block = cached_sh(cache, sh_k) if use_cache else None

            files: dict[str, Path] = {}
            hits = {"cubemaps": False, "brdf_lut": False, "alias_table": False}
            if use_cache:
                found = {p: cache.get(CATEGORY, f"{cube_key}_{p}", ".ktx2") for p in CUBE_PRODUCTS}
                if all(found.values()) and all(_valid_ktx2(found[p]) for p in CUBE_PRODUCTS):
                    files.update(found)  # type: ignore[arg-type]
                    hits["cubemaps"] = True
                lut = cache.get(CATEGORY, lut_key, ".ktx2")
                if lut and _valid_ktx2(lut):
                    files["brdf_lut"], hits["brdf_lut"] = lut, True
                table = cache.get(CATEGORY, alias_key, ".bin")
                if table and _valid_alias(table):
                    files["alias_table"], hits["alias_table"] = table, True

            quality: dict[str, Any] = {}
            gpu_ms: dict[str, float] = {}
            source_info: dict[str, Any] = {"path": str(src), "hash": src_hash, "width": width,
                                           "height": height, "layout": probe.layout,
                                           "rotate": opts.rotate, "nonfinite": opts.nonfinite}
    except BaseException:
        opening.compile([])  # nothing to compile: let the worker finish
        raise
    # on a CPU driver the worker also compiles the BC6H encoder by a first dispatch
    primer = _Primer() if recipe.compress and not hits["cubemaps"] else None
    with timed("warm", announce=False):
        opening.compile(_kernels_needed(recipe, cubes=not hits["cubemaps"],
                                        lut=not hits["brdf_lut"]), primer)
    built: dict[str, Ktx2Texture] = {}  # products made now: the manifest reads no file back
    if not (hits["cubemaps"] and hits["alias_table"] and sh_block is not None):
        try:
            with timed("load"):
                # an EXR stays half (uploaded as half; alias reads it)
                img = load_source(src, probe, opts)
        except InputError as exc:
            if not fallback:
                raise
            return _bake_fallback(gpu(), exc, recipe, cache, output_dir, notify, wall, t_start)
        ctx = gpu()
        quality["negatives_clamped"] = img.negatives_clamped
        if opts.nonfinite == "repair":
            quality["nonfinite_repaired"] = img.nonfinite_repaired
        source_info["format"] = img.source_format
        # the alias table is CPU work (numpy, mostly outside the GIL): build it on a worker
        # thread while this one records, runs and reads back the GPU stages
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="iblkit-alias") as pool:
            alias_job = None
            if not hits["alias_table"]:
                alias_job = pool.submit(_build_alias, img.pixels, src, cache, alias_key, notify,
                                        background)
            # after the alias table on the same worker: off this thread's wall time
            sh_job = (pool.submit(build_sh, img.pixels, cache, sh_k, background)
                      if sh_block is None else None)
            if not hits["cubemaps"]:
                products, q, ms = _bake_cubes(ctx, img.pixels, face, recipe, timed, primer)
                quality.update(q)
                gpu_ms.update(ms)
                built.update(products)
                with timed("write"):
                    for name, tex in products.items():
                        files[name] = cache.put(CATEGORY, f"{cube_key}_{name}", ".ktx2",
                                                _encode(tex, recipe))
            if alias_job is not None:
                with timed("alias_wait", announce=False):
                    files["alias_table"] = alias_job.result()
            if sh_job is not None:
                with timed("alias_wait", announce=False):
                    sh_block = sh_job.result()
        with timed("free", announce=False):
            del img
    ctx = gpu()
    if not hits["brdf_lut"]:
        tex, ms = _bake_lut(ctx, recipe, timed)
        gpu_ms.update(ms)
        with timed("write"):
            files["brdf_lut"] = cache.put(CATEGORY, lut_key, ".ktx2", _encode(tex, recipe))
        built["brdf_lut"] = tex

    with timed("manifest", announce=False):
        manifest = _manifest(ctx, recipe, face, source_info, files, hits, quality, gpu_ms, wall,
                             t_start, fallback=False, known=built)
        manifest["timings_ms"].update(_extra_timings(ctx, clock, background))
        manifest.update(sh=sh_block, warnings=warnings)
    return _finish(files, manifest, hits, output_dir, fallback=False)


def _source_warnings(src: Path, width: int, height: int, opts_layout: str = "equirect"
                     ) -> list[str]:
    from iblkit.ibl.source_checks import source_warnings

    found = source_warnings(src, width, height)
    if opts_layout != "equirect":
        found = []  # a cube input is resampled to 2:1
    for w in found:
        log.warning("%s", w)
    return found


class _GpuOpening:
    """Opens the GPU context on a worker thread, then compiles the kernels it is given."""

    def __init__(self, get_context: Callable[[str | None], Any], adapter: str | None,
                 background: dict[str, float]) -> None:
        self._ctx: Future = Future()
        self._specs: Future = Future()
        self._open = lambda: get_context(adapter)
        self._background = background
        threading.Thread(target=self._work, daemon=True, name="iblkit-open-gpu").start()

    def compile(self, specs: list[tuple[str, str, dict[str, float]]],
                primer: _Primer | None = None) -> None:
        self._specs.set_result((specs, primer))

    def result(self) -> Any:
        """The context; a failure to open it is raised here, where the bake needs the GPU."""
        return self._ctx.result()

    def _work(self) -> None:
        t0 = time.perf_counter()
        try:
            ctx = self._open()
        except BaseException as exc:
            self._ctx.set_exception(exc)
            return
        self._background["open_gpu"] = (time.perf_counter() - t0) * 1e3
        self._ctx.set_result(ctx)
        specs, primer = self._specs.result()
        if primer is not None:
            _prime_encoder(ctx, primer)
        ctx.warm(specs)


def _encode(tex: Ktx2Texture, recipe: BakeRecipe) -> bytes:
    with section("encode"):
        return recipe.encode(tex)


def _extra_timings(ctx: Any, clock: StageClock, background: dict[str, float]
                   ) -> dict[str, Any]:
    """Start-up, device opening and the work of other threads, beside the wall stages."""
    fresh = getattr(ctx, "created_at", 0.0) >= clock.start
    done_at = getattr(ctx, "compiled_at", {})
    compiles = {k: round(v, 3) for k, v in getattr(ctx, "compile_ms", {}).items()
                if done_at.get(k, 0.0) >= clock.start}  # this bake's compiles only
    return {
        "startup": startup_ms(clock.start),
        "open_gpu": {k: round(v, 3) for k, v in ctx.open_ms.items()} if fresh else {},
        "background": {**{k: round(v, 3) for k, v in background.items()},
                       "compile": compiles},
    }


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


def _kernels_needed(recipe: BakeRecipe, *, cubes: bool, lut: bool
                    ) -> list[tuple[str, str, dict[str, float]]]:
    """The pipelines a bake will use, so the driver compiles them while the HDR loads."""
    specs: list[tuple[str, str, dict[str, float]]] = []
    if cubes:
        specs += [(name, "main", {}) for name in _CUBE_SHADERS if name != "common"]
        if recipe.compress:
            specs.append(("bc6h_encode", "main", {}))
            specs.append(("bc6h_rmsle", "main", {}))
    if lut:
        specs.append(("brdf_lut", "main", {}))
    return specs


#: How long the bake waits silently for the encoder's compile before it says it is compiling.
_COMPILE_NOTICE_S = 1.0


@dataclass
class _Primer:
    """The encoder's first dispatch on a worker: pipeline created, then compiled and run."""

    created: threading.Event = field(default_factory=threading.Event)
    done: threading.Event = field(default_factory=threading.Event)


def _prime_encoder(ctx: Any, primer: _Primer) -> None:
    """On a CPU driver, compile the BC6H encoder on a worker while the HDR loads.

    lavapipe compiles at the first dispatch (seconds when its shader cache is cold); GPU
    drivers compile when the pipeline is created, which ``ctx.warm`` already overlaps, so
    there the primer is done at once. Failures surface in the bake's own encode.
    """
    if ctx.info.adapter_type != "CPU":
        primer.created.set()
        primer.done.set()
        return

    def run() -> None:
        from iblkit.codecs.bc6h import prime

        try:
            ctx.pipeline("bc6h_encode")
            primer.created.set()
            prime(ctx)
        except Exception as exc:  # the bake's own encode reports it properly
            log.debug("priming the BC6H encoder failed: %s", exc)
        finally:
            primer.created.set()
            primer.done.set()

    threading.Thread(target=run, daemon=True, name="iblkit-prime-bc6h").start()


def _await_compile(primer: _Primer | None, timed: Any) -> None:
    """Wait for the encoder's driver compile; one that is not quick is a stage of its own.

    A warm dispatch of the tiny primer takes milliseconds, so a dispatch still running after
    ``_COMPILE_NOTICE_S`` is the driver compiling (a cold shader cache).
    """
    if primer is None:
        return
    primer.created.wait()
    t0 = time.perf_counter()
    if primer.done.wait(_COMPILE_NOTICE_S):
        return
    silent_ms = (time.perf_counter() - t0) * 1e3
    with timed("compile", announce=True):
        primer.done.wait()
    clock = current_clock()
    if clock is not None:  # the stage's time includes the silent wait above
        clock.ms["compile"] = clock.ms.get("compile", 0.0) + silent_ms


def _valid_ktx2(path: Path) -> bool:
    """A cache entry is used only if it parses; a broken one is rebuilt, not trusted."""
    try:
        decode_ktx2(path.read_bytes(), str(path))
    except (OSError, InputError) as exc:
        log.warning("ignoring unreadable cache entry %s: %s", path, exc)
        return False
    return True


def _valid_alias(path: Path) -> bool:
    from iblkit.ibl.alias import AliasTable

    try:
        AliasTable.load(path)
    except (OSError, InputError) as exc:
        log.warning("ignoring unreadable cache entry %s: %s", path, exc)
        return False
    return True


def _cube_texture(vk: VkFormat, size: int, levels: list[bytes]) -> Ktx2Texture:
    return Ktx2Texture(vk_format=int(vk), width=size, height=size, face_count=6, levels=levels,
                       key_values={})


def _half_levels(ctx: Any, tex: Any, mips: int) -> list[bytes]:
    from iblkit.gpu.textures import read_level

    return [read_level(ctx, tex, m).astype("<f2").tobytes() for m in range(mips)]


def _bake_cubes(ctx: Any, rgb: np.ndarray, face: int, recipe: BakeRecipe, timed: Any,
                primer: _Primer | None = None,
                ) -> tuple[dict[str, Ktx2Texture], dict[str, Any], dict[str, float]]:
    """Record every cube stage into one encoder, submit once, read back the products."""
    with timed("record"):
        from iblkit.codecs.bc6h_quality import bc6h_rmsle
        from iblkit.gpu.kernels import PassTimer
        from iblkit.gpu.resources import wait_idle
        from iblkit.gpu.textures import read_level
        from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
        from iblkit.ibl.irradiance import irradiance, pack_irradiance
        from iblkit.ibl.prefilter import prefilter

        timer = PassTimer(ctx)
        enc = ctx.device.create_command_encoder(label="bake")
        cube = equirect_to_cube(ctx, rgb, face, encoder=enc, timer=timer)
        generate_cube_mips(ctx, cube.texture, encoder=enc, timer=timer)
        irr = irradiance(ctx, cube.texture, size=recipe.irradiance_size, encoder=enc,
                         timer=timer)
        spec = prefilter(ctx, cube.texture, size=recipe.prefilter_size,
                         mip_count=recipe.prefilter_mips, samples=recipe.samples, encoder=enc,
                         timer=timer)
        encoded: dict[str, Any] = {}
        if recipe.compress:
            from iblkit.codecs.bc6h import encode_bc6h

            encoded["skybox"] = encode_bc6h(ctx, cube.texture, quality=recipe.bc6h_quality,
                                            mips=[0], encoder=enc, timer=timer)
            encoded["prefiltered"] = encode_bc6h(ctx, spec, quality=recipe.bc6h_quality,
                                                 encoder=enc, timer=timer)
        timer.resolve(enc)
    _await_compile(primer, timed)
    with timed("gpu"):
        ctx.queue.submit([enc.finish()])
        wait_idle(ctx)
    with timed("readback"):
        irr_level = read_level(ctx, irr, 0)
        products = {
            "irradiance": _cube_texture(VkFormat.B10G11R11_UFLOAT_PACK32,
                                        recipe.irradiance_size, [pack_irradiance(irr_level)]),
        }
        quality: dict[str, Any] = {"clamped_texels": cube.clamped_texels}
        if recipe.compress:
            vk = VkFormat.BC6H_UFLOAT_BLOCK
            sky_levels = encoded["skybox"].read_levels(ctx)
            spec_levels = encoded["prefiltered"].read_levels(ctx)
            quality["rmsle"] = {
                "skybox": bc6h_rmsle(ctx, cube.texture, sky_levels, [0]),
                "prefiltered": bc6h_rmsle(ctx, spec, spec_levels,
                                          list(range(recipe.prefilter_mips))),
            }
        else:
            vk = VkFormat.R16G16B16A16_SFLOAT
            sky_levels = _half_levels(ctx, cube.texture, 1)
            spec_levels = _half_levels(ctx, spec, recipe.prefilter_mips)
        products["skybox"] = _cube_texture(vk, face, sky_levels)
        products["prefiltered"] = _cube_texture(vk, recipe.prefilter_size, spec_levels)
    quality["irradiance_mean"] = float(np.asarray(irr_level, np.float32)[..., :3].mean())
    return products, quality, timer.results()


def _bake_lut(ctx: Any, recipe: BakeRecipe, timed: Any) -> tuple[Ktx2Texture, dict[str, float]]:
    from iblkit.gpu.kernels import PassTimer
    from iblkit.ibl.brdf_lut import brdf_lut_rg16

    timer = PassTimer(ctx)
    with timed("brdf_lut"):
        data = brdf_lut_rg16(ctx, size=recipe.lut_size, geometry=recipe.lut_geometry,
                             timer=timer)
    tex = Ktx2Texture(vk_format=int(VkFormat.R16G16_UNORM), width=recipe.lut_size,
                      height=recipe.lut_size, face_count=1,
                      levels=[np.ascontiguousarray(data, "<u2").tobytes()], key_values={})
    return tex, timer.results()


def _bake_fallback(ctx: Any, error: InputError, recipe: BakeRecipe, cache: Cache,
                   output_dir: str | Path | None, notify: Progress, wall: dict[str, float],
                   t_start: float) -> EnvironmentBake:
    """1×1 grey cubemaps (skybox, irradiance, one-mip prefiltered) and the usual LUT."""
    from iblkit.formats import float_to_half, pack_b10g11r11

    log.warning("FALLBACK: %s; using 1x1 grey (%.1f) environment products", error, FALLBACK_GREY)
    grey = np.full((6, 1, 1, 3), FALLBACK_GREY, np.float32)
    rgba = np.concatenate([grey, np.ones((6, 1, 1, 1), np.float32)], axis=-1)
    half = float_to_half(rgba).astype("<u2").tobytes()
    textures = {
        "skybox": _cube_texture(VkFormat.R16G16B16A16_SFLOAT, 1, [half]),
        "irradiance": _cube_texture(VkFormat.B10G11R11_UFLOAT_PACK32, 1,
                                    [pack_b10g11r11(grey).astype("<u4").tobytes()]),
        "prefiltered": _cube_texture(VkFormat.R16G16B16A16_SFLOAT, 1, [half]),
    }
    files: dict[str, Path] = {}
    fields: dict[str, Any] = {"format_version": FORMAT_VERSION, "grey": FALLBACK_GREY}
    if recipe.zstd is not None:
        fields["zstd"] = recipe.zstd
    key = f"fallback_{digest(fields)}"
    for name, tex in textures.items():
        files[name] = cache.put(CATEGORY, f"{key}_{name}", ".ktx2", recipe.encode(tex))
    lut_key = f"brdf_lut_{digest(recipe.lut_fields())}"
    hits = {"cubemaps": False, "brdf_lut": False, "alias_table": False}
    gpu_ms: dict[str, float] = {}
    lut = cache.get(CATEGORY, lut_key, ".ktx2")
    if lut and _valid_ktx2(lut):
        files["brdf_lut"], hits["brdf_lut"] = lut, True
    else:
        tex, gpu_ms = _bake_lut(ctx, recipe, lambda s: section(s))
        files["brdf_lut"] = cache.put(CATEGORY, lut_key, ".ktx2", _encode(tex, recipe))
    manifest = _manifest(ctx, recipe, 1, {"path": str(error.what), "error": str(error)}, files,
                         hits, {}, gpu_ms, wall, t_start, fallback=True)
    manifest.update(sh=None, warnings=[])  # the fallback has its own flag and error
    return _finish(files, manifest, hits, output_dir, fallback=True)


def _manifest(ctx: Any, recipe: BakeRecipe, face: int, source: dict[str, Any],
              files: dict[str, Path], hits: dict[str, bool], quality: dict[str, Any],
              gpu_ms: dict[str, float], wall: dict[str, float], t_start: float, *,
              fallback: bool, known: dict[str, Ktx2Texture] | None = None) -> dict[str, Any]:
    import wgpu

    products = {}
    for name, p in files.items():
        # streamed: the products are not read back whole (8k: 128 MB)
        entry: dict[str, Any] = {"file": p.name, "bytes": p.stat().st_size,
                                 "xxh3_128": content_hash(p)}
        if name != "alias_table":
            tex = (known or {}).get(name) or decode_ktx2(p.read_bytes(), str(p))
            from iblkit.formats import format_info

            entry.update(format=format_info(tex.vk_format).name, width=tex.width,
                         height=tex.height, faces=tex.face_count, levels=tex.level_count)
            # textures built by this bake are supercompressed only as they are encoded
            zstd = (recipe.zstd is not None if name in (known or {})
                    else tex.supercompression == SUPERCOMPRESSION_ZSTD)
            if zstd:
                entry.update(supercompression="zstd",
                             zstd_ratio=round(stored_ratio(p.read_bytes()), 4))
        products[name] = entry
    return {
        "iblkit": __version__,
        "fallback": fallback,
        "source": source,
        "recipe": {**asdict(recipe), "face_size": face},
        "adapter": ctx.info.to_dict(),
        "versions": {"iblkit": __version__, "wgpu": wgpu.__version__,
                     "numpy": np.__version__, "python": platform.python_version()},
        "cache_hits": hits,
        "products": products,
        "timings_ms": {
            "gpu": {k: round(v, 3) for k, v in gpu_ms.items()},
            "gpu_timed": bool(gpu_ms),
            "wall": {k: round(v, 3) for k, v in wall.items()},
            "total_wall": round((time.perf_counter() - t_start) * 1e3, 3),
        },
        "quality": quality,
    }


def _finish(files: dict[str, Path], manifest: dict[str, Any], hits: dict[str, bool],
            output_dir: str | Path | None, *, fallback: bool) -> EnvironmentBake:
    paths = dict(files)
    manifest_path = None
    if output_dir is not None:
        out = Path(output_dir)
        manifest_path = out / MANIFEST_NAME
        # an old manifest must not survive beside new products: drop it before replacing any
        # (a bake killed midway then leaves no manifest, i.e. "incomplete")
        invalidate_manifest(manifest_path)
        paths = {}
        with section("outputs"):
            for name, p in files.items():
                target = out / (f"{name}.bin" if name == "alias_table" else f"{name}.ktx2")
                atomic_place(p, target)  # a reflink where the filesystem has them, else a copy
                paths[name] = target
        # the hashes were taken from the cache entries these are copies of
        manifest["products"] = {
            k: {**v, "file": paths[k].name,
                "xxh3_128": v.get("xxh3_128") or content_hash(paths[k])}
            for k, v in manifest["products"].items()}
        _stamp_wall(manifest)
        # the manifest goes last: its presence means every product beside it is complete
        atomic_write_bytes(manifest_path, (json.dumps(manifest, indent=2) + "\n").encode())
    else:
        _stamp_wall(manifest)
    return EnvironmentBake(paths=paths, manifest=manifest, manifest_path=manifest_path,
                           fallback=fallback, cache_hits=hits)


def _stamp_wall(manifest: dict[str, Any]) -> None:
    """Final wall stages and total (up to the manifest write) from the active clock."""
    clock = current_clock()
    if clock is None:
        return
    t = manifest["timings_ms"]
    t["wall"] = {k: round(v, 3) for k, v in clock.ms.items()}
    t["total_wall"] = round(clock.elapsed_ms(), 3)
    t["unattributed"] = round(t["total_wall"] - sum(clock.ms.values()), 3)
