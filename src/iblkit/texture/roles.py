"""What a texture is (its role) and what processing it gave (its result)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

from iblkit.errors import UsageError
from iblkit.texture.formats import encoding_for


class Role(str, Enum):
    """How a texture's values are interpreted; decides filtering and the GPU format."""

    COLOR = "color"
    LINEAR = "linear"
    MASK = "mask"  # one channel of linear data (roughness, metallic, occlusion, height ...)
    NORMAL = "normal"


#: The default format and cache suffix of each role (``--format`` may choose another).
ROLE_FORMAT = {r: encoding_for(r.value).vk_format for r in Role}
ROLE_SUFFIX = {r: encoding_for(r.value).suffix for r in Role}


def as_role(role: Role | str) -> Role:
    """Parse a role name; an unknown one is a UsageError."""
    try:
        return Role(role)
    except ValueError:
        names = ", ".join(r.value for r in Role)
        raise UsageError(f"role {role!r}", f"unknown role; expected one of {names}") from None


@dataclass
class TextureResult:
    """What one processed texture produced (``source`` is the path, or a label for embedded
    glTF images)."""

    source: str
    role: str
    output: Path
    vk_format: str
    width: int
    height: int
    levels: int
    bytes: int
    quality: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    cache_hit: bool = False
    #: "none" or "zstd"; with zstd, ``zstd_ratio`` is raw level bytes over stored level bytes
    supercompression: str = "none"
    zstd_ratio: float | None = None
    encoder: str = ""  # the block encoder that wrote the file (name@version)
    #: what was done to the source on the way, e.g. ``metallic resampled from 16×16``
    notes: list[str] = field(default_factory=list)
    #: why this block encoder: ``flag`` (``--encoder cpu``/``gpu``), or what ``auto`` found
    encoder_reason: str = ""
    #: the alpha policy (texture/alpha.py; "" for masks and normals, which have no alpha) and
    #: why: ``default``, ``flag`` (``--alpha``) or the glTF material mode
    alpha: str = ""
    alpha_reason: str = ""
    #: milliseconds per pipeline stage (``lookup``, ``memory wait`` when it waited for room,
    #: ``load``, ``levels``, ``encode``, ``pipelines`` when the GPU encode waited for its
    #: pipelines' compile, ``quality``, ``write``; each without the stages inside it): wall
    #: time, and the CPU time of the thread that ran it (the host's share: a GPU encode's wait
    #: costs none)
    stages_ms: dict[str, float] = field(default_factory=dict)
    stages_cpu_ms: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (``inf`` PSNR becomes ``None``)."""
        d = asdict(self)
        d["output"] = str(self.output)
        d["quality"] = json_safe(self.quality)
        return d


def json_safe(quality: dict[str, float]) -> dict[str, float | None]:
    """Replace non-finite figures by ``None`` so that strict JSON can carry them."""
    return {k: (v if np.isfinite(v) else None) for k, v in quality.items()}
