"""ORM channel packing: R = occlusion, G = roughness, B = metallic, as glTF reads them.

glTF samples ``occlusionTexture`` through R and ``metallicRoughnessTexture`` through G
(roughness) and B (metallic), so one texture can serve both slots. Each input is one channel
of an image (grey, or the red channel by default); a missing input takes the glTF value of an
absent texture, 1 (the material's factor then applies alone), and both roughness and metallic
missing is an error. The packed image is a ``linear`` texture (channels filtered on their own,
BC7_UNORM by default) and is cached like any texture, keyed by the inputs' hashes and channels.
Inputs of different sizes are resampled to the largest one's size as linear data, as
Substance, glTF-Transform and Blender's exporter do (a constant map, often stored 1×1 or 16×16,
is broadcast); the result says which were (``resampled from 16×16``).
"""

from __future__ import annotations

import logging
import re
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from iblkit.cache import Cache, content_hash
from iblkit.codecs.gpu_batch import GpuBatcher
from iblkit.errors import InputError, UsageError
from iblkit.io.ldr import LdrImage, load_ldr
from iblkit.texture import mips, rows
from iblkit.texture.alpha import AlphaUse, resolve_alpha
from iblkit.texture.batch import TextureItem, default_jobs, shared_submissions
from iblkit.texture.encoders import resolve_encoder
from iblkit.texture.gltf import load_gltf
from iblkit.texture.gltf_roles import METALLIC_ROUGHNESS, OCCLUSION, material_maps
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import produce
from iblkit.texture.roles import Role, TextureResult

log = logging.getLogger(__name__)

#: Packed channel order and the file-name words that name each input.
ORM_CHANNELS = ("occlusion", "roughness", "metallic")
CHANNEL_WORDS = {
    "occlusion": {"ao", "occlusion", "ambientocclusion", "occ"},
    "roughness": {"roughness", "rough"},
    "metallic": {"metallic", "metalness", "metal"},
}
_WORD_SPLIT = re.compile(r"[^a-z0-9]+")


@dataclass(frozen=True)
class PackInput:
    """One channel (0 = R, or grey) of one image file."""

    path: Path
    channel: int = 0


Source = PackInput | str | Path | None


def _as_input(src: Source) -> PackInput | None:
    if src is None or isinstance(src, PackInput):
        return src
    return PackInput(Path(src))


def channel_of(filename: str) -> str | None:
    """Which ORM input a file name names (the last recognised word wins), or None."""
    words = [w for w in _WORD_SPLIT.split(Path(filename).stem.lower()) if w]
    joined = "".join(words)
    for word in reversed(words):
        for channel, names in CHANNEL_WORDS.items():
            if word in names:
                return channel
    return "occlusion" if "ambientocclusion" in joined else None


def orm_name(filename: str) -> str:
    """Output stem of a pack: the file's stem without its channel words, plus ``_orm``."""
    words = [w for w in _WORD_SPLIT.split(Path(filename).stem) if w]
    known = set().union(*CHANNEL_WORDS.values()) | {"ambient"}
    kept = [w for w in words if w.lower() not in known]
    return "_".join([*kept, "orm"])


def _checked(img: LdrImage, channel: int) -> LdrImage:
    if channel >= img.pixels.shape[2]:
        raise InputError(img.path, f"has {img.pixels.shape[2]} channel(s), channel {channel} "
                                   "was asked")
    return img


def _unit(px: np.ndarray) -> np.ndarray:
    """A channel's values as float64 in [0, 1]."""
    peak = 65535.0 if px.dtype == np.uint16 else 255.0
    return px.astype(np.float64) / peak


def _constant(plane: np.ndarray) -> bool:
    first = plane.flat[0]
    return not any(np.any(plane[a:b] != first) for a, b in rows.bands(*plane.shape))


def _fill_channel(out: np.ndarray, c: int, plane: np.ndarray, peak: int) -> None:
    """``out[..., c]``: one input channel at the output's size and depth. Same size: its
    values (float64) scaled to ``peak``; constant: broadcast at no cost; else resampled as
    linear data (texture/mips.py's filters: Mitchell down, Catmull-Rom up, clipped to
    [0, 1]) in float32, a band of rows at a time."""
    h, w = out.shape[:2]
    if plane.shape == (h, w):
        for a, b in rows.bands(h, w):
            out[a:b, :, c] = np.round(_unit(plane[a:b]) * peak)
        return
    if _constant(plane):
        out[..., c] = np.round(_unit(plane.flat[0]) * peak)
        return

    def values(band: np.ndarray) -> np.ndarray:
        return _unit(band).astype(np.float32)[..., None]

    fitted = mips.resampled(rows.PixelRows(plane, values, 1), w, h,
                            post=lambda x: np.clip(x, 0.0, 1.0))
    for a, b in rows.bands(h, w):
        out[a:b, :, c] = np.round(fitted.get(a, b)[..., 0] * peak)


def _same_aspect(small: tuple[int, int], large: tuple[int, int]) -> bool:
    """Whether a (height, width) fits another's aspect ratio to within one of its texels."""
    (hs, ws), (hl, wl) = small, large
    return abs(ws * hl - hs * wl) <= min(hl, wl)


