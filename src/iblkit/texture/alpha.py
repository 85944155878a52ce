"""What a texture's alpha channel is for, and so how exactly it is encoded.

- ``keep`` (the default for files without material information): today's exact-alpha
  encoding, where opaque source texels decode to exactly 255 (codecs/bc7.py); with the
  alpha cut-offs of glTF MASK materials, every texel of every level also decodes on the
  same side of each cut-off as the level fed to the encoder (``alpha >= alphaCutoff``).
- ``ignore``: the renderer never reads alpha (a glTF OPAQUE material), so the colour is
  filtered without alpha weights, the encoder may spend alpha's bits on RGB (ispc-texcomp's
  mode 6 with alpha 254 included), and the file says so: KTX2 key ``iblkit.alpha``,
  value ``ignored``.

For glTF assets the materials decide (:func:`gltf_alpha_uses`): only the base colour's alpha
is read by a core material, and only by MASK and BLEND ones, so an image whose alpha no MASK
or BLEND base colour reads is ``ignore``d. A texture that any extension references keeps its
alpha (extensions such as KHR_materials_specular read alpha channels). ``--alpha`` overrides
the materials.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import imagecodecs
import numpy as np

from iblkit.choices import ALPHA_POLICIES, AlphaPolicy
from iblkit.codecs.bc7 import blocks_to_strip, to_blocks
from iblkit.codecs.encoder import BlockEncoder, pad_to_blocks
from iblkit.errors import UsageError

ALPHA_KEY = "iblkit.alpha"
ALPHA_IGNORED = b"ignored"
#: Roles whose textures carry an alpha channel (BC7); masks (BC4) and normals (BC5) have none.
ALPHA_ROLES = ("color", "linear")


@dataclass(frozen=True)
class AlphaUse:
    """One texture's alpha policy, the MASK cut-offs to keep (sorted; alpha in 0..1 is
    compared with them) and why."""

    policy: AlphaPolicy = "keep"
    cutoffs: tuple[float, ...] = ()
    reason: str = "default"

    def __post_init__(self) -> None:
        if self.policy not in ALPHA_POLICIES:
            raise UsageError(f"alpha {self.policy!r}", "expected 'keep' or 'ignore'")
        for c in self.cutoffs:
            if isinstance(c, bool) or not isinstance(c, (int, float)) or not 0 <= c < math.inf:
                raise UsageError(f"alpha cutoff {c!r}", "expected a number of at least 0")


def resolve_alpha(setting: AlphaPolicy | None, material: AlphaUse | None) -> AlphaUse:
    """The alpha use of one texture: the ``--alpha`` flag when given (a MASK material's
    cut-offs still kept under ``keep``), else the material's, else ``keep`` by default."""
    if setting is not None:
        if setting not in ALPHA_POLICIES:
            raise UsageError(f"alpha {setting!r}", "expected 'keep' or 'ignore'")
        cutoffs = material.cutoffs if material is not None and setting == "keep" else ()
        return AlphaUse(setting, cutoffs, "flag")
    return material if material is not None else AlphaUse()


def cutoff_levels(cutoffs: tuple[float, ...]) -> tuple[int, ...]:
    """Each cut-off as the least uint8 alpha a renderer counts as opaque (a / 255 >= c)."""
    return tuple(next((a for a in range(256) if a / 255 >= c), 256) for c in cutoffs)


# --- glTF materials -------------------------------------------------------------------------

_CORE_SLOTS = ("baseColorTexture", "metallicRoughnessTexture", "normalTexture",
               "occlusionTexture", "emissiveTexture")
_MODES = ("OPAQUE", "MASK", "BLEND")


def _texture_refs(value: object, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], int]]:
    """Every ``{"index": t}`` texture reference under ``value``, with the keys leading to it."""
    out = []
    if isinstance(value, dict):
        if path and path[-1].endswith("Texture") and isinstance(value.get("index"), int):
            out.append((path, value["index"]))
        for key, item in value.items():
            out += _texture_refs(item, (*path, str(key)))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out += _texture_refs(item, (*path, str(i)))
    return out


def gltf_alpha_uses(doc: dict) -> dict[int, AlphaUse]:
    """images[] index → its alpha use, from the materials that sample it (glTF 2.0 §3.9.4:
    OPAQUE ignores alpha, MASK compares it with ``alphaCutoff`` (default 0.5), BLEND blends
    with it; only ``baseColorTexture`` gives a core material its alpha)."""
    textures = doc.get("textures", [])
    reads: dict[int, set[str]] = {}  # image → the alpha modes of the base colours reading it
    cutoffs: dict[int, set[float]] = {}
    used: set[int] = set()
    extension: set[int] = set()
    for material in doc.get("materials", []):
        if not isinstance(material, dict):
            continue
        mode = material.get("alphaMode", "OPAQUE")
        for path, t in _texture_refs(material):
            if not 0 <= t < len(textures) or not isinstance(textures[t], dict):
                continue
            image = textures[t].get("source")
            if not isinstance(image, int):
                continue
            used.add(image)
            core = path[-1] in _CORE_SLOTS and path[:-1] in ((), ("pbrMetallicRoughness",))
            if not core:
                extension.add(image)
            elif path[-1] == "baseColorTexture":
                reads.setdefault(image, set()).add(mode)
                if mode == "MASK":
                    cutoffs.setdefault(image, set()).add(float(material.get("alphaCutoff", 0.5)))
    out = {}
    for image in used:
        modes = reads.get(image, set())
        if image in extension:
            out[image] = AlphaUse("keep", (), "glTF extension")
        elif modes <= {"OPAQUE"}:
            out[image] = AlphaUse("ignore", (), "glTF OPAQUE" if modes else
                                  "glTF: no material reads its alpha")
        else:
            cut = tuple(sorted(cutoffs.get(image, ())))
            words = "+".join(m for m in _MODES if m in modes)
            if cut:
                words += " cutoff " + ", ".join(f"{c:g}" for c in cut)
            out[image] = AlphaUse("keep", cut, f"glTF {words}")
    return out


