"""HDR → 8-bit sRGB for pictures: exposure, a tone curve, then the sRGB transfer function."""

from __future__ import annotations

import numpy as np

TONEMAPS = ("aces", "reinhard", "clamp")


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """The exact piecewise sRGB encoding of linear values in [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def tonemap(rgb: np.ndarray, exposure: float = 0.0, curve: str = "aces") -> np.ndarray:
    """uint8 sRGB of linear HDR ``rgb`` scaled by 2**exposure and compressed by ``curve``."""
    x = np.maximum(np.nan_to_num(np.asarray(rgb, np.float32), nan=0.0), 0.0) * 2.0**exposure
    if curve == "aces":  # Narkowicz's fit of the ACES filmic curve
        x = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)
    elif curve == "reinhard":
        x = x / (1.0 + x)
    elif curve != "clamp":
        raise ValueError(f"unknown tone curve {curve!r}; choose one of {', '.join(TONEMAPS)}")
    return np.round(linear_to_srgb(x) * 255.0).astype(np.uint8)