def packed_image(inputs: dict[str, PackInput | None],
                 label: Path) -> tuple[LdrImage, dict[str, list[int]]]:
    """Load the inputs and stack them as R, G, B (16-bit when any input is 16-bit), and the
    inputs resampled to the largest one's size: ``{channel: [width, height]}`` as they came.
    Sizes whose aspect ratios disagree are an InputError naming both files; a constant
    input fits any size. Only the inputs and the packed pixels are held whole."""
    given = {k: v for k, v in inputs.items() if v is not None}
    loaded = {k: load_ldr(v.path) for k, v in given.items()}
    planes = {k: _checked(loaded[k], given[k].channel).pixels[..., given[k].channel]
              for k in loaded}
    big = max(planes, key=lambda k: planes[k].size)  # the first of the largest
    shape = planes[big].shape
    resampled: dict[str, list[int]] = {}
    for key, plane in planes.items():
        if plane.shape == shape:
            continue
        if not _constant(plane) and not _same_aspect(plane.shape, shape):
            (h, w), (ih, iw) = shape, plane.shape
            raise InputError(f"{given[big].path} and {given[key].path}",
                             f"ORM inputs' aspect ratios differ: {w}x{h} and {iw}x{ih}")
        resampled[key] = [plane.shape[1], plane.shape[0]]
    for key, (w, h) in resampled.items():
        log.info("pack orm: %s resampled from %dx%d to %dx%d", given[key].path, w, h,
                 shape[1], shape[0])
    wide = any(img.pixels.dtype == np.uint16 for img in loaded.values())
    peak = 65535 if wide else 255
    pixels = np.empty((*shape, len(ORM_CHANNELS)), np.uint16 if wide else np.uint8)
    for c, key in enumerate(ORM_CHANNELS):
        if key in planes:
            _fill_channel(pixels, c, planes[key], peak)
        else:
            pixels[..., c] = peak  # the glTF value of an absent map: 1
    img = LdrImage(pixels=pixels, bit_depth=16 if wide else 8, path=label, has_alpha=False,
                   srgb_hint=False)
    return img, resampled


def pack_orm(
    occlusion: Source = None,
    roughness: Source = None,
    metallic: Source = None,
    options: TextureOptions | None = None,
    *,
    output_dir: str | Path | None = None,
    name: str | None = None,
    cache: Cache | None = None,
    use_cache: bool = True,
    label: str | None = None,
    batcher: GpuBatcher | None = None,
    alpha_use: AlphaUse | None = None,
) -> TextureResult:
    """Pack separate occlusion / roughness / metallic maps into one ORM texture.

    Each source is a path (grey or red channel) or a :class:`PackInput` naming the channel.
    The output is ``output_dir/<name>.ktx2`` (default name: the first input's stem without
    its channel word, plus ``_orm``), else the cache entry. ``options``: the settings, a
    :class:`TextureOptions` or None, as in ``process_texture`` (``normal_y`` does not apply;
    ``batcher``: GPU submissions shared with other textures; ``alpha_use``: what the
    materials say about the pack's alpha, which it does not have: glTF packs ignore it).
    """
    t0 = time.perf_counter()
    inputs = {
        "occlusion": _as_input(occlusion),
        "roughness": _as_input(roughness),
        "metallic": _as_input(metallic),
    }
    if inputs["roughness"] is None and inputs["metallic"] is None:
        raise UsageError("pack orm", "needs a roughness or a metallic map; both are missing")
    # normal_y changes nothing for a linear texture: the default keeps one cache entry
    opts = replace(TextureOptions.given(options), normal_y="keep")
    opts.check(Role.LINEAR.value)
    processor = resolve_encoder(opts.encoder, opts.preset)
    given = [v for v in inputs.values() if v is not None]
    for src in given:
        if not src.path.is_file():
            raise InputError(src.path, "no such file")
    from iblkit.io.memory import check_orm  # all inputs together, from their headers

    need = check_orm([src.path for src in given])
    for key, src in inputs.items():
        if src is None and key != "occlusion":
            log.warning("pack orm: no %s map, channel set to 1 (the glTF default)", key)
    # the pack's identity: every input's bytes and channel, in channel order
    parts = [f"{k}:{content_hash(v.path)}:{v.channel}" if v else f"{k}:1" for k, v in
             inputs.items()]
    source_hash = content_hash(("orm|" + "|".join(parts)).encode())
    stem = name or orm_name(given[0].path.name)
    out_path = Path(output_dir) / f"{stem}.ktx2" if output_dir is not None else None
    shown = label or " + ".join(str(v.path) for v in given)

    def load() -> tuple[LdrImage, dict[str, object]]:
        img, resampled = packed_image(inputs, Path(shown))
        return img, ({"resampled": resampled} if resampled else {})

    return produce(load, source_hash, Role.LINEAR, opts, processor, out_path=out_path,
                   shown=shown, cache=cache, use_cache=use_cache, t0=t0, batcher=batcher,
                   alpha=resolve_alpha(opts.alpha, alpha_use), need=need.bytes)