def texture_alpha_use(uses: dict[int, AlphaUse], image: int | None,
                      role: str) -> AlphaUse | None:
    """The alpha use of one (image, role) entry of an asset: the base colour's for ``color``;
    any other role's alpha no core slot reads (``ignore``) unless an extension uses the
    image. None for an image no material uses."""
    use = uses.get(image) if image is not None else None
    if use is None or role == "color" or use.reason == "glTF extension":
        return use
    return AlphaUse("ignore", (), "glTF: no material reads its alpha")


# --- keeping MASK decisions -----------------------------------------------------------------

#: How far (in 8-bit steps) the alpha of a block whose decisions flipped is pushed away from
#: the cut-offs before it is encoded again; the last step makes it two-valued per interval,
#: which BC7 stores exactly.
_MARGINS = (2, 4, 8, 16, 32, 64, 256)


def _decisions(alpha: np.ndarray, levels: tuple[int, ...]) -> np.ndarray:
    """For each texel, on which side of each cut-off level its alpha lies (bit k: >= k-th)."""
    out = np.zeros(alpha.shape, np.int32)
    for k, t in enumerate(levels):
        out |= (alpha >= t).astype(np.int32) << k
    return out


def _pushed(alpha: np.ndarray, levels: tuple[int, ...], margin: int) -> np.ndarray:
    """Alpha moved at least ``margin`` steps away from every cut-off, each texel within the
    interval between cut-offs it lies in (towards 0 or 255 where the interval ends there)."""
    edges = sorted(set(levels) - {0, 256})
    a = alpha.astype(np.int32)
    out = a.copy()
    bounds = [0, *edges, 256]
    for lo, hi in itertools.pairwise(bounds):  # the interval [lo, hi - 1]
        inside = (a >= lo) & (a < hi)
        low = lo + margin if lo > 0 else 0
        high = hi - 1 - margin if hi < 256 else 255
        if low > high:  # too narrow: its end at 0 or 255, else its middle
            low = high = 0 if lo == 0 else (255 if hi == 256 else (lo + hi - 1) // 2)
        out[inside] = np.clip(a[inside], low, high)
    return out.astype(np.uint8)


def keep_cutoffs(encoder: BlockEncoder, levels: list[np.ndarray], blocks: list[bytes],
                 cutoffs: tuple[float, ...]) -> tuple[list[bytes], int]:
    """BC7 ``blocks`` of ``levels`` where every texel decodes on the same side of every
    cut-off as its level says (``alpha >= cutoff`` as a renderer tests it): blocks where a
    decision flips are encoded again with their alpha pushed away from the cut-offs, further
    each round, until none flips. Returns the blocks and how many blocks were re-encoded.
    The flipped blocks are found a band of block rows at a time (no whole-level copies)."""
    thresholds = cutoff_levels(cutoffs)
    out, count = [], 0
    for lv, data in zip(levels, blocks, strict=True):
        enc = np.frombuffer(data, np.uint8).reshape(-1, 16).copy()
        rows, texels, want = _flipped(pad_to_blocks(lv), enc, thresholds)
        count += len(rows)
        for margin in _MARGINS:
            if len(rows) == 0:
                break
            t = texels.copy()
            t[..., 3] = _pushed(t[..., 3], thresholds, margin)
            again = np.frombuffer(encoder.encode(blocks_to_strip(t)), np.uint8).reshape(-1, 16)
            got = to_blocks(imagecodecs.bcn_decode(again.tobytes(), 7, shape=(4, 4 * len(t), 4)))
            fine = np.all(_decisions(got[..., 3], thresholds) == want, axis=1)
            enc[rows[fine]] = again[fine]
            rows, texels, want = rows[~fine], texels[~fine], want[~fine]
        if len(rows):  # never a file with a wrong cut-out: a bug in the encoder or here
            raise RuntimeError(f"{encoder.name}: {len(rows)} block(s) cross an alpha cut-off")
        out.append(enc.tobytes())
    return out, count


#: Block rows examined at a time by :func:`_flipped`.
_BAND_BLOCK_ROWS = 16


def _flipped(padded: np.ndarray, enc: np.ndarray, thresholds: tuple[int, ...]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The blocks of a block-aligned level whose decoded alpha (``enc``, its blocks) flips a
    cut-off decision: their indices, source texels (N, 16, 4) and wanted decisions."""
    h, w = padded.shape[:2]
    per_row = w // 4
    found: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for by in range(0, h // 4, _BAND_BLOCK_ROWS):
        n = min(_BAND_BLOCK_ROWS, h // 4 - by)
        first = by * per_row
        texels = to_blocks(padded[4 * by : 4 * (by + n)])
        want = _decisions(texels[..., 3], thresholds)
        band = enc[first : first + n * per_row].tobytes()
        dec = to_blocks(imagecodecs.bcn_decode(band, 7, shape=(4 * n, w, 4)))
        bad = np.flatnonzero(np.any(_decisions(dec[..., 3], thresholds) != want, axis=1))
        found.append((first + bad, texels[bad], want[bad]))
    rows, texels, want = (np.concatenate(parts) for parts in zip(*found, strict=True))
    return rows, texels, want
