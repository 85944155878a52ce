"""EnvironmentLighting: a baked environment on the GPU, registered, with strict lifetimes.

Load order (as the original renderer): upload every product, create the one shared sampler,
register the skybox, irradiance and prefiltered cubemaps, then the BRDF LUT as a 2-D texture;
the alias table becomes a storage buffer. Destruction runs in the reverse dependency order:
unregister everything, destroy the textures, destroy the buffers, release the sampler. Every
field is reset on destruction, so a failed :meth:`EnvironmentLighting.reload` leaves the 1×1
grey fallback and nothing of the old environment (the original's stale-state bug).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from iblkit.errors import FormatError, IblkitError, InputError, UsageError
from iblkit.io.ktx2 import Ktx2Texture, read_ktx2
from iblkit.runtime.registry import Handle, ResourceRegistry
from iblkit.runtime.upload import Uploaded, constant_texture, upload_ktx2

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

log = logging.getLogger("iblkit.runtime")

CUBES = ("skybox", "irradiance", "prefiltered")
PRODUCTS = (*CUBES, "brdf_lut")
FALLBACK_GREY = 0.1
#: LUT used when no LUT was ever loaded: (A, B) = (1, 0), so specular = F0 · prefiltered.
FALLBACK_LUT = (1.0, 0.0, 0.0, 1.0)

Source = Any  # EnvironmentBake | Mapping[str, Path] | str | Path


def bake_from_folder(folder: str | Path) -> Any:
    """An EnvironmentBake for a folder written by ``bake_environment(output_dir=...)``."""
    from iblkit.ibl.bake import EnvironmentBake

    folder = Path(folder)
    manifest_path = folder / "manifest.json"
    from iblkit.ibl.manifest import read_manifest

    if not os.path.lexists(manifest_path):
        raise InputError(folder, "not a bake folder (no manifest.json)")
    manifest = read_manifest(manifest_path, "no manifest")
    products = manifest.get("products") if isinstance(manifest, dict) else None
    if not isinstance(products, dict):
        raise FormatError(manifest_path, "manifest has no products table")
    from iblkit.ibl.manifest import product_file, product_folder, product_refusal

    paths = {}
    for name, entry in products.items():
        if not isinstance(entry, dict):
            continue
        # with --target khronos the products are in a sub-folder the entries name
        sub = product_folder(manifest_path, name, entry)
        rel = product_file(manifest_path, name, entry)
        rel = f"{sub}/{rel}" if sub else rel
        refused = product_refusal(folder, rel)
        if refused is not None and refused[0] == "refused":  # never read (info --verify's rule)
            raise InputError(folder / rel, refused[1])
        paths[name] = folder / rel  # a missing one is reported by its reader
    _check_hashes(manifest_path, products, paths)
    return EnvironmentBake(paths=paths, loaded=manifest, manifest_path=manifest_path,
                           fallback=bool(manifest.get("fallback", False)))


def _check_hashes(manifest_path: Path, products: dict[str, Any], paths: dict[str, Path]) -> None:
    """Refuse a product whose bytes are not the ones the manifest recorded (a file replaced or
    damaged after the bake: another bake's product would load as a valid KTX2). Entries
    without a hash (manifests of older versions) are not checked."""
    from iblkit.cache import content_hash

    for name, path in paths.items():
        expect = products[name].get("xxh3_128")
        if not isinstance(expect, str) or not path.is_file():
            continue  # a missing file is reported by its reader
        got = content_hash(path)
        if got != expect:
            raise FormatError(path, f"content differs from {manifest_path.name} (xxh3_128 "
                                    f"{got}, recorded {expect}): changed after the bake; "
                                    "bake again")


def resolve_bake(source: Source) -> Any:
    """An EnvironmentBake from a bake, a bake folder or an HDR file (baked through the cache),
    or a mapping of product paths."""
    from iblkit.ibl.bake import EnvironmentBake, bake_environment

    if isinstance(source, EnvironmentBake):
        return source
    if isinstance(source, Mapping):
        return EnvironmentBake(paths={k: Path(v) for k, v in source.items()}, manifest_path=None,
                               fallback=False)
    path = Path(source)
    if path.is_dir():
        return bake_from_folder(path)
    return bake_environment(path)


class EnvironmentLighting:
    """The IBL products of one environment on the GPU; use :meth:`load`."""

    def __init__(self, ctx: GpuContext, registry: ResourceRegistry | None = None) -> None:
        self._ctx = ctx
        self._owns_registry = registry is None
        self.registry = registry if registry is not None else ResourceRegistry(ctx)
        self._last_lut: Ktx2Texture | None = None
        self._closed = False
        self._reset()

    def _reset(self) -> None:
        self._products: dict[str, Uploaded] = {}
        self.handles: dict[str, Handle] = {}
        self.sampler: Any = None
        self.alias_table: Any = None
        self.alias_buffer: Any = None
        self.alias_dimensions = (0, 0)
        self.prefiltered_mip_count = 0
        self.fallback = False
        self.fallback_reason: str | None = None
        self.manifest: dict[str, Any] = {}
        self.source_path: Path | None = None

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def load(cls, ctx: GpuContext, bake_or_paths: Source, registry: ResourceRegistry | None = None,
             *, fallback: bool = False) -> EnvironmentLighting:
        """Upload and register a bake's products. A failure raises its IblkitError, or with
        ``fallback=True`` gives the grey fallback with ``fallback_reason`` set."""
        self = cls(ctx, registry)
        try:
            self._load(bake_or_paths)
        except IblkitError as exc:
            if not fallback:
                self.close()
                raise
            self._load_fallback(str(exc))
        return self

    def reload(self, bake_or_path: Source) -> bool:
        """Replace the environment; False (and the grey fallback) if the new one fails."""
        self._check_open()
        self._release()
        try:
            self._load(bake_or_path)
        except IblkitError as exc:
            self._load_fallback(str(exc))
            return False
        return True

    def _load(self, source: Source) -> None:
        bake = resolve_bake(source)
        if bake.fallback:
            raise InputError(bake.manifest.get("source", {}).get("path", "environment"),
                             "the bake is a fallback: " + str(bake.manifest.get("source", {})
                                                                  .get("error", "no source")))
        missing = [p for p in PRODUCTS if p not in bake.paths]
        if missing:
            raise InputError("environment", f"missing products: {', '.join(missing)}")
        textures = {p: read_ktx2(bake.paths[p]) for p in PRODUCTS}
        table = None
        if "alias_table" in bake.paths:
            from iblkit.ibl.alias import AliasTable

            table = AliasTable.load(bake.paths["alias_table"])
        self._last_lut = textures["brdf_lut"]
        try:
            for name in PRODUCTS:
                self._products[name] = upload_ktx2(self._ctx, textures[name],
                                                   cube=name in CUBES, label=name)
            if table is not None:
                self._set_alias(table)
        except BaseException:
            self._release()
            raise
        self.prefiltered_mip_count = textures["prefiltered"].level_count
        self.manifest = dict(bake.manifest)
        src = self.manifest.get("source", {}).get("path")
        self.source_path = Path(src) if src else None
        self._register()
        for name, up in self._products.items():
            if up.conversion:
                log.warning("%s: %s stored, uploaded as %s (%s)", name, up.stored_format,
                            up.gpu_format, up.conversion)

    def _load_fallback(self, reason: str) -> None:
        """1×1 grey cubes (one mip), the last good LUT (or a constant one), no alias table."""
        log.warning("FALLBACK: %s; using 1x1 grey (%.1f) environment", reason, FALLBACK_GREY)
        grey = (FALLBACK_GREY, FALLBACK_GREY, FALLBACK_GREY, 1.0)
        for name in CUBES:
            self._products[name] = constant_texture(self._ctx, grey, cube=True, label=name)
        if self._last_lut is not None:
            self._products["brdf_lut"] = upload_ktx2(self._ctx, self._last_lut, cube=False,
                                                     label="brdf_lut")
        else:
            self._products["brdf_lut"] = constant_texture(self._ctx, FALLBACK_LUT, cube=False,
                                                          label="brdf_lut")
        self.prefiltered_mip_count = 1
        self.fallback = True
        self.fallback_reason = reason
        self._register()

    def _set_alias(self, table: Any) -> None:
        from iblkit.gpu.resources import STORAGE, buffer_from

        self.alias_buffer = buffer_from(self._ctx, table.to_bytes(), STORAGE)
        self.alias_table = table
        self.alias_dimensions = (table.width, table.height)

    def _register(self) -> None:
        self.sampler = self._ctx.device.create_sampler(
            label="ibl", mag_filter="linear", min_filter="linear", mipmap_filter="linear",
            address_mode_u="clamp-to-edge", address_mode_v="clamp-to-edge",
            address_mode_w="clamp-to-edge",
        )
        for name in CUBES:
            self.handles[name] = self.registry.register_cubemap(self._products[name].view)
        self.handles["brdf_lut"] = self.registry.register_texture(self._products["brdf_lut"].view)

    # -- destruction --------------------------------------------------------------------------

    def _release(self) -> None:
        """Unregister, destroy textures, destroy buffers, release the sampler; reset fields."""
        for name in PRODUCTS:
            handle = self.handles.get(name)
            if handle is not None:
                self.registry.unregister(handle)
        for name in PRODUCTS:
            up = self._products.get(name)
            if up is not None:
                up.texture.destroy()
        if self.alias_buffer is not None:
            self.alias_buffer.destroy()
        self._products.clear()
        self.alias_buffer = None
        self.sampler = None  # wgpu samplers have no destroy(); dropping the reference frees it
        self._reset()

    def close(self) -> None:
        """Release everything (idempotent); the object cannot be used afterwards."""
        if self._closed:
            return
        self._release()
        if self._owns_registry:
            self.registry.close()
        self._closed = True

    def __enter__(self) -> EnvironmentLighting:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise UsageError("environment lighting", "used after close()")

    # -- queries ------------------------------------------------------------------------------

    @property
    def indices(self) -> dict[str, int]:
        """Registry slot index of each product (what a shader's uniforms carry)."""
        return {name: h.index for name, h in self.handles.items()}

    @property
    def upload_formats(self) -> dict[str, str]:
        """The wgpu format each product was uploaded in."""
        return {name: up.gpu_format for name, up in self._products.items()}

    @property
    def stored_formats(self) -> dict[str, str]:
        return {name: up.stored_format for name, up in self._products.items()}

    @property
    def conversions(self) -> dict[str, str]:
        """Products decoded on upload, with the reason (empty when all went as stored)."""
        return {name: up.conversion for name, up in self._products.items() if up.conversion}

    @property
    def dimensions(self) -> dict[str, tuple[int, int, int]]:
        """(width, height, levels) of each product."""
        return {name: (up.width, up.height, up.levels) for name, up in self._products.items()}

    @property
    def ctx(self) -> Any:
        return self._ctx

    def view(self, name: str) -> Any:
        """The registered view of a product, through its handle (so stale use is caught)."""
        self._check_open()
        return self.registry.view(self.handles[name])

    def texture(self, name: str) -> Any:
        return self._products[name].texture

    def describe(self) -> dict[str, Any]:
        return {
            "fallback": self.fallback, "fallback_reason": self.fallback_reason,
            "indices": self.indices, "upload_formats": self.upload_formats,
            "stored_formats": self.stored_formats, "conversions": self.conversions,
            "dimensions": self.dimensions, "prefiltered_mip_count": self.prefiltered_mip_count,
            "alias_dimensions": self.alias_dimensions,
            "registry": self.registry.binding_mode,
        }
