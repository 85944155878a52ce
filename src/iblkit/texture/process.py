"""One material texture: role → mip chain → BC7/BC5 blocks → KTX2, cached by content hash.

The pipeline's parts each have a module: the settings (``options.py``), roles and results
(``roles.py``), the recipe and cache key (``recipe.py``), the levels per role (``levels.py``),
the encode and its quality (``build.py``), the KTX2 key/values (``keyvalues.py``). This module
is the cached write: look the recipe's key up, else build, write the cache entry and the
output atomically.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from iblkit.atomic import atomic_write_bytes
from iblkit.cache import Cache, content_hash, recipe_digest
from iblkit.choices import Processor
from iblkit.errors import FormatError, InputError
from iblkit.io import memory
from iblkit.io.ktx2 import Ktx2Texture, encode_ktx2
from iblkit.io.ldr import LdrImage, load_ldr
from iblkit.names import safe_stem
from iblkit.texture.alpha import ALPHA_IGNORED, ALPHA_KEY, ALPHA_ROLES, AlphaUse, resolve_alpha
from iblkit.texture.build import build_texture
from iblkit.texture.encoders import encoder_reason, resolve_encoder
from iblkit.texture.formats import FORMAT_CHOICES, encoding_for
from iblkit.texture.keyvalues import (
    QUALITY_KEY,
    RECIPE_KEY,
    kv_json,
    result_from_file,
    source_notes,
    supercompression,
)
from iblkit.texture.options import TextureOptions
from iblkit.texture.recipe import CACHE_CATEGORY, cache_key, recipe
from iblkit.texture.roles import Role, TextureResult, as_role, json_safe
from iblkit.timing import StageClock

if TYPE_CHECKING:
    from iblkit.codecs.gpu_batch import GpuBatcher

__all__ = ["FORMAT_CHOICES", "Role", "TextureOptions", "TextureResult", "process_texture"]

log = logging.getLogger(__name__)


def process_texture(
    path: str | Path,
    role: Role | str,
    options: TextureOptions | None = None,
    *,
    output_dir: str | Path | None = None,
    cache: Cache | None = None,
    use_cache: bool = True,
    name: str | None = None,
    label: str | None = None,
    source_hash: str | None = None,
    batcher: GpuBatcher | None = None,
    alpha_use: AlphaUse | None = None,
) -> TextureResult:
    """Process one texture file into a KTX2 file with a full mip chain.

    ``options`` are the encoding settings (:class:`TextureOptions`; None: the defaults),
    the only place they are given: for a variation pass ``TextureOptions(preset="fast")`` or
    ``dataclasses.replace(opts, preset="fast")``.
    The output is ``output_dir/<name or stem>.ktx2`` when ``output_dir`` is given, else the
    cache entry itself. ``use_cache=False`` skips the lookup and, when an ``output_dir`` is
    given, leaves the cache untouched. ``label`` replaces the path in the result (embedded
    glTF images); ``source_hash`` saves hashing the file again when the caller already did.
    The result's ``encoder`` and the file's recipe name the block encoder that ran.
    ``batcher`` (codecs/gpu_batch.py): GPU submissions shared with other textures
    (``process_textures`` passes one; the bytes do not change). ``alpha_use``: what the
    texture's material says about its alpha (texture/alpha.py; a setting ``alpha`` given in
    the options overrides it).
    """
    t0 = time.perf_counter()
    src = Path(path)
    role = as_role(role)
    opts = TextureOptions.given(options)
    opts.check(role.value)
    processor = resolve_encoder(opts.encoder, opts.preset)
    use = resolve_alpha(opts.alpha, alpha_use)
    if not src.is_file():
        raise InputError(src, "is a directory, not a file" if src.is_dir() else "no such file")
    from iblkit.io.memory import check_texture  # the pipeline's peak, from the header

    need = check_texture(src, role.value, opts.format)
    stem = safe_stem(name or src.stem)  # names may come from untrusted assets
    out_path = Path(output_dir) / f"{stem}.ktx2" if output_dir is not None else None
    return produce(
        lambda: (load_ldr(src), {}), source_hash or content_hash(src), role, opts, processor,
        out_path=out_path, shown=label or str(src), cache=cache, use_cache=use_cache, t0=t0,
        batcher=batcher, alpha=use, need=need.bytes,
    )


#: What a texture source gives on a cache miss: the image, and facts about how it was made
#: that go into the file's recipe entry beside ``source_size`` (not into the digest: the
#: source hash already decides them), e.g. ``{"resampled": {...}}`` for ORM packs.
Loaded = tuple[LdrImage, dict[str, object]]


def produce(
    load: Callable[[], Loaded],
    source_hash: str,
    role: Role,
    options: TextureOptions,
    processor: Processor,
    *,
    out_path: Path | None,
    shown: str,
    cache: Cache | None,
    use_cache: bool,
    t0: float | None = None,
    batcher: GpuBatcher | None = None,
    alpha: AlphaUse | None = None,
    need: int,
) -> TextureResult:
    """The cached pipeline behind :func:`process_texture`, for any image source: ``load`` is
    called only on a cache miss; ``source_hash`` must identify the image it returns.
    ``processor`` is the resolved encoder choice (``cpu``/``gpu``), ``alpha`` the texture's
    resolved alpha use (default ``keep``). ``need``: the bytes its pipeline peaks at (the
    memory model's), reserved from ``memory.TEXTURES`` from the load to the write, so that
    textures on many threads wait rather than together exceed the limit."""
    t0 = time.perf_counter() if t0 is None else t0
    clock = StageClock()

    def cached_or_built() -> TextureResult:
        with clock.stage("lookup"):
            store = cache if cache is not None else Cache()
            use = alpha or AlphaUse()
            rec = recipe(role, options, processor, use)
            key = cache_key(source_hash, role, recipe_digest(rec), options.format)
            codec = encoding_for(role.value, options.format).codec
            about = {"encoder_reason": encoder_reason(options.encoder, options.preset,
                                                      processor, codec)}
            if role.value in ALPHA_ROLES:
                about.update(alpha=use.policy, alpha_reason=use.reason)
            hit = store.get(CACHE_CATEGORY, key, ".ktx2") if use_cache else None
        if hit is not None:
            try:
                with clock.stage("write"):
                    data = hit.read_bytes()
                    target = atomic_write_bytes(out_path, data) if out_path else hit
                    return result_from_file(target, shown, role, 0.0, True, data, **about)
            except (FormatError, OSError, ValueError) as exc:
                log.warning("%s: unusable cache entry, rebuilding (%s)", hit, exc)
        with memory.TEXTURES.reserve(need):  # the load to the write
            return _build_and_write(load, role, options, processor, out_path=out_path,
                                    cache=store, use_cache=use_cache, batcher=batcher,
                                    use=use, clock=clock, rec=rec, key=key,
                                    result=dict(source=shown, **about))

    with clock.active():  # build_texture's stages (levels, encode, quality) report to it
        done = cached_or_built()
    done.seconds = time.perf_counter() - t0
    done.stages_ms = {k: round(v, 3) for k, v in clock.ms.items()}
    done.stages_cpu_ms = {k: round(v, 3) for k, v in clock.cpu_ms.items()}
    return done


def _build_and_write(
    load: Callable[[], Loaded],
    role: Role,
    options: TextureOptions,
    processor: Processor,
    *,
    out_path: Path | None,
    cache: Cache,
    use_cache: bool,
    batcher: GpuBatcher | None,
    use: AlphaUse,
    clock: StageClock,
    rec: dict[str, object],
    key: str,
    result: dict[str, str],
) -> TextureResult:
    """A cache miss: load, build_texture's stages, then the file (``result``: the result's
    fields already known)."""
    with clock.stage("load"):
        img, facts = load()
    blocks, levels, quality = build_texture(img, role, options, processor, batcher, use)
    with clock.stage("write"):
        rec["source_size"] = [int(img.pixels.shape[1]), int(img.pixels.shape[0])]
        rec.update(facts)
        h, w = levels[0].shape[:2]
        vk = encoding_for(role.value, options.format).vk_format
        key_values = {QUALITY_KEY: kv_json(json_safe(quality)), RECIPE_KEY: kv_json(rec)}
        if rec.get("alpha") == "ignore":  # so that nobody mistakes the alpha channel for data
            key_values[ALPHA_KEY] = ALPHA_IGNORED
        tex = Ktx2Texture(
            vk_format=vk,
            width=w,
            height=h,
            face_count=1,
            levels=blocks,
            key_values=key_values,
        )
        data = encode_ktx2(tex, zstd_level=options.zstd)
        cached = None
        if use_cache or out_path is None:
            cached = cache.put(CACHE_CATEGORY, key, ".ktx2", data)
        target = atomic_write_bytes(out_path, data) if out_path else cached
    return TextureResult(
        role=role.value,
        output=target,
        vk_format=vk.name,
        width=w,
        height=h,
        levels=len(blocks),
        bytes=len(data),
        quality=quality,
        cache_hit=False,
        **supercompression(options.zstd is not None, data),
        encoder=str(rec["encoder"]),
        notes=source_notes(rec),
        **result,  # type: ignore[arg-type]
    )
