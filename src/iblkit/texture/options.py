"""The settings of a texture, as one frozen object from the command line to the encoders.

:class:`TextureOptions` is what ``iblkit texture``/``textures``/``batch`` build from their
flags and what :func:`~iblkit.texture.process.process_texture`,
:func:`~iblkit.texture.pack.pack_orm` and :func:`~iblkit.texture.batch.process_textures`
take (``options=``, None for the defaults), the only way they take settings, as
``bake(..., recipe=BakeRecipe(...))`` takes the IBL ones. A variation is a new object:
``TextureOptions(preset="fast")`` or ``dataclasses.replace(opts, preset="fast")``.
Everything here is a setting a user chooses; where a texture goes (output folder, cache) and
how the work is shared (jobs, GPU batcher) are not.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

from iblkit.choices import (
    ALPHA_POLICIES,
    ENCODER_CHOICES,
    NORMAL_Y_CHOICES,
    AlphaPolicy,
    EncoderChoice,
    NormalY,
)
from iblkit.codecs.bc7 import BC7_PRESETS
from iblkit.errors import UsageError
from iblkit.io.ktx2 import ZSTD_LEVELS
from iblkit.texture.formats import FORMAT_CHOICES, encoding_for

PRESETS = tuple(BC7_PRESETS)


@dataclass(frozen=True)
class TextureOptions:
    """How textures are encoded.

    - ``preset``: BC7 effort, a key of ``BC7_PRESETS`` (``fast``, ``default``, ``best``, or
      an encoder-specific one such as ``ispc-basic``).
    - ``normal_y``: ``keep``, or ``flip`` for DirectX-style normal maps.
    - ``format``: one of ``FORMAT_CHOICES`` (``auto``: the role's default).
    - ``max_size``: cap on the largest side of the base level (>= 4), or None.
    - ``mips``: False writes the base level only.
    - ``zstd``: zstd level 1..22 for the levels, or None.
    - ``encoder``: where the block encoders run, ``cpu``, ``gpu`` or ``auto`` (GPU on a real
      GPU; resolved per texture by :func:`iblkit.texture.encoders.resolve_encoder`).
    - ``alpha``: ``keep`` or ``ignore`` for every texture (texture/alpha.py), or None: a
      glTF material decides, else ``keep``.
    """

    preset: str = "default"
    normal_y: NormalY = "keep"
    format: str = "auto"
    max_size: int | None = None
    mips: bool = True
    zstd: int | None = None
    encoder: EncoderChoice = "auto"
    alpha: AlphaPolicy | None = None

    @classmethod
    def given(cls, options: TextureOptions | None) -> TextureOptions:
        """The ``options`` argument of the public functions: itself, or the defaults for
        None; anything else (a mapping, say) is a UsageError."""
        if options is None:
            return cls()
        if not isinstance(options, TextureOptions):
            raise UsageError(f"options {options!r}", "expected a TextureOptions")
        return options

    @classmethod
    def of(cls, value: TextureOptions | Mapping[str, object] | None) -> TextureOptions:
        """``value`` as options: itself, the defaults for None, or built from a mapping of
        settings (an unknown name is a UsageError)."""
        if value is None:
            return cls()
        if isinstance(value, TextureOptions):
            return value
        unknown = sorted(set(value) - set(SETTINGS))
        if unknown:
            raise UsageError(f"texture options {', '.join(unknown)}",
                             f"unknown; expected some of {', '.join(SETTINGS)}")
        return cls(**value)  # type: ignore[arg-type]

    def check(self, role: str | None = None) -> None:
        """UsageError for any setting out of range; with ``role`` (a ``Role`` value), also for
        a format that role cannot take."""
        if self.preset not in PRESETS:
            raise UsageError(f"preset {self.preset!r}",
                             f"unknown preset; expected one of {PRESETS}")
        if self.normal_y not in NORMAL_Y_CHOICES:
            raise UsageError(f"normal_y {self.normal_y!r}", "expected 'keep' or 'flip'")
        if self.format not in FORMAT_CHOICES:
            raise UsageError(f"format {self.format!r}",
                             f"unknown format; expected one of {FORMAT_CHOICES}")
        if role is not None:
            encoding_for(role, self.format)
        check_zstd(self.zstd)
        size = self.max_size
        if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 4):
            raise UsageError(f"max size {size!r}", "expected an integer of at least 4")
        if not isinstance(self.mips, bool):
            raise UsageError(f"mips {self.mips!r}", "expected True or False")
        if self.alpha is not None and self.alpha not in ALPHA_POLICIES:
            raise UsageError(f"alpha {self.alpha!r}", "expected 'keep' or 'ignore'")
        if self.encoder not in ENCODER_CHOICES:
            raise UsageError(f"encoder {self.encoder!r}",
                             f"expected one of {', '.join(ENCODER_CHOICES)}")


def check_zstd(zstd: int | None) -> None:
    """``None`` (no supercompression) or a zstd level 1..22; anything else is a UsageError."""
    if zstd is not None and (isinstance(zstd, bool) or zstd not in ZSTD_LEVELS):
        raise UsageError(f"zstd level {zstd!r}", "expected an integer from 1 to 22")


#: The names of the settings, for the batch spec's and manifest's mappings and the command line.
SETTINGS = tuple(f.name for f in fields(TextureOptions))
