"""A contact sheet of a bake: skybox cross, every prefiltered mip, irradiance and the LUT,
and with ``--sheen`` every sheen (Charlie) mip and the sheen LUT."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from iblkit.atomic import atomic_write_bytes
from iblkit.preview.tonemap import tonemap

#: (column, row) of each face in the horizontal cross, faces in +X, −X, +Y, −Y, +Z, −Z order.
CROSS = ((2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1))
_PAD = 8
_LABEL = 14
_BG = (24, 24, 28)


def cube_cross(faces: np.ndarray, cell: int) -> np.ndarray:
    """(6, n, n, 3) float faces → a (3·cell, 4·cell, 3) cross, faces resized to ``cell``."""
    out = np.zeros((3 * cell, 4 * cell, 3), np.float32)
    for f, (cx, cy) in enumerate(CROSS):
        out[cy * cell:(cy + 1) * cell, cx * cell:(cx + 1) * cell] = _resize(faces[f], cell)
    return out


def _resize(img: np.ndarray, cell: int) -> np.ndarray:
    """Nearest-neighbour enlarge or box-average shrink of a square image to ``cell``."""
    n = img.shape[0]
    if n >= cell:
        k = n // cell
        return img[: k * cell, : k * cell].reshape(cell, k, cell, k, -1).mean(axis=(1, 3))
    idx = np.arange(cell) * n // cell
    return img[idx][:, idx]


def _tile(canvas: Image.Image, draw: ImageDraw.ImageDraw, img: np.ndarray, xy: tuple[int, int],
          label: str) -> None:
    draw.text((xy[0], xy[1]), label, fill=(220, 220, 220))
    canvas.paste(Image.fromarray(img), (xy[0], xy[1] + _LABEL))


def contact_sheet(bake: Any, path: str | Path, *, exposure: float = 0.0, cell: int = 96) -> Path:
    """Write a PNG contact sheet of an :class:`~iblkit.ibl.bake.EnvironmentBake`."""
    sky = tonemap(cube_cross(bake.pixels("skybox"), cell), exposure)
    irr = tonemap(cube_cross(bake.pixels("irradiance"), cell // 2), exposure)
    mips = bake.prefiltered_mip_count
    small = max(24, cell // 2)
    spec = [tonemap(cube_cross(bake.pixels("prefiltered", m), small), exposure)
            for m in range(mips)]
    lut = bake.pixels("brdf_lut")[0]
    lut_rgb = np.concatenate([lut, np.zeros_like(lut[..., :1])], axis=-1)[::-1]  # rough at top
    lut_img = np.round(_resize(lut_rgb, 2 * cell).clip(0, 1) * 255).astype(np.uint8)
    sheen = "sheen" in bake.paths
    if sheen:
        sheen_mips = [tonemap(cube_cross(bake.pixels("sheen", m), small), exposure)
                      for m in range(bake.texture("sheen").level_count)]
        # E runs to ~43 at grazing, smooth roughness: shown as E / (1 + E), grey
        e = bake.pixels("sheen_lut")[0][::-1]
        sheen_lut = np.round(np.repeat(_resize(e / (1 + e), 2 * cell), 3, axis=-1)
                             * 255).astype(np.uint8)

    row1_h = sky.shape[0] + _LABEL
    per_row = 4
    spec_w, spec_h = spec[0].shape[1], spec[0].shape[0] + _LABEL
    spec_rows = -(-mips // per_row)
    width = _PAD * 4 + sky.shape[1] + irr.shape[1] + lut_img.shape[1]
    width = max(width, _PAD + per_row * (spec_w + _PAD))
    height = _PAD * 3 + row1_h + spec_rows * (spec_h + _PAD) + _LABEL
    if sheen:
        sheen_rows = -(-len(sheen_mips) // per_row)
        width = max(width, _PAD + per_row * (spec_w + _PAD) + sheen_lut.shape[1] + _PAD)
        height += max(sheen_rows * (spec_h + _PAD), sheen_lut.shape[0] + _LABEL + _PAD)
    canvas = Image.new("RGB", (width, height), _BG)
    draw = ImageDraw.Draw(canvas)
    title = f"{bake.manifest['source'].get('path', '')}  -  {bake.manifest['adapter']['name']}"
    if bake.fallback:
        title = "FALLBACK (environment could not be loaded)  " + title
    draw.text((_PAD, 2), title, fill=(255, 200, 120) if bake.fallback else (255, 255, 255))
    y = _PAD + _LABEL
    x = _PAD
    _tile(canvas, draw, sky, (x, y), f"skybox {bake.texture('skybox').width}^2")
    x += sky.shape[1] + _PAD
    _tile(canvas, draw, irr, (x, y), "irradiance (E/pi)")
    x += irr.shape[1] + _PAD
    dfg = bake.manifest.get("recipe", {}).get("lut_layout") == "multiscatter"
    _tile(canvas, draw, lut_img, (x, y), f"BRDF LUT {'DFG' if dfg else '(A, B)'}; "
          "x = N.V, y = roughness up")
    y += row1_h + _PAD
    for m, img in enumerate(spec):
        col, row = m % per_row, m // per_row
        r = m / max(1, mips - 1)
        _tile(canvas, draw, img, (_PAD + col * (spec_w + _PAD), y + row * (spec_h + _PAD)),
              f"prefiltered mip {m} (r = {r:.2f})")
    if sheen:
        y += spec_rows * (spec_h + _PAD)
        count = len(sheen_mips)
        for m, img in enumerate(sheen_mips):
            col, row = m % per_row, m // per_row
            r = m / max(1, count - 1)
            _tile(canvas, draw, img, (_PAD + col * (spec_w + _PAD), y + row * (spec_h + _PAD)),
                  f"sheen (Charlie) mip {m} (r = {r:.2f})")
        _tile(canvas, draw, sheen_lut, (_PAD + per_row * (spec_w + _PAD), y),
              "sheen LUT E/(1+E); x = N.V, y = r up")
    import io

    buf = io.BytesIO()
    canvas.save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())
