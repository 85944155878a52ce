"""Material textures on the CPU encoders: every encoder and preset against the raw peers, the
corpus table, the BC7 default's bar, BC4/BC1 and the alpha policy.

Quality is always measured by texture2ddecoder (independent of the imagecodecs decoder iblkit
uses) against the encoder's input; times are the encoder alone (iblkit's encoders use every
core, raw peers one thread) unless a row says "pipeline".

``texture-encoders`` (was bench_textures.py): the shared PBR base colour and roughness and a
"natural photo" stand-in (the central 512² of blender_city.exr, Reinhard-tonemapped, sRGB,
resized to 1024² bicubic: smoother than a real photo) through every BC7 preset, raw
ispc-texcomp profiles and etcpak uber levels; the PBR normal through every BC5 encoder; then
iblkit's whole pipeline (decode, mips, encode, quality check, KTX2) per preset.

``texture-corpus`` (was ``bench_textures.py --corpus``, bench_corpus.py): every BC7 encoder
and preset on every corpus image of benchmarks/texture_corpus.py (RGB and alpha PSNR), BC5 on
the normal cases (RG PSNR and the mean angle between rebuilt normals); ``gpu=yes`` adds the
GPU encoders.

``bc7-default`` (was bench_bc7_default.py): issue 14's bar for the CPU BC7 default: never
more than 0.05 dB below raw ispc-texcomp ``basic`` (RGB), never below it in alpha, opaque
blocks exact, and no slower; both through ``IspcBc7Encoder`` (raw: ``opaque_exact=False``),
timed alternately run by run (wall and process CPU medians).

``bc4-bc1`` (was bench_bc4_bc1.py): BC4 (mask role) and BC1 (``--format bc1``) against
quicktex, ispc-texcomp and etcpak on the PBR roughness/AO and base colour and generated cases
that stress the formats; BC7 default beside BC1.

``alpha`` (was bench_alpha.py): the alpha policy on the material corpus as artists ship it
(texture_corpus.material_files), ``keep`` against ``ignore`` through the whole pipeline (CPU
default; ``gpu=yes``: also GPU best), the raw ispc-texcomp ``basic`` and ``slow`` on the chain
``ignore`` feeds its encoder. Bars (issue 30): ignore's CPU default >= raw basic - 0.05 dB and
GPU best >= raw slow - 0.1 dB on every texture, keep exact in alpha; a bar missed fails the
workload.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.api import Options, Param, data_dir, require, row


def _pbr() -> Path:
    return require(data_dir() / "pbr" / "ceramic_small_diamond")


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255**2 / mse)


def _t2d(data: bytes, w: int, h: int, kind: str) -> np.ndarray:
    """A level decoded by texture2ddecoder (padded to whole blocks, cropped back), RGBA."""
    import texture2ddecoder

    fn = getattr(texture2ddecoder, f"decode_{kind}")
    pw, ph = -(-w // 4) * 4, -(-h // 4) * 4
    out = np.frombuffer(fn(data, pw, ph), np.uint8).reshape(ph, pw, 4)[:h, :w]
    return out[..., [2, 1, 0, 3]]


def _system(method: str) -> str:
    return "iblkit" if method.startswith(("iblkit", "BC7 (iblkit")) else method.split()[0]


def _crop(px: np.ndarray, n: int | None) -> np.ndarray:
    if n and px.shape[0] > n:
        o = (px.shape[0] - n) // 2
        px = px[o:o + n, o:o + n]
    return np.ascontiguousarray(px)


# --- texture-encoders -----------------------------------------------------------------------

ENCODER_PARAMS = (
    Param("encodes", "3", "timed encodes per case (median)", smoke="1", quick="1"),
    Param("crop", "", "central N² of each image (empty: whole)", smoke="64"),
)


def _photo_standin() -> np.ndarray:
    import OpenEXR
    from PIL import Image

    with OpenEXR.File(str(require(data_dir() / "hdri" / "blender_city.exr"))) as f:
        hdr = np.asarray(f.channels()["RGB"].pixels, dtype=np.float64)
    crop = np.clip(hdr[:, 256:768], 0, None)  # the central 512² (sky, buildings, plaza)
    mapped = crop / (1 + crop)
    srgb = np.where(mapped <= 0.0031308, 12.92 * mapped, 1.055 * mapped ** (1 / 2.4) - 0.055)
    img = Image.fromarray(np.round(srgb * 255).astype(np.uint8)).resize(
        (1024, 1024), Image.Resampling.BICUBIC)
    return np.concatenate([np.asarray(img), np.full((1024, 1024, 1), 255, np.uint8)], axis=2)


def run_encoders(opts: Options) -> dict[str, Any]:
    from benchmarks import texture_measures as bt
    from iblkit.codecs.bc7 import BC7_PRESETS, bc7_encoder
    from iblkit.texture.options import TextureOptions
    from iblkit.texture.process import process_texture

    pbr = _pbr()
    runs = max(1, int(opts.param("encodes")))
    crop = int(opts.param("crop") or 0) or None
    images = {"pbr basecolor": bt.load_u8(pbr / "ceramic_small_diamond_basecolor.png"),
              "pbr roughness": bt.load_u8(pbr / "ceramic_small_diamond_roughness.png"),
              "photo stand-in": _photo_standin()}
    images = {k: _crop(v, crop) for k, v in images.items()}
    normal = _crop(bt.load_u8(pbr / "ceramic_small_diamond_normal.png"), crop)
    bc7_encoder("default", alpha=False).encode(images["photo stand-in"])  # start the workers
    rows = []
    cases = [(name, "bc7", img, bt.bc7_methods(opts.quick), 3) for name, img in images.items()]
    cases.append(("pbr normal", "bc5", normal, bt.bc5_methods(), 2))
    for image, kind, img, methods, channels in cases:
        h, w = img.shape[:2]
        for method, threads, fn in methods:
            data, secs = bt.timed(lambda fn=fn, img=img: fn(img), runs)
            dec = _t2d(data, w, h, kind)
            figures: dict[str, Any] = {"threads": threads, "mpix_per_s": w * h / secs / 1e6,
                                       "psnr": _psnr(img[..., :channels], dec[..., :channels])}
            if kind == "bc7":
                figures["alpha_below_255"] = float(np.mean(dec[..., 3] < 255))
            rows.append(row(f"{kind.upper()} {image}: {method}", _system(method), secs,
                            **figures))
    jobs = [("basecolor", "color", p) for p in BC7_PRESETS] + [("normal", "normal", "default")]
    with tempfile.TemporaryDirectory(dir=opts.work) as tmp:
        for stem, role, preset in jobs:
            src = pbr / f"ceramic_small_diamond_{stem}.png"
            if crop:  # the pipeline on the same crop as the encoders
                import imagecodecs

                px = _crop(imagecodecs.imread(src), crop)
                src = Path(tmp) / f"{stem}.png"
                src.write_bytes(imagecodecs.png_encode(px))
            times, res = [], None
            for _ in range(runs):
                res = process_texture(src, role, TextureOptions(preset=preset), output_dir=tmp,
                                      use_cache=False)
                times.append(res.seconds)
            key = "psnr_rg" if role == "normal" else "psnr_rgb"
            rows.append(row(f"pipeline {stem} ({role}), preset {preset}", "iblkit",
                            statistics.median(times), levels=res.levels,
                            base_psnr=res.quality[key], all_levels_psnr=res.quality[key + "_all"]))
    return {"rows": rows, "info": {"decoder": "texture2ddecoder", "crop": crop}}


# --- texture-corpus -------------------------------------------------------------------------

CORPUS_PARAMS = (
    Param("size", "256", "generated corpus images, N² texels", smoke="32"),
    Param("pbr-crop", "512", "central N² crop of the PBR maps", smoke="32"),
    Param("gpu", "no", "also iblkit's GPU encoders"),
    Param("encodes", "3", "timed encodes per case (median)", smoke="1", quick="1"),
)


def _corpus_bc7(img: Any, gpu: bool) -> list[tuple[str, Callable[[np.ndarray], bytes]]]:
    from iblkit.codecs.bc7 import BC7_PRESETS, IspcBc7Encoder, bc7_encoder

    out = [(f"iblkit {p}", bc7_encoder(p, alpha=img.alpha).encode) for p in BC7_PRESETS]
    # raw ispc-texcomp (no opaque-alpha repair): the reference of the default rule
    out += [(f"ispc-texcomp {p} (raw)", IspcBc7Encoder(p, alpha=img.alpha,
                                                        opaque_exact=False).encode)
            for p in ("basic", "slow")]
    if gpu:
        from iblkit.codecs.bc7_gpu import GPU_QUALITY, GpuBc7Encoder

        out += [(f"iblkit gpu {q}", GpuBc7Encoder(q).encode) for q in GPU_QUALITY]
    return out


def _corpus_bc5(gpu: bool) -> list[tuple[str, Callable[[np.ndarray], bytes]]]:
    from iblkit.codecs.bc5 import IspcBc5Encoder, QuicktexBc5Encoder

    out = [("quicktex", QuicktexBc5Encoder().encode), ("ispc-texcomp", IspcBc5Encoder().encode)]
    if gpu:
        from iblkit.codecs.bc5_gpu import GpuBc5Encoder

        out.append(("iblkit gpu", GpuBc5Encoder().encode))
    return out


def run_corpus(opts: Options) -> dict[str, Any]:
    from benchmarks.stats import median_time
    from benchmarks.texture_corpus import generated, normal_cases, shared_pbr
    from iblkit.texture.quality import angle_deg, decoded_normals

    size, gpu = int(opts.param("size")), opts.flag("gpu")
    runs = max(1, int(opts.param("encodes")))
    corpus = shared_pbr(_pbr(), int(opts.param("pbr-crop"))) + generated(size) + \
        normal_cases(size)
    rows = []
    bc7_psnr: dict[str, list[float]] = {}  # method -> RGB PSNR of each image it decodes lossily
    for img in corpus:
        h, w = img.rgba.shape[:2]
        if img.kind == "normal":
            true = decoded_normals(img.rgba)
            for method, fn in _corpus_bc5(gpu):
                data, secs = median_time(lambda fn=fn, img=img: fn(img.rgba), runs)
                got = _t2d(data, w, h, "bc5")
                rows.append(row(f"BC5 {img.name}: {method}", _system(method), secs,
                                psnr_rg=_psnr(img.rgba[..., :2], got[..., :2]),
                                angle_mean_deg=float(np.mean(angle_deg(decoded_normals(got),
                                                                       true)))))
            continue
        for method, fn in _corpus_bc7(img, gpu):
            data, secs = median_time(lambda fn=fn, img=img: fn(img.rgba), runs)
            got = _t2d(data, w, h, "bc7")
            psnr = _psnr(img.rgba[..., :3], got[..., :3])
            if math.isfinite(psnr):
                bc7_psnr.setdefault(method, []).append(psnr)
            rows.append(row(f"BC7 {img.name}: {method}", _system(method), secs,
                            alpha=img.alpha, psnr_rgb=psnr,
                            psnr_alpha=_psnr(img.rgba[..., 3], got[..., 3])))
    # The corpus mean per encoder (docs/textures.md compares presets by it), unrounded; images
    # it decodes exactly (PSNR inf) are left out of it (`images` counts the rest).
    for method, values in bc7_psnr.items():
        rows.append(row(f"BC7 corpus mean: {method}", _system(method), None,
                        images=len(values), psnr_rgb_mean=f"{float(np.mean(values)):.4f}"))
    return {"rows": rows, "info": {"images": len(corpus), "decoder": "texture2ddecoder"}}


# --- bc7-default ----------------------------------------------------------------------------

DEFAULT_PARAMS = (
    Param("size", "256", "generated corpus images, N² texels", smoke="32"),
    Param("pbr-crop", "256", "central N² crop of the PBR maps", smoke="32"),
    Param("encodes", "7", "alternating encodes per encoder (median)", smoke="1", quick="3"),
)


def _opaque_exact(src: np.ndarray, dec: np.ndarray) -> bool:
    """Whether every 4×4 block that is opaque in ``src`` decodes with alpha 255 only."""
    h, w = src.shape[:2]

    def blocks(a: np.ndarray) -> np.ndarray:
        return a[..., 3].reshape(h // 4, 4, w // 4, 4).transpose(0, 2, 1, 3)

    return bool(np.all(blocks(dec)[np.all(blocks(src) == 255, axis=(2, 3))] == 255))


def run_bc7_default(opts: Options) -> dict[str, Any]:
    from benchmarks.texture_corpus import generated, shared_pbr
    from iblkit.codecs.bc7 import IspcBc7Encoder, bc7_encoder

    runs = max(1, int(opts.param("encodes")))
    images = [c for c in shared_pbr(_pbr(), int(opts.param("pbr-crop")))
              + generated(int(opts.param("size"))) if c.kind == "color"]
    rows, missed = [], []
    for img in images:
        h, w = img.rgba.shape[:2]
        encoders = {"raw basic": IspcBc7Encoder("basic", alpha=img.alpha, opaque_exact=False),
                    "default": bc7_encoder("default", alpha=img.alpha)}
        wall: dict[str, list[float]] = {k: [] for k in encoders}
        cpu: dict[str, list[float]] = {k: [] for k in encoders}
        out: dict[str, bytes] = {}
        for _ in range(runs):  # alternated: load changes hit both alike
            for k, enc in encoders.items():
                t0, c0 = time.perf_counter(), time.process_time()
                out[k] = enc.encode(img.rgba)
                wall[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
        q = {}
        for k in encoders:
            dec = _t2d(out[k], w, h, "bc7")
            q[k] = (_psnr(img.rgba[..., :3], dec[..., :3]), _psnr(img.rgba[..., 3], dec[..., 3]),
                    _opaque_exact(img.rgba, dec))
        (raw_rgb, raw_a, _), (rgb, a, exact) = q["raw basic"], q["default"]
        delta = 0.0 if math.isinf(raw_rgb) and math.isinf(rgb) else rgb - raw_rgb
        bar = delta >= -0.05 and a >= raw_a and exact
        if not bar:
            missed.append(img.name)
        for k, name in (("raw basic", "ispc-texcomp basic (raw)"), ("default", "iblkit default")):
            rows.append(row(f"{img.name}: {name}", _system(name), statistics.median(wall[k]),
                            cpu_s=statistics.median(cpu[k]), psnr_rgb=q[k][0],
                            psnr_alpha=q[k][1], opaque_exact=q[k][2]))
        rows.append(row(f"{img.name}: default against raw basic", "iblkit", None,
                        delta_rgb_db=delta, wall_ratio=statistics.median(wall["default"])
                        / statistics.median(wall["raw basic"]),
                        cpu_ratio=statistics.median(cpu["default"])
                        / statistics.median(cpu["raw basic"]), quality_bar_met=bar))
    return {"rows": rows, "info": {"encoder": bc7_encoder("default", alpha=False).name,
                                   "quality_bar_missed": missed}}


# --- bc4-bc1 --------------------------------------------------------------------------------

BC4_BC1_PARAMS = (
    Param("encodes", "3", "timed encodes per case (median)", smoke="1", quick="1"),
    Param("size", "256", "generated cases, N² texels", smoke="32"),
)


def _rgba_of(a: np.ndarray) -> np.ndarray:
    if a.ndim == 2:
        return np.ascontiguousarray(np.repeat(a[..., None], 4, axis=2))
    return np.ascontiguousarray(np.concatenate([a, np.full((*a.shape[:2], 1), 255, np.uint8)],
                                               2))


def _grey_corpus(n: int) -> dict[str, np.ndarray]:
    from PIL import Image

    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:n, 0:n] * (256 / n)
    out = {}
    for name in ("roughness", "ambient_occlusion"):
        a = np.asarray(Image.open(_pbr() / f"ceramic_small_diamond_{name}.png"))
        a = a[..., 0] if a.ndim == 3 else a
        a = (np.round(a / 257.0) if a.dtype == np.uint16 else a).astype(np.uint8)
        out[name] = _crop(a, n if n < 256 else None)
    out["gradient"] = np.round(60 + x * 0.3 + y * 0.1).astype(np.uint8)
    out["noise"] = rng.integers(0, 256, (n, n)).astype(np.uint8)
    out["edges"] = np.where((x // 13 + y // 7) % 2, 30, 220).astype(np.uint8)
    out["smooth+noise"] = np.clip(128 + 60 * np.sin(x / 9) * np.cos(y / 13)
                                  + rng.normal(0, 4, x.shape), 0, 255).astype(np.uint8)
    out["near-flat"] = (128 + rng.integers(-2, 3, x.shape)).astype(np.uint8)
    out["extremes"] = rng.choice([0, 1, 254, 255], x.shape).astype(np.uint8)
    out["16-bit ramp"] = np.round((x * 256 + y) / 65535 * 255).astype(np.uint8)
    return out


def _colour_corpus(n: int) -> dict[str, np.ndarray]:
    from PIL import Image

    y, x = np.mgrid[0:n, 0:n] * (256 // n if n < 256 else 1)
    a = np.asarray(Image.open(_pbr() / "ceramic_small_diamond_basecolor.png").convert("RGB"))
    out = {"basecolor": _crop(a, n if n < 256 else None)}
    hue = (x / 256 * 6).astype(int) % 6
    table = np.array([[255, 0, 0], [255, 255, 0], [0, 255, 0], [0, 255, 255], [0, 0, 255],
                      [255, 0, 255]], np.uint8)
    out["saturated hues"] = table[hue]
    out["colour gradient"] = np.stack([x, y, 255 - (x + y) // 2], axis=2).astype(np.uint8)
    out["noise"] = np.random.default_rng(1).integers(0, 256, (n, n, 3)).astype(np.uint8)
    return out


def _bc4_encoders() -> dict[str, Callable[[np.ndarray], bytes]]:
    import etcpak
    import ispc_texcomp
    import quicktex
    from quicktex.s3tc.bc4 import BC4Encoder

    from iblkit.codecs.bc4 import Bc4Encoder

    def qt(g: np.ndarray) -> bytes:
        raw = quicktex.RawTexture.frombytes(_rgba_of(g).tobytes(), g.shape[1], g.shape[0])
        return BC4Encoder(0).encode(raw).tobytes()

    def ispc(g: np.ndarray) -> bytes:
        h, w = g.shape
        return ispc_texcomp.compress_blocks_bc4(ispc_texcomp.RGBASurface(g.tobytes(), w, h, w))

    from iblkit.codecs.bc5_gpu import GpuBc4Encoder

    enc, gpu = Bc4Encoder(), GpuBc4Encoder()
    return {"quicktex": qt, "ispc-texcomp": ispc,
            "etcpak": lambda g: etcpak.compress_bc4(_rgba_of(g).tobytes(), g.shape[1],
                                                    g.shape[0]),
            "iblkit": lambda g: enc.encode(_rgba_of(g)),
            # the GPU encoders' BC4 (on a CPU driver its time is not a GPU figure)
            "iblkit gpu": lambda g: gpu.encode(_rgba_of(g))}


def _bc1_encoders() -> dict[str, Callable[[np.ndarray], bytes]]:
    import etcpak
    import ispc_texcomp
    import quicktex
    from quicktex.s3tc.bc1 import BC1Encoder

    from iblkit.codecs.bc1 import QuicktexBc1Encoder
    from iblkit.codecs.bc7 import bc7_encoder

    def qt(level: int) -> Callable[[np.ndarray], bytes]:
        enc = BC1Encoder(level, BC1Encoder.ColorMode.ThreeColor)
        return lambda a: enc.encode(quicktex.RawTexture.frombytes(
            _rgba_of(a).tobytes(), a.shape[1], a.shape[0])).tobytes()

    def ispc(a: np.ndarray) -> bytes:
        h, w = a.shape[:2]
        surf = ispc_texcomp.RGBASurface(_rgba_of(a).tobytes(), w, h, 4 * w)
        return ispc_texcomp.compress_blocks_bc1(surf)

    ours, bc7 = QuicktexBc1Encoder(), bc7_encoder("default", alpha=False)
    return {"quicktex l5": qt(5), "quicktex l18": qt(18), "ispc-texcomp": ispc,
            "etcpak": lambda a: etcpak.compress_bc1(_rgba_of(a).tobytes(), a.shape[1],
                                                    a.shape[0]),
            "iblkit (quicktex l10)": lambda a: ours.encode(_rgba_of(a)),
            "BC7 (iblkit default)": lambda a: bc7.encode(_rgba_of(a))}


def run_bc4_bc1(opts: Options) -> dict[str, Any]:
    from benchmarks.stats import median_time

    runs, n = max(1, int(opts.param("encodes"))), int(opts.param("size"))
    rows = []
    for kind, corpus, encoders in (("bc4", _grey_corpus(n), _bc4_encoders()),
                                   ("bc1", _colour_corpus(n), _bc1_encoders())):
        for image, img in corpus.items():
            h, w = img.shape[:2]
            for name, fn in encoders.items():
                data, secs = median_time(lambda fn=fn, img=img: fn(img), runs)
                fmt = "bc7" if name.startswith("BC7") else kind
                dec = _t2d(data, w, h, fmt)
                got = dec[..., 0] if kind == "bc4" else dec[..., :3]
                rows.append(row(f"{kind.upper()} {image} ({w}×{h}): {name}", _system(name),
                                secs, psnr=_psnr(img, got)))
    return {"rows": rows, "info": {"decoder": "texture2ddecoder"}}


# --- alpha ----------------------------------------------------------------------------------

BAR_CPU = 0.05  # ignore's CPU default against raw basic
BAR_GPU = 0.10  # ignore's GPU best against raw slow
ALPHA_PARAMS = (
    Param("gpu", "no", "also the GPU `best` preset"),
    Param("size", "256", "generated textures, N² texels", smoke="32"),
    Param("pbr-crop", "256", "central N² crop of the PBR set", smoke="32"),
    Param("encodes", "3", "runs per CPU timing, keep and ignore alternating (median)",
          smoke="1", quick="1"),
    Param("only", "", "textures whose name contains one of these comma-separated words"),
)


def _alpha_chain(item: Any, keep_alpha: bool) -> list[np.ndarray]:
    """The levels the pipeline feeds its encoder for this texture and alpha policy."""
    from iblkit.io.ldr import load_ldr
    from iblkit.texture.levels import color_levels, linear_levels
    from iblkit.texture.pack import PackInput, packed_image

    if item.pack is not None:
        img, _ = packed_image({k: PackInput(v) for k, v in item.pack.items()}, Path(item.name))
    else:
        img = load_ldr(item.path)
    make = color_levels if item.role == "color" else linear_levels
    return make(img, (None, True), keep_alpha)[0]


def _alpha_pipeline(item: Any, out: Path, policy: str, encoder: str,
                    preset: str) -> tuple[Path, float, str]:
    from iblkit.texture.alpha import AlphaUse
    from iblkit.texture.options import TextureOptions
    from iblkit.texture.pack import pack_orm
    from iblkit.texture.process import process_texture

    opts = TextureOptions(preset=preset, encoder=encoder, alpha=policy)  # type: ignore[arg-type]
    use = AlphaUse("keep", (item.cutoff,), "glTF MASK") if item.cutoff is not None else None
    if item.pack is not None:
        res = pack_orm(**item.pack, options=opts, output_dir=out, use_cache=False,  # type: ignore[arg-type]
                       name=f"t_{policy}")
    else:
        res = process_texture(item.path, item.role, opts, output_dir=out, use_cache=False,
                              name=f"t_{policy}", alpha_use=use)
    return res.output, res.seconds, res.encoder


def alpha_kept(tex: Any, levels: list[np.ndarray], cutoff: float | None) -> bool:
    """Opaque blocks decode alpha 255 on every level; with a cut-off, every texel of every
    level decodes on the side of it the level gives."""
    from iblkit.texture.alpha import cutoff_levels

    for data, lv in zip(tex.levels, levels, strict=True):
        h, w = lv.shape[:2]
        ph, pw = -(-h // 4) * 4, -(-w // 4) * 4
        dec = _t2d(bytes(data), pw, ph, "bc7")[..., 3]
        src = np.pad(lv[..., 3], ((0, ph - h), (0, pw - w)), mode="edge")
        opaque = (src.reshape(ph // 4, 4, pw // 4, 4) == 255).all(axis=(1, 3))
        got = (dec.reshape(ph // 4, 4, pw // 4, 4) == 255).all(axis=(1, 3))
        if np.any(opaque & ~got):
            return False
        if cutoff is not None:
            (t,) = cutoff_levels((cutoff,))
            if np.any((dec[:h, :w] >= t) != (lv[..., 3] >= t)):
                return False
    return True


def _alpha_measure(item: Any, runs: int, gpu: bool, tmp: Path) -> dict[str, Any]:
    from iblkit.codecs.bc7 import IspcBc7Encoder
    from iblkit.io.ktx2 import read_ktx2

    keep_levels, free_levels = _alpha_chain(item, True), _alpha_chain(item, False)
    ref = free_levels[0]
    h, w = ref.shape[:2]
    result: dict[str, Any] = {"texture": f"{item.name} ({w}×{h})", "cells": {}}
    for profile in ("basic", "slow"):
        enc = IspcBc7Encoder(profile, opaque_exact=False)
        times, blocks = [], []
        for _ in range(runs):
            t0 = time.perf_counter()
            blocks = [enc.encode(lv) for lv in free_levels]
            times.append(time.perf_counter() - t0)
        result["cells"][f"raw {profile}"] = {
            "psnr": _psnr(ref[..., :3], _t2d(blocks[0], w, h, "bc7")[..., :3]),
            "seconds": statistics.median(times)}
    for encoder, preset in [("cpu", "default")] + ([("gpu", "best")] if gpu else []):
        times_of: dict[str, list[float]] = {"keep": [], "ignore": []}
        files: dict[str, tuple[Path, str]] = {}
        for _ in range(1 if encoder == "gpu" else runs):
            for policy in ("keep", "ignore"):
                path, secs, name = _alpha_pipeline(item, tmp, policy, encoder, preset)
                times_of[policy].append(secs)
                files[policy] = (path, name)
        for policy, (path, name) in files.items():
            tex = read_ktx2(path)
            dec = _t2d(bytes(tex.levels[0]), tex.width, tex.height, "bc7")
            cell: dict[str, Any] = {"psnr": _psnr(ref[..., :3], dec[..., :3]),
                                    "seconds": statistics.median(times_of[policy]),
                                    "encoder": name}
            if policy == "keep":
                cell["alpha_exact"] = alpha_kept(tex, keep_levels, item.cutoff)
            result["cells"][f"{encoder} {preset} {policy}"] = cell
    return result


def alpha_bars(results: list[dict[str, Any]]) -> list[str]:
    """The bars that fail, one line each."""
    failed = []
    for r in results:
        c = r["cells"]
        lack = c["raw basic"]["psnr"] - c["cpu default ignore"]["psnr"]
        if lack > BAR_CPU:
            failed.append(f"{r['texture']}: CPU default ignore {lack:.3f} dB below raw basic")
        if "gpu best ignore" in c:
            lack = c["raw slow"]["psnr"] - c["gpu best ignore"]["psnr"]
            if lack > BAR_GPU:
                failed.append(f"{r['texture']}: GPU best ignore {lack:.3f} dB below raw slow")
        if not all(v.get("alpha_exact", True) for v in c.values()):
            failed.append(f"{r['texture']}: keep lost exact alpha or a cut-out decision")
    return failed


def run_alpha(opts: Options) -> dict[str, Any]:
    from benchmarks.texture_corpus import material_files

    gpu, runs = opts.flag("gpu"), max(1, int(opts.param("encodes")))
    words = opts.words("only")
    with tempfile.TemporaryDirectory(dir=opts.work) as tmp:
        items = material_files(Path(tmp) / "src", _pbr(), int(opts.param("size")),
                               int(opts.param("pbr-crop")))
        if words:
            items = [it for it in items if any(w in it.name for w in words)]
        results = [_alpha_measure(it, runs, gpu, Path(tmp)) for it in items]
    rows = []
    for r in results:
        for case, cell in r["cells"].items():
            figures = {k: v for k, v in cell.items() if k not in ("seconds",)}
            rows.append(row(f"{r['texture']}: {case}", "iblkit" if case[:3] in ("cpu", "gpu")
                            else "ispc-texcomp", cell["seconds"], **figures))
    failed = alpha_bars(results)
    if failed:  # issue 30's bars are the point of this workload: a miss is a failure
        raise RuntimeError(f"alpha bars missed: {'; '.join(failed)}")
    return {"rows": rows, "info": {"textures": len(results), "bars": "all met"}}
