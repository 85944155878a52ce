"""GPU BC6H (UF16) encoder: host side of ``shaders/bc6h_encode.wgsl``.

The input is a GPU-resident rgba16float texture (2-D, or a 6-layer cube, any mips). Each mip
becomes one storage buffer of 16-byte blocks, row-major per layer with the layers back to
back, which is exactly a KTX2 level. Search strategy and results: docs/bc6h.md.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from iblkit.choices import Bc6hQuality
from iblkit.codecs.bc6h_decode import MODES, header_layout
from iblkit.errors import GpuError, UsageError
from iblkit.gpu.bindings import bind, uniform
from iblkit.gpu.kernels import begin, record_pass, submit_if_owned
from iblkit.gpu.resources import COPY_SRC, STORAGE, buffer_from, read_buffer
from iblkit.gpu.textures import upload

if TYPE_CHECKING:
    from iblkit.gpu.device import GpuContext

#: The kernels this stage dispatches (recipe digests and warm-up lists come from these).
SHADERS = ("bc6h_encode",)
#: ``Params`` of shaders/bc6h_encode.wgsl: block grid, first layer, source mip, settings.
PARAMS = np.dtype([(name, "<u4") for name in (
    "bw", "bh", "out_base", "layer_base", "mip", "one_modes", "two_modes", "parts_kept",
    "fit_iters", "modes_kept", "refine")] + [("exit_err", "<f4"), ("wide_parts", "<u4"),
                                               ("wide_perturb", "<u4")])

#: Search settings of the kernel per quality (its Params uniform; see the kernel's header).
QUALITY: dict[Bc6hQuality, dict[str, float]] = {
    # the best-ranked partition, each job's cheapest-to-quantise mode, no refit
    "fast": {"PARTS_KEPT": 1, "MODES_KEPT": 1, "FIT_ITERS": 1, "REFINE": 0, "EXIT_ERR": 0.01,
             "WIDE_PARTS": 4, "WIDE_PERTURB": 1},
    # the 2 best-ranked partitions, one refit of each job's winner; a wide block tries all
    # 32 (its ranking is unreliable: one half-float ULP moved a synthetic block from 1.11x to
    # 1.89x ispc slow's MSLE with 16 ranked, and NVIDIA's rounding to 1.55x)
    "default": {"PARTS_KEPT": 2, "MODES_KEPT": 1, "FIT_ITERS": 2, "REFINE": 1,
                "EXIT_ERR": 0.003, "WIDE_PARTS": 32, "WIDE_PERTURB": 1},
    # every mode on all 32 partitions
    "best": {"PARTS_KEPT": 32, "MODES_KEPT": 14, "FIT_ITERS": 3, "REFINE": 1, "EXIT_ERR": 0.0,
             "WIDE_PARTS": 32, "WIDE_PERTURB": 2},
}
#: Modes searched (bit k: mode 11 + k, mode 1 + k) unless a setting says otherwise.
_MODES = {"ONE_MODES": 0xF, "TWO_MODES": 0x3FF}
BLOCK_BYTES = 16
_WORKGROUP = 8
_layout_buffers: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def layout_table() -> np.ndarray:
    """(14 * 82,) uint32: per mode and stream bit, endpoint * 48 + channel * 16 + value bit."""
    table = np.full((14, 82), 0xFFFF, dtype=np.uint32)
    for mode in MODES:
        for pos, (e, c, bit) in enumerate(header_layout(mode.code), start=mode.code_bits):
            table[mode.number - 1, pos] = e * 48 + c * 16 + bit
    return table.reshape(-1)


def _layout_buffer(ctx: GpuContext) -> Any:
    buf = _layout_buffers.get(ctx)
    if buf is None:
        buf = buffer_from(ctx, layout_table())
        _layout_buffers[ctx] = buf
    return buf


@dataclass
class Bc6hLevel:
    """One encoded mip: ``buffer`` holds ``layers`` × ⌈w/4⌉·⌈h/4⌉ blocks."""

    mip: int
    width: int
    height: int
    layers: int
    buffer: Any

    @property
    def nbytes(self) -> int:
        return self.layers * ((self.width + 3) // 4) * ((self.height + 3) // 4) * BLOCK_BYTES


@dataclass
class Bc6hResult:
    """The BC6H levels of one texture, in GPU buffers (STORAGE | COPY_SRC), base first."""

    levels: list[Bc6hLevel]
    quality: Bc6hQuality

    def read_levels(self, ctx: GpuContext) -> list[bytes]:
        """Each level's blocks (all layers concatenated, +X..−Z for a cube), base first.

        Call after the encoder that recorded the passes was submitted.
        """
        return [read_buffer(ctx, lv.buffer, lv.nbytes) for lv in self.levels]


def search_settings(quality: Bc6hQuality) -> dict[str, float]:
    """The kernel's search settings for ``quality`` (its Params beyond the block grid): they
    decide the bytes with the kernel's source, so the cube products' cache keys hold them
    (ibl/recipe.py)."""
    return {**_MODES, **QUALITY[quality]}


def search_params(ctx: GpuContext, bw: int, bh: int, layer_base: int, mip: int,
                  quality: Bc6hQuality) -> Any:
    """The kernel's Params uniform: block grid, first layer, source mip, search settings."""
    q = search_settings(quality)
    return uniform(ctx, "bc6h_encode", "params", PARAMS, bw=bw, bh=bh, out_base=0,
                   layer_base=layer_base, mip=mip,
                   **{k.lower(): v for k, v in q.items()})


