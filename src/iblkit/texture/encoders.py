"""Which block encoder a texture gets: ``encoder`` = ``cpu``, ``gpu`` or ``auto``.

``cpu`` is the preset's CPU encoder (BC7: ispc-texcomp or etcpak; BC5: quicktex). ``gpu`` is
iblkit's WGSL encoders (codecs/bc7_gpu.py, codecs/bc5_gpu.py); the presets ``fast``,
``default`` and ``best`` pick the GPU search effort, the encoder-specific presets
(``ispc-*``, ``etcpak*``) have no GPU form. ``auto`` takes the GPU encoders on a real GPU and
the CPU ones on a CPU driver (lavapipe): measured on the 2-core VM, the GPU default needs
tens of seconds for a 1024² chain there against about 2 s for ispc-texcomp basic
(docs/textures.md), so nothing makes the GPU path faster on a CPU driver.
"""

from __future__ import annotations

import logging
from typing import Any

from iblkit.codecs.bc5 import BC5_ENCODERS, DEFAULT_BC5
from iblkit.codecs.bc7 import bc7_encoder
from iblkit.codecs.encoder import BlockEncoder
from iblkit.errors import UsageError

log = logging.getLogger(__name__)

ENCODERS = ("auto", "cpu", "gpu")
#: Preset → GPU BC7 quality (codecs.bc7_gpu.GPU_QUALITY).
GPU_PRESETS = {"fast": "fast", "default": "default", "best": "best"}


def _real_gpu() -> bool:
    try:
        from iblkit.gpu import get_context

        return get_context().info.adapter_type != "CPU"
    except Exception as exc:  # no adapter, no driver: the CPU encoders need neither
        log.info("no GPU for texture encoding (%s); using the CPU encoders", exc)
        return False


def resolve_encoder(choice: str, preset: str) -> str:
    """``cpu`` or ``gpu`` for an ``--encoder`` choice and a preset."""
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
    return "gpu" if _real_gpu() else "cpu"


def color_encoder(kind: str, preset: str, *, alpha: bool, batcher: Any = None) -> BlockEncoder:
    """The BC7 encoder for a resolved kind (``cpu``/``gpu``); a GPU one shares the
    submissions of ``batcher`` (codecs/gpu_batch.py) when given."""
    if kind == "gpu":
        from iblkit.codecs.bc7_gpu import GpuBc7Encoder

        return GpuBc7Encoder(GPU_PRESETS[preset], batcher=batcher)
    return bc7_encoder(preset, alpha=alpha)


def normal_encoder(kind: str, batcher: Any = None) -> BlockEncoder:
    """The BC5 encoder for a resolved kind (``batcher`` as in :func:`color_encoder`)."""
    if kind == "gpu":
        from iblkit.codecs.bc5_gpu import GpuBc5Encoder

        return GpuBc5Encoder(batcher=batcher)
    return BC5_ENCODERS[DEFAULT_BC5]()