def inputs_by_name(files: list[Path]) -> dict[str, Path]:
    """Assign files to ORM inputs by their names; an unknown or repeated one is a UsageError."""
    out: dict[str, Path] = {}
    for f in files:
        channel = channel_of(f.name)
        if channel is None:
            raise UsageError(f, "pack orm: the name says neither occlusion/ao, roughness nor "
                             "metallic")
        if channel in out:
            raise UsageError(f, f"pack orm: a second {channel} map (first: {out[channel]})")
        out[channel] = f
    return out


# --- batches: folders and glTF assets ------------------------------------------------------


@dataclass(frozen=True)
class PackJob:
    """One ORM texture to build in a batch: output stem and its inputs."""

    name: str
    inputs: dict[str, PackInput | None]
    label: str | None = None
    alpha: AlphaUse | None = None  # what the glTF materials say (None: a folder's pack)


def folder_packs(items: list[TextureItem]) -> tuple[list[PackJob], list[TextureItem]]:
    """Group a folder's mask maps by name (``rock_ao``, ``rock_roughness`` ... → ``rock_orm``).
    Groups with a roughness or metallic map become packs; the rest stay as they were."""
    groups: dict[str, dict[str, TextureItem]] = {}
    for it in items:
        channel = channel_of(it.path.name) if it.role is Role.MASK else None
        if channel is not None:
            groups.setdefault(orm_name(it.path.name), {}).setdefault(channel, it)
    jobs, used = [], set()
    for stem, found in groups.items():
        if "roughness" not in found and "metallic" not in found:
            continue
        jobs.append(PackJob(stem, {c: PackInput(found[c].path) if c in found else None
                                   for c in ORM_CHANNELS}))
        used.update(id(it) for it in found.values())
    return jobs, [it for it in items if id(it) not in used]


def _safe_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "material"


def gltf_packs(path: Path, items: list[TextureItem]) -> tuple[list[PackJob], list[TextureItem]]:
    """ORM packs for the materials of a glTF asset whose occlusion and metallicRoughness are
    different images: R from occlusion's R, G and B from metallicRoughness. Items whose every
    use is covered by a pack are dropped; the others stay."""
    doc, _ = load_gltf(path)
    by_image = {it.image_index: it for it in items if it.image_index is not None}
    uses: dict[int, set[tuple[int, str]]] = {}
    for mat in material_maps(doc):
        for slot, image in mat.slots.items():
            uses.setdefault(image, set()).add((mat.index, slot))
    jobs: dict[tuple[int, int], PackJob] = {}
    covered: set[tuple[int, str]] = set()
    for mat in material_maps(doc):
        occ, mr = mat.slots.get(OCCLUSION), mat.slots.get(METALLIC_ROUGHNESS)
        if occ is None or mr is None or occ == mr or occ not in by_image or mr not in by_image:
            continue
        covered.update({(mat.index, OCCLUSION), (mat.index, METALLIC_ROUGHNESS)})
        if (occ, mr) not in jobs:
            mr_path = by_image[mr].path
            jobs[(occ, mr)] = PackJob(
                f"{_safe_stem(mat.name)}_orm",
                {"occlusion": PackInput(by_image[occ].path, 0),
                 "roughness": PackInput(mr_path, 1), "metallic": PackInput(mr_path, 2)},
                f"{path}#materials[{mat.index}] orm",
                # occlusion and metallicRoughness read R, G, B: the pack's alpha is nobody's
                AlphaUse("ignore", (), "glTF: no material reads its alpha"),
            )
    rest = [it for it in items
            if it.image_index is None or not uses.get(it.image_index, set()) <= covered]
    return list(jobs.values()), rest


def run_packs(
    jobs: list[PackJob], workers: int | None = None, options: TextureOptions | None = None,
    *, output_dir: str | Path | None = None, cache: Cache | None = None,
    use_cache: bool = True, gpu_batch: GpuBatcher | bool = True,
) -> list[TextureResult]:
    """``pack_orm`` for each job with the batch's ``options``, several at a time as in
    ``process_textures`` (same ``workers`` default and ``gpu_batch``: on the GPU the packs
    share submissions). Results in job order; the first failure is raised once the running
    packs have finished."""
    opts = TextureOptions.given(options)
    names = [job.name for job in jobs]
    count = workers or default_jobs()
    with shared_submissions(gpu_batch, opts.encoder, opts.preset) as batcher:

        def run_one(i: int) -> TextureResult:
            job = jobs[i]
            name = job.name if names.count(job.name) == 1 else f"{job.name}_{i}"
            return pack_orm(**job.inputs, options=opts, output_dir=output_dir,  # type: ignore[arg-type]
                            name=name, cache=cache, use_cache=use_cache, label=job.label,
                            batcher=batcher, alpha_use=job.alpha)

        with ThreadPoolExecutor(max_workers=max(1, min(count, len(jobs) or 1))) as pool:
            futures = [pool.submit(run_one, i) for i in range(len(jobs))]
            return [f.result() for f in futures]
