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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import xxhash

from iblkit._version import __version__
from iblkit.atomic import atomic_write_bytes
from iblkit.cache import Cache, content_hash
from iblkit.errors import InputError, UsageError
from iblkit.formats import VkFormat
from iblkit.gpu.kernels import shader_source
from iblkit.io.ktx2 import Ktx2Texture, decode_ktx2, encode_ktx2

log = logging.getLogger("iblkit.bake")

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
        ]
        for ok, why in checks:
            if not ok:
                raise UsageError("bake recipe", why)

    def cube_fields(self, face_size: int) -> dict[str, Any]:
        d = asdict(self)
        d["face_size"] = face_size
        for k in ("lut_size", "lut_geometry"):
            d.pop(k)
        d["kernels"] = _sources_digest(_CUBE_SHADERS)
        if self.compress:
            d["encoder"] = _sources_digest(_bc6h_shaders())
        return {"format_version": FORMAT_VERSION, **d}

    def lut_fields(self) -> dict[str, Any]:
        return {"format_version": FORMAT_VERSION, "size": self.lut_size,
                "geometry": self.lut_geometry, "kernels": _sources_digest(_LUT_SHADERS)}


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
) -> EnvironmentBake:
    """Bake the IBL products of an equirect HDR (.hdr or .exr).

    Products go to the cache; with ``output_dir`` they are also written there with a
    ``manifest.json``. With ``fallback=True`` an HDR that cannot be loaded gives 1×1 grey
    cubemaps (and a warning and ``manifest["fallback"]``) instead of an error.
    """
    from iblkit.gpu import get_context

    recipe = recipe or BakeRecipe()
    recipe.validate()
    cache = cache or Cache()
    notify = progress or (lambda stage, event: None)
    t_start = time.perf_counter()
    wall: dict[str, float] = {}

    def timed(stage: str):
        return _Stage(stage, wall, notify)

    src = Path(path) if path is not None else None
    try:
        with timed("hash"):
            if src is None:
                raise InputError("environment", "no path given")
            src_hash = content_hash(src)
            from iblkit.io.hdr import probe_hdr

            width, height = probe_hdr(src)
    except InputError as exc:
        if not fallback:
            raise
        return _bake_fallback(get_context(adapter), exc, recipe, cache, output_dir, notify,
                              wall, t_start)

    # the GPU is opened only once the input is known to be usable
    ctx = get_context(adapter)
    from iblkit.ibl.cubemap import face_size_for

    face = recipe.face_size or face_size_for(width)
    cube_key = f"{src_hash}_{digest(recipe.cube_fields(face))}"
    lut_key = f"brdf_lut_{digest(recipe.lut_fields())}"
    alias_key = f"{src_hash}_{digest(alias_fields())}_alias_table"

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
                                   "height": height}
    ctx.warm(_kernels_needed(recipe, cubes=not hits["cubemaps"], lut=not hits["brdf_lut"]))
    primer = _prime_encoder(ctx) if recipe.compress and not hits["cubemaps"] else None
    if not (hits["cubemaps"] and hits["alias_table"]):
        try:
            with timed("load"):
                from iblkit.io.hdr import load_hdr

                img = load_hdr(src, keep_half=True)  # uploaded as half; alias reads it
        except InputError as exc:
            if not fallback:
                raise
            return _bake_fallback(ctx, exc, recipe, cache, output_dir, notify, wall, t_start)
        quality["negatives_clamped"] = img.negatives_clamped
        source_info["format"] = img.source_format
        # the alias table is CPU work (numpy, mostly outside the GIL): build it on a worker
        # thread while this one records, runs and reads back the GPU stages
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="iblkit-alias") as pool:
            alias_job = None
            if not hits["alias_table"]:
                alias_job = pool.submit(_build_alias, img.pixels, src, cache, alias_key, timed)
            if not hits["cubemaps"]:
                products, q, ms = _bake_cubes(ctx, img.pixels, face, recipe, timed, primer)
                quality.update(q)
                gpu_ms.update(ms)
                with timed("write"):
                    for name, tex in products.items():
                        files[name] = cache.put(CATEGORY, f"{cube_key}_{name}", ".ktx2",
                                                encode_ktx2(tex))
            if alias_job is not None:
                files["alias_table"] = alias_job.result()
        del img
    if not hits["brdf_lut"]:
        tex, ms = _bake_lut(ctx, recipe, timed)
        gpu_ms.update(ms)
        files["brdf_lut"] = cache.put(CATEGORY, lut_key, ".ktx2", encode_ktx2(tex))

    manifest = _manifest(ctx, recipe, face, source_info, files, hits, quality, gpu_ms, wall,
                         t_start, fallback=False)
    return _finish(files, manifest, hits, output_dir, fallback=False)


