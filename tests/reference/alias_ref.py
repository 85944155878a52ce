"""Independent float64 reference for the alias table (never imports iblkit.ibl.alias)."""

from __future__ import annotations

import math

import numpy as np


def cell_probabilities(rgb: np.ndarray) -> np.ndarray:
    """Expected probability of each cell, (Ht, Wt), straight from the pixels in float64.

    Cell (x, y) averages the Rec.709 luminance of source pixels rows 2y..2y+1, columns
    2x..2x+1 (one pixel along an axis of size 1), negatives clamped, times its solid angle
    ∫∫ sin θ dθ dφ over θ in [π y/Ht, π (y+1)/Ht], φ over 2π/Wt. All-black → solid angle only.
    """
    img = np.maximum(np.asarray(rgb, np.float64), 0.0)
    h, w = img.shape[:2]
    ht, wt = max(1, h // 2), max(1, w // 2)
    lum = 0.2126 * img[..., 0] + 0.7152 * img[..., 1] + 0.0722 * img[..., 2]
    cells = np.zeros((ht, wt))
    for y in range(ht):
        rows = [2 * y, 2 * y + 1] if h >= 2 else [0]
        for dy in rows:
            row = lum[dy]
            if w >= 2:
                cells[y] += row[0 : 2 * wt : 2] + row[1 : 2 * wt : 2]
            else:
                cells[y] += row[0]
    cells /= (2 if h >= 2 else 1) * (2 if w >= 2 else 1)
    theta = np.pi * np.arange(ht + 1) / ht
    omega = (2 * np.pi / wt) * (np.cos(theta[:-1]) - np.cos(theta[1:]))
    weight = cells * omega[:, None]
    if weight.sum() <= 0:
        weight = np.broadcast_to(omega[:, None], cells.shape).copy()
    return weight / weight.sum()


def solid_angles(wt: int, ht: int) -> np.ndarray:
    """Solid angle of every cell, flattened row-major (N,)."""
    theta = np.pi * np.arange(ht + 1) / ht
    row = (2 * np.pi / wt) * (np.cos(theta[:-1]) - np.cos(theta[1:]))
    return np.repeat(row, wt)


def induced_distribution(prob: np.ndarray, alias: np.ndarray) -> np.ndarray:
    """The distribution an alias table samples: (p_i + Σ_{alias_j = i} (1 − p_j)) / N."""
    p = np.asarray(prob, np.float64)
    n = p.size
    out = p.copy()
    np.add.at(out, np.asarray(alias, np.int64), 1.0 - p)
    return out / n


def equirect_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) of directions with the project's conventions, via acos of the normalised y."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.arctan2(d[..., 2], d[..., 0]) / (2 * np.pi) + 0.5
    v = np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi
    return u, v


def direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Direction of equirect (u, v): φ = (u − 0.5)·2π, θ = π v from +Y."""
    phi = (u - 0.5) * 2 * np.pi
    theta = np.pi * v
    return np.stack(
        [np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)], axis=-1
    )


def uniform_sphere(u: np.ndarray) -> np.ndarray:
    """Uniform directions on the sphere from (N, 2) uniforms; pdf 1/(4π)."""
    z = 1 - 2 * u[:, 0]
    r = np.sqrt(np.maximum(0, 1 - z * z))
    phi = 2 * np.pi * u[:, 1]
    return np.stack([r * np.cos(phi), z, r * np.sin(phi)], axis=-1)


def chi2_threshold(df: int, p: float = 1e-3) -> float:
    """Upper-tail chi-square quantile (Wilson–Hilferty), the statistic passes below it."""
    z = _normal_upper_quantile(p)
    k = float(df)
    return k * (1 - 2 / (9 * k) + z * math.sqrt(2 / (9 * k))) ** 3


def _normal_upper_quantile(p: float) -> float:
    """z with P(Z > z) = p, by bisection on erfc (no scipy)."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * math.erfc(mid / math.sqrt(2)) > p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def chi2_statistic(observed: np.ndarray, expected: np.ndarray, min_expected: float = 5.0):
    """(statistic, degrees of freedom); bins expected below ``min_expected`` are pooled."""
    obs = np.asarray(observed, np.float64).ravel()
    exp = np.asarray(expected, np.float64).ravel()
    small = exp < min_expected
    o = np.append(obs[~small], obs[small].sum())
    e = np.append(exp[~small], exp[small].sum())
    keep = e > 0
    if np.any(o[~keep] > 0):
        return math.inf, max(1, int(keep.sum()) - 1)
    o, e = o[keep], e[keep]
    return float(((o - e) ** 2 / e).sum()), int(o.size) - 1


def sequential_sweep(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sweep form of Vose's method as a plain loop (lights and heavies in index order)."""
    w = np.asarray(weights, np.float64)
    n = w.size
    norm = w * n / w.sum()
    lights = [i for i in range(n) if norm[i] < 1]
    heavies = [i for i in range(n) if norm[i] >= 1]
    prob, alias = np.ones(n), np.arange(n)
    li, hj, cur = 0, 0, norm[heavies[0]]
    while True:
        if li < len(lights) and cur > 1:  # the current heavy fills the next light's bucket
            lt = lights[li]
            prob[lt], alias[lt] = norm[lt], heavies[hj]
            cur -= 1 - norm[lt]
            li += 1
        elif hj + 1 < len(heavies) and cur <= 1:  # it became light: the next heavy fills it
            prob[heavies[hj]], alias[heavies[hj]] = cur, heavies[hj + 1]
            cur = norm[heavies[hj + 1]] - (1 - cur)
            hj += 1
        else:
            break
    for lt in lights[li:]:  # only reachable through rounding
        prob[lt], alias[lt] = norm[lt], heavies[hj]
    return prob, alias
