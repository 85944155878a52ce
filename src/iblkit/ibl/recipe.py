"""What decides the bytes of a bake's products: the recipe, its digests and its kernels.

A recipe digest covers everything that changes the bytes (sizes, sample counts, encoder
settings, the format version and the WGSL sources of the kernels), so a changed parameter or
kernel never serves a stale file. The kernels come from each stage module's ``SHADERS``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import xxhash

from iblkit.cache import recipe_digest
from iblkit.choices import (
    BC6H_ENCODERS,
    BC6H_QUALITIES,
    LUT_GEOMETRIES,
    LUT_LAYOUTS,
    MAX_LUT_SIZE,
    MIN_LUT_SIZE,
    Bc6hEncoder,
    Bc6hQuality,
    LutGeometry,
    LutLayout,
    Processor,
)
from iblkit.errors import UsageError
from iblkit.gpu.kernels import shader_source
from iblkit.io.ktx2 import ZSTD_LEVELS, Ktx2Texture, encode_ktx2

#: Bounds of an explicit ``face_size`` (the default rule stays capped at 2048).
MIN_FACE_SIZE, MAX_FACE_SIZE = 16, 4096
#: The default rule's largest face (:func:`face_size_for`).
DEFAULT_MAX_FACE_SIZE = 2048
#: Faces above this size get the bake's peak memory and time in the summary and manifest.
LARGE_FACE_SIZE = 2048

#: Bumped whenever the bytes of any product change for the same inputs and parameters.
FORMAT_VERSION = 1
#: The digests of the GPU BC6H encoder's search settings per quality
#: (``codecs.bc6h.search_settings``) that the cube keys were made with before the settings
#: entered them. A quality whose settings still have this digest keeps its keys; changed
#: settings add their digest (``encoder_settings``), so a changed setting alone never serves
#: a stale file. The CPU encoder's settings are its profile, in its name.
KEYED_BC6H_SETTINGS = {"fast": "909ee241e381", "default": "4705b6ca9d56",
                       "best": "bf3a72d029dc"}


def face_size_for(width: int) -> int:
    """Cube face size for an equirect of ``width``: min(bit_ceil(W // 4), 2048).

    bit_ceil(0) = 1, so any width below 8 gives a 1x1 face; the height is ignored. (Here,
    not beside the cube kernel: a bake decides it before the GPU layer is imported.)
    """
    quarter = max(0, int(width)) // 4
    return min(1 << max(0, quarter - 1).bit_length(), DEFAULT_MAX_FACE_SIZE)


@dataclass(frozen=True)
class BakeRecipe:
    """Everything that decides the bytes of the products."""

    face_size: int | None = None  # None: min(bit_ceil(W // 4), 2048)
    irradiance_size: int = 32
    prefilter_size: int = 512
    prefilter_mips: int = 10
    samples: int = 1024
    lut_size: int = 256
    lut_geometry: LutGeometry = "smith-schlick"
    lut_layout: LutLayout = "split-sum"
    compress: bool = True
    bc6h_quality: Bc6hQuality = "default"
    #: "auto" resolves per adapter (:func:`bc6h_encoder_for`); the products' bytes, cache key
    #: and manifest follow the resolved encoder
    bc6h_encoder: Bc6hEncoder = "auto"
    zstd: int | None = None  # zstd level 1..22 for every KTX2 product; None: no supercompression
    sheen: bool = False  # also the Charlie cube and the sheen LUT (KHR_materials_sheen)
    #: Charlie taps per texel: its lobe (a ring around n's horizon) covers far more of the
    #: sphere than GGX's, so it needs more taps for the same error (docs/ibl.md)
    sheen_samples: int = 4096

    def validate(self) -> None:
        checks = [
            (self.face_size is None or (MIN_FACE_SIZE <= self.face_size <= MAX_FACE_SIZE
                                        and self.face_size & (self.face_size - 1) == 0),
             f"face size {self.face_size} must be a power of two from {MIN_FACE_SIZE} to "
             f"{MAX_FACE_SIZE}"),
            (1 <= self.samples <= 1 << 16, f"samples {self.samples} must be 1..65536"),
            (1 <= self.sheen_samples <= 1 << 16,
             f"sheen samples {self.sheen_samples} must be 1..65536"),
            (self.prefilter_size >= 1 and self.prefilter_size & (self.prefilter_size - 1) == 0,
             f"prefilter size {self.prefilter_size} must be a power of two"),
            (1 <= self.prefilter_mips <= self.prefilter_size.bit_length(),
             f"prefilter mips {self.prefilter_mips} must be 1..{self.prefilter_size.bit_length()}"),
            (4 <= self.irradiance_size <= 256, "irradiance size must be 4..256"),
            (MIN_LUT_SIZE <= self.lut_size <= MAX_LUT_SIZE,
             f"LUT size {self.lut_size} must be {MIN_LUT_SIZE}..{MAX_LUT_SIZE}"),
            (self.lut_layout in LUT_LAYOUTS,
             f"LUT layout {self.lut_layout!r} must be one of {', '.join(LUT_LAYOUTS)}"),
            (self.lut_geometry in LUT_GEOMETRIES,
             f"LUT geometry {self.lut_geometry!r} must be one of {', '.join(LUT_GEOMETRIES)}"),
            (self.bc6h_quality in BC6H_QUALITIES,
             f"BC6H quality {self.bc6h_quality!r} must be one of {', '.join(BC6H_QUALITIES)}"),
            (self.bc6h_encoder in BC6H_ENCODERS,
             f"BC6H encoder {self.bc6h_encoder!r} must be one of {', '.join(BC6H_ENCODERS)}"),
            (self.zstd is None or (not isinstance(self.zstd, bool) and self.zstd in ZSTD_LEVELS),
             f"zstd level {self.zstd!r} must be an integer from 1 to 22"),
        ]
        for ok, why in checks:
            if not ok:
                raise UsageError("bake recipe", why)

    def cube_fields(self, face_size: int, encoder: str = "gpu") -> dict[str, Any]:
        """The cube products' key fields; ``encoder`` is the resolved BC6H encoder."""
        d = asdict(self)
        d["face_size"] = face_size
        # the choice itself is not a byte-deciding field: the encoder it resolves to is, and
        # the GPU encoder's digest stays what it was before the choice existed; the sheen
        # products have digests of their own
        for k in ("lut_size", "lut_geometry", "lut_layout", "bc6h_encoder", "sheen",
                  "sheen_samples"):
            d.pop(k)
        if self.zstd is None:  # the digests of unsupercompressed bakes stay what they were
            d.pop("zstd")
        d["kernels"] = sources_digest(cube_shaders())
        if self.compress:
            d["encoder"] = (sources_digest(encoder_shaders()) if encoder == "gpu"
                            else cpu_encoder_name(self.bc6h_quality))
            if encoder == "gpu":
                settings = gpu_settings_digest(self.bc6h_quality)
                if settings != KEYED_BC6H_SETTINGS.get(self.bc6h_quality):
                    d["encoder_settings"] = settings
        return {"format_version": FORMAT_VERSION, **d}

    def lut_fields(self) -> dict[str, Any]:
        d = {"format_version": FORMAT_VERSION, "size": self.lut_size,
             "geometry": self.lut_geometry, "kernels": sources_digest(lut_shaders())}
        if self.lut_layout != "split-sum":  # the default's digest stays what it was
            d["layout"] = self.lut_layout
        return d if self.zstd is None else {**d, "zstd": self.zstd}

    def sheen_fields(self, face_size: int, encoder: str = "gpu") -> dict[str, Any]:
        """The sheen cube's: the cube recipe (same source cube, sizes, samples, resolved
        encoder), the sheen stage's version and its kernels (the cube's prefilter runs its taps)."""
        from iblkit.ibl import sheen

        return {**self.cube_fields(face_size, encoder), "product": "sheen",
                "sheen_version": sheen.VERSION, "sheen_samples": self.sheen_samples}

    def sheen_lut_fields(self) -> dict[str, Any]:
        from iblkit.ibl import sheen

        d = {"format_version": FORMAT_VERSION, "size": self.lut_size,
             "visibility": sheen.VISIBILITY, "sheen_version": sheen.VERSION,
             "kernels": sources_digest(sheen_lut_shaders())}
        return d if self.zstd is None else {**d, "zstd": self.zstd}

    def encode(self, tex: Ktx2Texture) -> bytes:
        """The KTX2 bytes of a product, supercompressed as the recipe says."""
        return encode_ktx2(tex, zstd_level=self.zstd)


def alias_fields() -> dict[str, Any]:
    from iblkit.ibl import alias

    return {"format_version": FORMAT_VERSION, "alias_version": alias.VERSION}


def cube_shaders() -> tuple[str, ...]:
    """The kernels whose sources decide the cube products (``common`` first, as always)."""
    from iblkit.ibl import cubemap, irradiance, prefilter

    return ("common", *cubemap.SHADERS, *irradiance.SHADERS, *prefilter.SHADERS)


def bc6h_encoder_for(choice: Bc6hEncoder, adapter_type: str) -> Processor:
    """The processor the BC6H encoder runs on, ``gpu`` or ``cpu`` (the name textures use for
    the same thing, choices.Processor): ``auto`` is the WGSL kernel on a real GPU and
    ispc-texcomp on a CPU driver, where the kernel's LLVM compile outweighs a small bake
    (docs/bc6h.md)."""
    if choice != "auto":
        return choice  # type: ignore[return-value]  # "gpu" or "cpu" (BakeRecipe.validate)
    return "cpu" if adapter_type == "CPU" else "gpu"


def cpu_encoder_name(quality: Bc6hQuality) -> str:
    from iblkit.codecs import bc6h_cpu

    return bc6h_cpu.encoder_name(quality)


def gpu_settings_digest(quality: Bc6hQuality) -> str:
    """The digest of the GPU BC6H encoder's search settings for ``quality``."""
    from iblkit.codecs import bc6h

    return digest(bc6h.search_settings(quality))


def encoder_shaders() -> tuple[str, ...]:
    from iblkit.codecs import bc6h

    return bc6h.SHADERS


def lut_shaders() -> tuple[str, ...]:
    from iblkit.ibl import brdf_lut

    return ("common", *brdf_lut.SHADERS)


def sheen_lut_shaders() -> tuple[str, ...]:
    from iblkit.ibl import sheen

    return ("common", *sheen.SHADERS)


def sources_digest(names: tuple[str, ...]) -> str:
    h = xxhash.xxh3_64()
    for name in names:
        h.update(shader_source(name).encode())
    return h.hexdigest()


digest = recipe_digest  # the bake's name for it


def kernels_needed(recipe: BakeRecipe, *, cubes: bool, lut: bool, sheen_lut: bool = False,
                   encoder: str = "gpu", bc6h: bool = True
                   ) -> list[tuple[str, str, dict[str, float]]]:
    """The pipelines a bake will use, so the driver compiles them while the HDR loads.

    ``encoder`` is the resolved BC6H encoder: the CPU one needs only the quality kernel;
    ``bc6h=False``: the cubes are only the engine targets' (read back as floats).
    """
    from iblkit.codecs import bc6h_quality

    names: list[str] = []
    if cubes:
        names += [n for n in cube_shaders() if n != "common"]
        if recipe.compress and bc6h:
            names += [*(encoder_shaders() if encoder == "gpu" else ()),
                      *bc6h_quality.SHADERS]
    if lut:
        names += [n for n in lut_shaders() if n != "common"]
    if sheen_lut:
        names += [n for n in sheen_lut_shaders() if n != "common"]
    return [(name, "main", {}) for name in names]


def fallback_fields(recipe: BakeRecipe) -> dict[str, Any]:
    """The grey fallback cubes' key fields: nothing of the source, only how they are stored."""
    from iblkit.ibl.products import FALLBACK_GREY

    fields: dict[str, Any] = {"format_version": FORMAT_VERSION, "grey": FALLBACK_GREY}
    return fields if recipe.zstd is None else {**fields, "zstd": recipe.zstd}


@dataclass(frozen=True)
class ProductKeys:
    """Every cache key of one bake, built here and nowhere else.

    ``source_key`` is the key of the pixels the bake sees (``bake_source.Probe.key``); None
    for the grey fallback, whose cubes (and targets) have keys of their own. Cube keys take
    the resolved BC6H encoder (``kind``): with ``--encoder auto`` it is known only once the
    adapter is. The BRDF and sheen LUTs do not depend on the source.
    """

    recipe: BakeRecipe
    source_key: str | None
    face_size: int

    @property
    def _prefix(self) -> str:
        if self.source_key is None:
            return f"fallback_{digest(fallback_fields(self.recipe))}"
        return self.source_key

    def cube(self, product: str, kind: str) -> str:
        """skybox, irradiance or prefiltered (one digest for the three)."""
        if self.source_key is None:
            return f"{self._prefix}_{product}"
        return f"{self._prefix}_{digest(self.recipe.cube_fields(self.face_size, kind))}_{product}"

    def sheen(self, kind: str) -> str:
        """The Charlie cube: BC6H like the cubemaps, one key per encoder."""
        if self.source_key is None:
            return f"{self._prefix}_sheen"
        return f"{self._prefix}_{digest(self.recipe.sheen_fields(self.face_size, kind))}_sheen"

    @property
    def brdf_lut(self) -> str:
        return f"brdf_lut_{digest(self.recipe.lut_fields())}"

    @property
    def sheen_lut(self) -> str:
        return f"sheen_lut_{digest(self.recipe.sheen_lut_fields())}"

    def lut(self, product: str) -> str:
        """``brdf_lut`` or ``sheen_lut``."""
        return {"brdf_lut": self.brdf_lut, "sheen_lut": self.sheen_lut}[product]

    @property
    def alias_table(self) -> str:
        return f"{self._prefix}_{digest(alias_fields())}_alias_table"

    @property
    def sh(self) -> str:
        from iblkit.ibl.bake_sh import sh_key

        return sh_key(self._prefix)

    def target(self, name: str, version: str, schedule: Any, stem: str) -> str:
        """An engine target's files (``iblkit.targets``): its name and version, the schedule
        its chain was baked at and the file-name stem, beside the source cube's recipe."""
        return f"{self._prefix}_{digest(self.target_fields(name, version, schedule, stem))}_{name}"

    def target_fields(self, name: str, version: str, schedule: Any, stem: str
                      ) -> dict[str, Any]:
        d = {k: v for k, v in self.recipe.cube_fields(self.face_size, "gpu").items()
             if k not in ("compress", "bc6h_quality", "encoder", "prefilter_size",
                          "prefilter_mips")}
        return {**d, "target": name, "target_version": version,
                "specular": [schedule.face_size, list(schedule.roughness)], "stem": stem,
                "fallback": self.source_key is None}
