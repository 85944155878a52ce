"""Annotated figures: a title band over side-by-side panels and a colour scale under the last.

Text uses Pillow's bundled default font, so nothing is looked up on the system.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

_BG = (32, 32, 32)
_FG = (235, 235, 235)


def _font(px: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=px)
    except (TypeError, OSError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def _fit(draw: ImageDraw.ImageDraw, text: str, font, width: int) -> str:
    """``text``, shortened with an ellipsis until it fits ``width`` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…" if text else ""


def label_panels(panels: np.ndarray, panel_width: int, titles: Sequence[str], *,
                 scale_max: float, scale_colours: Callable[[np.ndarray], np.ndarray],
                 scale_label: str = "relative error", footer: str = "") -> np.ndarray:
    """(h, n·w, 3) uint8 panels → the same with a title band on top and, under the last
    panel, a colour bar from 0 to ``scale_max`` (a fraction, shown in percent; the top colour
    also stands for everything above it); ``footer`` goes under the first panel."""
    h, total_w = panels.shape[:2]
    px = int(np.clip(round(panel_width / 32), 9, 16))
    font = _font(px)
    band = px + 8
    bar_h = max(6, px // 2 + 2)
    foot = bar_h + px + 10
    img = Image.new("RGB", (total_w, band + h + foot), _BG)
    img.paste(Image.fromarray(np.ascontiguousarray(panels)), (0, band))
    draw = ImageDraw.Draw(img)
    for k, title in enumerate(titles):
        draw.text((k * panel_width + 4, 3), _fit(draw, title, font, panel_width - 8),
                  fill=_FG, font=font)
    if footer:
        draw.text((4, band + h + 3), _fit(draw, footer, font, panel_width - 8), fill=_FG,
                  font=font)
    # colour bar under the last panel, with ticks at 0, 1/5, ..., 1 of the scale
    x0, x1 = total_w - panel_width + 8, total_w - 8
    y0 = band + h + 3
    if x1 - x0 >= 8:
        ramp = scale_colours(np.linspace(0.0, 1.0, x1 - x0))
        img.paste(Image.fromarray(np.repeat(ramp[None], bar_h, axis=0)), (x0, y0))
        draw.rectangle((x0 - 1, y0 - 1, x1, y0 + bar_h), outline=_FG)
        ticks = 5 if x1 - x0 >= 40 * px // 9 * 2 else 1
        for t in range(ticks + 1):
            x = x0 + round(t / ticks * (x1 - x0 - 1))
            text = f"{100 * scale_max * t / ticks:g}%" + ("+" if t == ticks else "")
            tw = draw.textlength(text, font=font)
            tx = min(max(x - tw / 2, x0 - 4), x1 + 4 - tw)
            draw.line((x, y0 + bar_h, x, y0 + bar_h + 2), fill=_FG)
            draw.text((tx, y0 + bar_h + 3), text, fill=_FG, font=font)
        # the scale's name and unit, right-aligned against the bar's start
        label = _fit(draw, f"{scale_label} (%)", font, max(x0 - 16, 0))
        if label:
            lw = draw.textlength(label, font=font)
            draw.text((x0 - 8 - lw, y0 + (bar_h - px) // 2), label, fill=_FG, font=font)
    return np.asarray(img)
