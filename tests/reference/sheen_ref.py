"""Float64 references for the sheen (Charlie) products: the prefiltered cube and the sheen LUT.

Written from the definitions (Estevez & Kulla 2017, KHR_materials_sheen), not from iblkit's
code: the Charlie NDF D(h) = (2 + 1/alpha) sin(theta_h)^(1/alpha) / (2 pi) with
alpha = roughness^2, and the visibility V = 1 / (4 (n.l + n.v - n.l n.v)) of Ashikhmin &
Premoze 2007 (as Neubelt & Pettineo 2013 and glTF-IBL-Sampler use it).
"""

from __future__ import annotations

import numpy as np

from reference.specular_ref import (
    cube_face_dirs,
    cube_texel_solid_angles,
    equirect_dirs,
    uniform_hemisphere,
)


def charlie_d(sin2_h: np.ndarray, alpha: float) -> np.ndarray:
    """Charlie D from sin^2(theta_h) (the NDF only depends on it)."""
    inv = 1.0 / alpha
    s2 = np.clip(np.asarray(sin2_h, dtype=np.float64), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        return (2.0 + inv) * np.exp(0.5 * inv * np.log(s2)) / (2 * np.pi)


def v_ashikhmin(nl: np.ndarray, nv: np.ndarray) -> np.ndarray:
    return 1.0 / (4.0 * (nl + nv - nl * nv))


# --- prefiltered cube -------------------------------------------------------------------------


def _lobe_average(ldirs: np.ndarray, om: np.ndarray, rad: np.ndarray, normals: np.ndarray,
                  alpha: float, chunk: int) -> np.ndarray:
    """sum L D(h) (n.l)+ dw / sum D(h) (n.l)+ dw with h = normalize(n + l) (n = v).

    sin^2(theta_h) = 1 - (n.h)^2 = (1 - n.l) / 2 on the upper hemisphere.
    """
    flat = normals.reshape(-1, 3)
    out = np.empty((flat.shape[0], rad.shape[1]))
    for s in range(0, flat.shape[0], chunk):
        c = flat[s:s + chunk] @ ldirs.T
        wgt = charlie_d((1 - c) / 2, alpha) * np.maximum(c, 0) * om
        out[s:s + chunk] = (wgt @ rad) / wgt.sum(axis=1, keepdims=True)
    return out.reshape((*normals.shape[:-1], rad.shape[1]))


def prefilter_direct(env: np.ndarray, normals: np.ndarray, alpha: float,
                     chunk: int = 1024) -> np.ndarray:
    """Charlie-prefiltered radiance by direct summation over every equirect pixel."""
    h, w = env.shape[:2]
    dirs, omega = equirect_dirs(w, h)
    rad = env.reshape(-1, env.shape[-1]).astype(np.float64)
    return _lobe_average(dirs.reshape(-1, 3), omega.reshape(-1), rad, normals, alpha, chunk)


def prefilter_direct_cube(faces: np.ndarray, normals: np.ndarray, alpha: float,
                          chunk: int = 1024) -> np.ndarray:
    """As prefilter_direct, summing over the texels of a (6, n, n, c) source cube."""
    n = faces.shape[1]
    rad = faces.reshape(-1, faces.shape[-1]).astype(np.float64)
    return _lobe_average(cube_face_dirs(n).reshape(-1, 3),
                         cube_texel_solid_angles(n).reshape(-1), rad, normals, alpha, chunk)


# --- sheen LUT --------------------------------------------------------------------------------


def _gauss(n: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, wt = np.polynomial.legendre.leggauss(n)
    a = np.asarray(a, dtype=np.float64)[..., None]
    b = np.asarray(b, dtype=np.float64)[..., None]
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * wt


def sheen_albedo(n_dot_v: float, roughness: float, order: int = 24) -> float:
    """E(v) = integral of D(h) V(l, v) (n.l)+ dw_l, by composite Gauss-Legendre over h.

    dw_l = 4 (v.h) dw_h. theta_h runs up to pi/4 + theta_v/2 (beyond it L is below the
    horizon for every azimuth), on rings graded geometrically towards that end (where D peaks
    for small alpha and the azimuth range closes like a square root) and towards the start of
    the azimuth cut; each ring's azimuth stops where L.z = 2 (v.h) h.z - v.z = 0.
    """
    alpha = max(roughness, 1e-7) ** 2
    nv = max(n_dot_v, 1e-3)
    sv = np.sqrt(1 - nv * nv)
    theta_v = np.arccos(nv)
    t_full, t_end = np.pi / 4 - theta_v / 2, np.pi / 4 + theta_v / 2
    edges = {0.0, t_full, t_end}
    for anchor, span in ((t_end, t_end), (t_full, t_full)):
        d = 1e-9
        while d < span:
            edges.add(anchor - d)
            if anchor == t_full:
                edges.add(min(anchor + d, t_end))
            d *= 1.4
    edges = np.array(sorted(e for e in edges if 0.0 <= e <= t_end))
    th, wth = _gauss(order, edges[:-1], edges[1:])
    th, wth = th.ravel(), wth.ravel()
    st, ct = np.sin(th), np.cos(th)
    cos_cut = np.clip(-nv * np.cos(2 * th) / (sv * np.sin(2 * th)), -1, 1)
    phi, wphi = _gauss(2 * order, np.zeros_like(th), np.arccos(cos_cut))
    vh = sv * st[:, None] * np.cos(phi) + nv * ct[:, None]
    nl = np.maximum(2 * vh * ct[:, None] - nv, 0.0)
    f = charlie_d(st[:, None] ** 2, alpha) * v_ashikhmin(nl, nv) * nl * 4 * vh
    # dw_h = sin th dth dphi; phi in [-cut, cut] is twice [0, cut]
    return float(np.sum(2 * (wth * st)[:, None] * wphi * f))


def sheen_albedo_monte_carlo(n_dot_v: float, roughness: float, samples: int,
                             seed: int = 0) -> tuple[float, float]:
    """(E, standard error) from uniform random L on the hemisphere: checks sheen_albedo."""
    alpha = roughness * roughness
    nv, _, lv, h = uniform_hemisphere(n_dot_v, samples, seed)
    z = lv[:, 2]
    est = charlie_d(1 - h[:, 2] ** 2, alpha) * v_ashikhmin(z, nv) * z * 2 * np.pi
    return float(est.mean()), float(est.std() / np.sqrt(samples))


def prefilter_quadrature(env, normals: np.ndarray, alpha: float, order: int = 16,
                         n_phi: int = 512) -> np.ndarray:
    """The Charlie-prefiltered value of an analytic environment ``env(dirs) -> rgb`` at unit
    ``normals`` (k, 3), by quadrature in each normal's frame: composite Gauss-Legendre over the
    polar angle of l on rings graded towards the horizon (where the lobe of a small alpha
    lies), the trapezoid rule over the azimuth (exact for the periodic integrand's low
    harmonics). For lobes narrower than any pixel grid a direct sum could use.
    """
    edges = {0.0, np.pi / 2}
    d = 1e-6
    while d < np.pi / 2:
        edges.add(np.pi / 2 - d)
        d *= 1.4
    edges = np.array(sorted(edges))
    th, wth = _gauss(order, edges[:-1], edges[1:])
    th, wth = th.ravel(), wth.ravel()
    c = np.cos(th)
    wgt = charlie_d((1 - c) / 2, alpha) * c * np.sin(th) * wth
    keep = wgt > wgt.max() * 1e-14
    th, wgt = th[keep], wgt[keep]
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    out = []
    for n in np.asarray(normals, dtype=np.float64):
        up = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        t = np.cross(up, n)
        t /= np.linalg.norm(t)
        b = np.cross(n, t)
        st = np.sin(th)[:, None, None]
        dirs = (st * np.cos(phi)[None, :, None] * t + st * np.sin(phi)[None, :, None] * b
                + np.cos(th)[:, None, None] * n)
        rad = env(dirs)
        out.append(np.einsum("i,ijc->c", wgt, rad) / (wgt.sum() * n_phi))
    return np.array(out)
