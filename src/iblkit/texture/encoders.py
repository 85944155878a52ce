"""Which block encoder a texture gets, and where it runs.

Three things are called "encoder" around textures; they are kept apart by name:

- the **encoder choice** ``TextureOptions.encoder`` (``--encoder``): ``cpu``, ``gpu`` or
  ``auto``, resolved by :func:`resolve_encoder` to a **processor**, ``cpu`` or ``gpu``;
- the **block encoder** (``codecs/encoder.py`` ``BlockEncoder``): the object that turns
  levels into BC blocks, picked by :func:`block_encoder` from the codec, the preset and the
  processor, and recorded in the recipe as ``name@version``;
- the **command encoder** (wgpu's ``GPUCommandEncoder``), which only the GPU block encoders
  use to record their passes (codecs/bc7_gpu.py, bc5_gpu.py, gpu_batch.py).

``cpu`` is the preset's CPU encoder (BC7: ispc-texcomp or etcpak; BC5: quicktex; BC4: iblkit's
refined search over quicktex's and ispc-texcomp's blocks). ``gpu`` is iblkit's WGSL encoders
(codecs/bc7_gpu.py, codecs/bc5_gpu.py, which also encodes BC4); the presets ``fast``,
``default`` and ``best`` pick the GPU search effort, the encoder-specific presets
(``ispc-*``, ``etcpak*``) have no GPU form. ``auto`` takes the GPU encoders on a real GPU and
the CPU ones on a CPU driver (lavapipe): measured on the 2-core VM, the GPU default needs
tens of seconds for a 1024² chain there against about 2 s for ispc-texcomp basic
(docs/textures.md), so nothing makes the GPU path faster on a CPU driver.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from iblkit.choices import ENCODER_CHOICES, Processor
from iblkit.codecs.bc1 import bc1_encoder
from iblkit.codecs.bc4 import Bc4Encoder
from iblkit.codecs.bc5 import BC5_ENCODERS, DEFAULT_BC5
from iblkit.codecs.bc7 import bc7_encoder
from iblkit.codecs.encoder import BlockEncoder
from iblkit.errors import UsageError

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import GpuBatcher

log = logging.getLogger(__name__)

ENCODERS = ENCODER_CHOICES
#: Preset → GPU BC7 quality (codecs.bc7_gpu.GPU_QUALITY).
GPU_PRESETS = {"fast": "fast", "default": "default", "best": "best"}


def real_gpu() -> bool:
    """Whether this process's GPU context is a real GPU (not a CPU driver); False when none
    opens."""
    try:
        from iblkit.gpu import get_context

        return get_context().info.adapter_type != "CPU"
    except Exception as exc:  # no adapter, no driver: the CPU encoders need neither
        log.info("no GPU for texture encoding (%s); using the CPU encoders", exc)
        return False


def resolve_encoder(choice: str, preset: str) -> Processor:
    """The processor (``cpu`` or ``gpu``) an ``--encoder`` choice and a preset run on."""
    if choice not in ENCODERS:
        raise UsageError(f"encoder {choice!r}", f"expected one of {', '.join(ENCODERS)}")
    if choice == "cpu":
        return "cpu"
    if preset not in GPU_PRESETS:
        if choice == "gpu":
            raise UsageError(f"preset {preset!r}",
                             f"has no GPU encoder; use one of {', '.join(GPU_PRESETS)}")
        return "cpu"
    if choice == "gpu":
        from iblkit.gpu import get_context

        get_context()  # fail here, once, with the device's own error
        return "gpu"
    return "gpu" if real_gpu() else "cpu"


def encoder_reason(choice: str, preset: str, processor: Processor, codec: str) -> str:
    """Why a texture got the block encoder it got, in a few words for the table."""
    if codec == "bc1":
        return "BC1 is encoded on the CPU"
    if choice != "auto":
        return "flag"
    if preset not in GPU_PRESETS:
        return f"default: auto, preset {preset} has no GPU form"
    return "default: auto, a real GPU" if processor == "gpu" else "default: auto, no real GPU"


def color_encoder(processor: Processor, preset: str, *, alpha: bool, exact_alpha: bool = True,
                  batcher: GpuBatcher | None = None) -> BlockEncoder:
    """The BC7 block encoder for a processor; a GPU one shares the submissions of
    ``batcher`` (codecs/gpu_batch.py) when given. ``exact_alpha=False``: the alpha policy
    ``ignore`` (texture/alpha.py), opaque blocks need not decode alpha 255."""
    if processor == "gpu":
        from iblkit.codecs.bc7_gpu import GpuBc7Encoder

        return GpuBc7Encoder(GPU_PRESETS[preset], batcher=batcher, exact_alpha=exact_alpha)
    return bc7_encoder(preset, alpha=alpha, exact_alpha=exact_alpha)


def normal_encoder(processor: Processor, batcher: GpuBatcher | None = None) -> BlockEncoder:
    """The BC5 block encoder for a processor (``batcher`` as in :func:`color_encoder`)."""
    if processor == "gpu":
        from iblkit.codecs.bc5_gpu import GpuBc5Encoder

        return GpuBc5Encoder(batcher=batcher)
    return BC5_ENCODERS[DEFAULT_BC5]()


def mask_encoder(processor: Processor, batcher: GpuBatcher | None = None) -> BlockEncoder:
    """The BC4 block encoder for a processor: on the GPU the BC5 kernel's channel search on
    R (``batcher`` as in :func:`color_encoder`), else iblkit's refined CPU search."""
    if processor == "gpu":
        from iblkit.codecs.bc5_gpu import GpuBc4Encoder

        return GpuBc4Encoder(batcher=batcher)
    return Bc4Encoder()


def block_encoder(codec: str, preset: str, processor: Processor = "cpu", *, alpha: bool = False,
                  exact_alpha: bool = True, batcher: GpuBatcher | None = None) -> BlockEncoder:
    """The block encoder for a codec (``bc1``, ``bc4``, ``bc5``, ``bc7``); the processor
    matters for BC7, BC5 and BC4, which have GPU encoders; BC1 is a CPU encoder only."""
    if codec == "bc5":
        return normal_encoder(processor, batcher)
    if codec == "bc4":
        return mask_encoder(processor, batcher)
    if codec == "bc1":
        return bc1_encoder(preset)
    return color_encoder(processor, preset, alpha=alpha, exact_alpha=exact_alpha, batcher=batcher)