def _build_alias(rgb: np.ndarray, src: Path, cache: Cache, key: str, timed: Any) -> Path:
    from iblkit.ibl.alias import AliasTable

    with timed("alias_table"):
        table_bytes = AliasTable.from_equirect(rgb, str(src)).to_bytes()
        return cache.put(CATEGORY, key, ".bin", table_bytes)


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


def _prime_encoder(ctx: Any) -> _Primer | None:
    """On a CPU driver, compile the BC6H encoder on a worker while the HDR loads.

    lavapipe compiles at the first dispatch (seconds when its shader cache is cold); GPU
    drivers compile when the pipeline is created, which ``ctx.warm`` already overlaps.
    Failures surface in the bake's own encode.
    """
    if ctx.info.adapter_type != "CPU":
        return None
    primer = _Primer()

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
    return primer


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
    stage = timed("compile")
    with stage:
        stage.t0 = t0  # the stage's time includes the silent wait above
        primer.done.wait()


class _Stage:
    def __init__(self, name: str, wall: dict[str, float], notify: Progress) -> None:
        self.name, self.wall, self.notify = name, wall, notify

    def __enter__(self) -> None:
        self.notify(self.name, "start")
        self.t0 = time.perf_counter()

    def __exit__(self, exc_type: object, *rest: object) -> None:
        self.wall[self.name] = self.wall.get(self.name, 0.0) + (time.perf_counter() - self.t0) * 1e3
        if exc_type is None:
            self.notify(self.name, "done")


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
    from iblkit.codecs.bc6h_quality import bc6h_rmsle
    from iblkit.gpu.kernels import PassTimer
    from iblkit.gpu.resources import wait_idle
    from iblkit.gpu.textures import read_level
    from iblkit.ibl.cubemap import equirect_to_cube, generate_cube_mips
    from iblkit.ibl.irradiance import irradiance, pack_irradiance
    from iblkit.ibl.prefilter import prefilter

    timer = PassTimer(ctx)
    enc = ctx.device.create_command_encoder(label="bake")
    with timed("record"):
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
    key = f"fallback_{digest({'format_version': FORMAT_VERSION, 'grey': FALLBACK_GREY})}"
    for name, tex in textures.items():
        files[name] = cache.put(CATEGORY, f"{key}_{name}", ".ktx2", encode_ktx2(tex))
    lut_key = f"brdf_lut_{digest(recipe.lut_fields())}"
    hits = {"cubemaps": False, "brdf_lut": False, "alias_table": False}
    gpu_ms: dict[str, float] = {}
    lut = cache.get(CATEGORY, lut_key, ".ktx2")
    if lut and _valid_ktx2(lut):
        files["brdf_lut"], hits["brdf_lut"] = lut, True
    else:
        tex, gpu_ms = _bake_lut(ctx, recipe, lambda s: _Stage(s, wall, notify))
        files["brdf_lut"] = cache.put(CATEGORY, lut_key, ".ktx2", encode_ktx2(tex))
    manifest = _manifest(ctx, recipe, 1, {"path": str(error.what), "error": str(error)}, files,
                         hits, {}, gpu_ms, wall, t_start, fallback=True)
    return _finish(files, manifest, hits, output_dir, fallback=True)


def _manifest(ctx: Any, recipe: BakeRecipe, face: int, source: dict[str, Any],
              files: dict[str, Path], hits: dict[str, bool], quality: dict[str, Any],
              gpu_ms: dict[str, float], wall: dict[str, float], t_start: float, *,
              fallback: bool) -> dict[str, Any]:
    import wgpu

    products = {}
    for name, p in files.items():
        entry: dict[str, Any] = {"file": p.name, "bytes": p.stat().st_size}
        if name != "alias_table":
            tex = decode_ktx2(p.read_bytes(), str(p))
            from iblkit.formats import format_info

            entry.update(format=format_info(tex.vk_format).name, width=tex.width,
                         height=tex.height, faces=tex.face_count, levels=tex.level_count)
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
        paths = {}
        for name, p in files.items():
            target = out / (f"{name}.bin" if name == "alias_table" else f"{name}.ktx2")
            atomic_write_bytes(target, p.read_bytes())
            paths[name] = target
        manifest["products"] = {k: {**v, "file": paths[k].name}
                                for k, v in manifest["products"].items()}
        manifest_path = out / "manifest.json"
        # the manifest goes last: its presence means every product beside it is complete
        atomic_write_bytes(manifest_path, (json.dumps(manifest, indent=2) + "\n").encode())
    return EnvironmentBake(paths=paths, manifest=manifest, manifest_path=manifest_path,
                           fallback=fallback, cache_hits=hits)