def _check(ctx: GpuContext, texture: Any, quality: Bc6hQuality) -> None:
    if quality not in QUALITY:
        raise UsageError(f"quality {quality!r}", f"use one of {', '.join(QUALITY)}")
    if texture.format != "rgba16float":
        raise GpuError(f"texture {texture.label or ''}".strip(),
                       f"bc6h input must be rgba16float, not {texture.format}")


def encode_bc6h(
    ctx: GpuContext,
    texture: Any,
    *,
    quality: Bc6hQuality = "default",
    command_encoder: Any = None,
    timer: Any = None,
    mips: Sequence[int] | None = None,
) -> Bc6hResult:
    """Encode mips of an rgba16float texture (all by default) to BC6H UF16 blocks on the GPU.

    With ``command_encoder`` the passes are only recorded into it; otherwise they are submitted and
    waited for. ``timer`` (a PassTimer) times each pass as ``"bc6h"``.
    """
    _check(ctx, texture, quality)
    # one pipeline for every quality and level: the settings and the mip are uniforms, and the
    # source is bound with its whole chain, so lavapipe compiles one variant, not one per
    # quality and another for views that start above mip 0
    pipeline = ctx.pipeline("bc6h_encode")
    layout = _layout_buffer(ctx)
    layers = texture.depth_or_array_layers
    chosen = range(texture.mip_level_count) if mips is None else sorted(set(mips))
    view = texture.create_view(dimension="2d-array", base_mip_level=0,
                               mip_level_count=texture.mip_level_count, base_array_layer=0,
                               array_layer_count=layers)
    command_encoder, owned = begin(ctx, command_encoder)
    levels: list[Bc6hLevel] = []
    for mip in chosen:
        if not 0 <= mip < texture.mip_level_count:
            raise UsageError(f"mip {mip}", f"texture has {texture.mip_level_count} mips")
        w, h = max(1, texture.width >> mip), max(1, texture.height >> mip)
        bw, bh = (w + 3) // 4, (h + 3) // 4
        level = Bc6hLevel(mip, w, h, layers, None)
        level.buffer = ctx.device.create_buffer(size=max(16, level.nbytes),
                                                usage=STORAGE | COPY_SRC)
        layer_bytes = bw * bh * BLOCK_BYTES
        # one dispatch for all layers when the level fits a binding, else one per layer
        groups = [(0, layers)] if level.nbytes <= ctx.max_storage_binding else [
            (z, 1) for z in range(layers)
        ]
        if len(groups) > 1 and (layer_bytes % 256 or layer_bytes > ctx.max_storage_binding):
            raise GpuError(ctx.info.label, f"a {w}x{h} bc6h layer does not fit a storage binding")
        for first, count in groups:
            size = count * layer_bytes
            bg = bind(ctx, pipeline, "bc6h_encode",
                      params=search_params(ctx, bw, bh, first, mip, quality), src=view,
                      layout_table=layout,
                      out=(level.buffer, first * layer_bytes, -(-size // 16) * 16))
            dims = (-(-bw // _WORKGROUP), -(-bh // _WORKGROUP), count)
            record_pass(command_encoder, pipeline, bg, dims, timer=timer, name="bc6h")
        levels.append(level)
    submit_if_owned(ctx, command_encoder, owned, timer)
    return Bc6hResult(levels, quality)


def prime(ctx: GpuContext) -> None:
    """Have the driver compile the encoder now, and wait for it.

    lavapipe compiles a pipeline to machine code at its first dispatch, for a key that
    includes the bound texture's shape class (power-of-two size, layer count, one or more
    mips): one tiny 2-mip cube dispatch gives the code that every bake's (power-of-two,
    6-layer, mip-chained) skybox and prefiltered encodes reuse.
    """
    from iblkit.gpu.resources import wait_idle
    from iblkit.gpu.textures import create_cube

    encode_bc6h(ctx, create_cube(ctx, 8, mips=2, label="bc6h-prime"), quality="fast", mips=[0])
    wait_idle(ctx)


def upload_half(ctx: GpuContext, rgb_half: np.ndarray) -> Any:
    """A 1-mip rgba16float 2-D array texture holding (layers, h, w, 3|4) half data."""
    arr = np.asarray(rgb_half)
    if arr.ndim != 4 or arr.shape[-1] not in (3, 4):
        raise UsageError("bc6h input", f"expected (layers, h, w, 3|4), got {arr.shape}")
    arr = arr.astype(np.float16, copy=False)
    if arr.shape[-1] == 3:
        arr = np.concatenate([arr, np.ones((*arr.shape[:-1], 1), np.float16)], axis=-1)
    return upload(ctx, arr, "rgba16float", label="bc6h-input")


def encode_bc6h_array(ctx: GpuContext, rgb_half: np.ndarray,
                      quality: Bc6hQuality = "default") -> bytes:
    """Upload (layers, h, w, 3|4) half data and return its BC6H blocks, layers back to back."""
    tex = upload_half(ctx, rgb_half)
    return encode_bc6h(ctx, tex, quality=quality).read_levels(ctx)[0]
