"""Float64 references for the GGX prefilter and the split-sum BRDF LUT (tests and benchmarks).

Nothing here calls iblkit's kernels: the math is written from the definitions (Karis 2013,
Walter et al. 2007) so the GPU results can be checked against it.
"""

from __future__ import annotations

import numpy as np

# --- GGX building blocks ----------------------------------------------------------------------


def ggx_d(n_dot_h: np.ndarray, alpha: float) -> np.ndarray:
    """GGX / Trowbridge-Reitz D(h) for alpha = roughness^2."""
    a2 = alpha * alpha
    c2 = np.asarray(n_dot_h, dtype=np.float64) ** 2
    return a2 / (np.pi * ((a2 - 1.0) * c2 + 1.0) ** 2)


def g_smith_schlick(nv: np.ndarray, nl: np.ndarray, alpha: float) -> np.ndarray:
    """Separable Smith G with the Schlick G1 and k = alpha / 2 (the IBL k)."""
    k = alpha / 2.0
    return nv / (nv * (1 - k) + k) * nl / (nl * (1 - k) + k)


def g_height_correlated(nv: np.ndarray, nl: np.ndarray, alpha: float) -> np.ndarray:
    """Height-correlated Smith G2 = 4 NL NV V (Heitz 2014, GGX Lambda)."""
    a2 = alpha * alpha
    lv = nl * np.sqrt(nv * nv * (1 - a2) + a2)
    ll = nv * np.sqrt(nl * nl * (1 - a2) + a2)
    return 2.0 * nl * nv / (lv + ll)


GEOMETRY = {"smith-schlick": g_smith_schlick, "height-correlated": g_height_correlated}


def hammersley(n: int) -> np.ndarray:
    """(n, 2) Hammersley points (i/n, radical inverse base 2 of i)."""
    i = np.arange(n, dtype=np.uint64)
    rev = np.zeros(n, dtype=np.uint64)
    for bit in range(32):
        rev |= ((i >> np.uint64(bit)) & np.uint64(1)) << np.uint64(31 - bit)
    return np.stack([i / n, rev.astype(np.float64) / 2.0**32], axis=1)


def ggx_half_vectors(xi: np.ndarray, alpha: float) -> np.ndarray:
    """Tangent-space GGX half vectors (z = normal) for points xi in [0,1)^2."""
    a2 = alpha * alpha
    phi = 2 * np.pi * xi[:, 0]
    cos_t = np.sqrt((1 - xi[:, 1]) / (1 + (a2 - 1) * xi[:, 1]))
    sin_t = np.sqrt(np.maximum(0.0, 1 - cos_t**2))
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)


# --- cube and equirect geometry ---------------------------------------------------------------


def cube_face_dirs(size: int) -> np.ndarray:
    """(6, size, size, 3) unit directions of texel centres (+X,-X,+Y,-Y,+Z,-Z, Vulkan axes)."""
    c = (np.arange(size) + 0.5) / size
    s, t = np.meshgrid(2 * c - 1, 2 * c - 1)  # s = column, t = row
    one = np.ones_like(s)
    faces = [(one, -t, -s), (-one, -t, s), (s, one, t), (s, -one, -t), (s, -t, one),
             (-s, -t, -one)]
    d = np.stack([np.stack(f, axis=-1) for f in faces])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def equirect_dirs(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre directions (h, w, 3) and exact pixel solid angles (h, w)."""
    phi = ((np.arange(width) + 0.5) / width - 0.5) * 2 * np.pi
    lat = (0.5 - (np.arange(height) + 0.5) / height) * np.pi
    lat_top = (0.5 - np.arange(height) / height) * np.pi
    lat_bot = (0.5 - np.arange(1, height + 1) / height) * np.pi
    cl = np.cos(lat)[:, None]
    d = np.stack(np.broadcast_arrays(cl * np.cos(phi)[None, :], np.sin(lat)[:, None],
                                     cl * np.sin(phi)[None, :]), axis=-1)
    omega = (np.sin(lat_top) - np.sin(lat_bot))[:, None] * (2 * np.pi / width)
    return d, np.broadcast_to(omega, (height, width)).copy()


def equirect_bilinear(img: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an equirect (h, w, c) at unit directions (..., 3); u wraps."""
    h, w = img.shape[:2]
    u = np.arctan2(dirs[..., 2], dirs[..., 0]) / (2 * np.pi) + 0.5
    v = 0.5 - np.arcsin(np.clip(dirs[..., 1], -1, 1)) / np.pi
    x = u * w - 0.5
    y = np.clip(v * h - 0.5, 0, h - 1)
    x0 = np.floor(x).astype(np.int64)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    x0 %= w
    x1 = (x0 + 1) % w
    top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    bot = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x1] * fx
    return top * (1 - fy) + bot * fy


def box_mips(level0: np.ndarray) -> list[np.ndarray]:
    """Full 2x2 box-filtered chain of (6, n, n, c) faces, level 0 first."""
    chain = [np.asarray(level0, dtype=np.float64)]
    while chain[-1].shape[1] > 1:
        a = chain[-1]
        chain.append(0.25 * (a[:, 0::2, 0::2] + a[:, 1::2, 0::2] + a[:, 0::2, 1::2]
                             + a[:, 1::2, 1::2]))
    return chain


def upload_cube(ctx, chain: list[np.ndarray]):
    """An rgba16float cube texture holding ``chain`` (float64 RGB faces, level 0 first)."""
    from iblkit.gpu.textures import create_cube, write_level

    size = chain[0].shape[1]
    tex = create_cube(ctx, size, mips=len(chain))
    for m, level in enumerate(chain):
        rgba = np.concatenate([level, np.ones((*level.shape[:-1], 1))], axis=-1)
        write_level(ctx, tex, rgba.astype(np.float16), m)
    return tex


# --- prefilter reference ----------------------------------------------------------------------


def prefilter_direct(env: np.ndarray, normals: np.ndarray, alpha: float,
                     chunk: int = 2048) -> np.ndarray:
    """GGX-prefiltered radiance by direct summation over every equirect pixel.

    For n = v = r the GGX-sampled, N.L-weighted estimator converges to
    sum L(l) D(h) (n.l)+ dw / sum D(h) (n.l)+ dw, with h = normalize(n + l); since
    n.h = sqrt((1 + n.l) / 2), the weight depends on c = n.l alone.
    """
    h, w = env.shape[:2]
    dirs, omega = equirect_dirs(w, h)
    ldirs = dirs.reshape(-1, 3)
    om = omega.reshape(-1)
    rad = env.reshape(-1, env.shape[-1]).astype(np.float64)
    return _lobe_average(ldirs, om, rad, normals, alpha, chunk)


def _lobe_average(ldirs: np.ndarray, om: np.ndarray, rad: np.ndarray, normals: np.ndarray,
                  alpha: float, chunk: int) -> np.ndarray:
    """Σ L·D(h)·(n·l)⁺·dω / Σ D(h)·(n·l)⁺·dω over sample directions, for each normal."""
    flat = normals.reshape(-1, 3)
    out = np.empty((flat.shape[0], rad.shape[1]))
    for s in range(0, flat.shape[0], chunk):
        c = flat[s:s + chunk] @ ldirs.T
        wgt = ggx_d(np.sqrt(np.clip((1 + c) / 2, 0, 1)), alpha) * np.maximum(c, 0) * om
        out[s:s + chunk] = (wgt @ rad) / wgt.sum(axis=1, keepdims=True)
    return out.reshape((*normals.shape[:-1], rad.shape[1]))


def cube_texel_solid_angles(size: int) -> np.ndarray:
    """(6, size, size) exact solid angles of cube texels (area-element formula)."""
    e = np.linspace(-1, 1, size + 1)
    x, y = np.meshgrid(e, e)
    a = np.arctan2(x * y, np.sqrt(x * x + y * y + 1))
    om = a[1:, 1:] - a[:-1, 1:] - a[1:, :-1] + a[:-1, :-1]
    return np.broadcast_to(om, (6, size, size)).copy()


def prefilter_direct_cube(faces: np.ndarray, normals: np.ndarray, alpha: float,
                          chunk: int = 1024) -> np.ndarray:
    """As prefilter_direct, summing over the texels of a (6, n, n, c) source cube instead."""
    n = faces.shape[1]
    ldirs = cube_face_dirs(n).reshape(-1, 3)
    om = cube_texel_solid_angles(n).reshape(-1)
    rad = faces.reshape(-1, faces.shape[-1]).astype(np.float64)
    return _lobe_average(ldirs, om, rad, normals, alpha, chunk)


# --- BRDF LUT references ----------------------------------------------------------------------


def _gauss(n: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights of order n on [a, b] (broadcast over a, b)."""
    x, wt = np.polynomial.legendre.leggauss(n)
    a = np.asarray(a, dtype=np.float64)[..., None]
    b = np.asarray(b, dtype=np.float64)[..., None]
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * wt


def lut_quadrature(n_dot_v: float, roughness: float, geometry: str = "smith-schlick",
                   order: int = 24) -> tuple[float, float]:
    """(A, B) of the split-sum LUT by composite Gauss-Legendre over the half-vector hemisphere.

    A = int D G (1-Fc) (V.H) / NV [L.z > 0] dw_h (and B with Fc), i.e. the integral of
    D G F / (4 NL NV) NL dw_l written over h (dw_l = 4 V.H dw_h). theta_h runs over rings
    graded geometrically in alpha (D's width) with breaks where the horizon cut starts and
    ends; each ring's azimuth is cut where L.z = 2 (V.H) H.z - V.z = 0.
    """
    alpha = roughness * roughness
    nv = max(n_dot_v, 1e-3)
    sv = np.sqrt(1 - nv * nv)
    theta_v = np.arccos(nv)
    t_full, t_none = np.pi / 4 - theta_v / 2, np.pi / 4 + theta_v / 2
    edges = {0.0, t_full, t_none}
    t = max(alpha, 1e-7) / 32
    while t < t_none:
        edges.add(t)
        t *= 1.5
    edges = np.array(sorted(e for e in edges if e <= t_none))
    g = GEOMETRY[geometry]
    th, wth = _gauss(order, edges[:-1], edges[1:])
    th, wth = th.ravel(), wth.ravel()
    st, ct = np.sin(th), np.cos(th)
    # L.z > 0  <=>  sv sin(2 th) cos(phi) > -nv cos(2 th)
    cos_cut = np.clip(-nv * np.cos(2 * th) / (sv * np.sin(2 * th)), -1, 1)
    phi, wphi = _gauss(2 * order, np.zeros_like(th), np.arccos(cos_cut))
    h = np.stack(np.broadcast_arrays(st[:, None] * np.cos(phi), st[:, None] * np.sin(phi),
                                     ct[:, None]), axis=-1)
    vh = h[..., 0] * sv + h[..., 2] * nv
    nl = np.maximum(2 * vh * h[..., 2] - nv, 0.0)
    f = ggx_d(h[..., 2], alpha) * g(nv, nl, alpha) * vh / nv
    fc = (1 - vh) ** 5
    # dw_h = sin th dth dphi; phi in [-cut, cut] is twice [0, cut] (symmetric in y)
    wgt = 2 * (wth * st)[:, None] * wphi
    return float(np.sum(wgt * f * (1 - fc))), float(np.sum(wgt * f * fc))


def lut_hammersley(n_dot_v: float, roughness: float, samples: int,
                   geometry: str = "smith-schlick") -> tuple[float, float]:
    """The seed's estimator (GGX-sampled H, Hammersley, divide by all samples) in float64."""
    alpha = roughness * roughness
    nv = max(n_dot_v, 1e-3)
    v = np.array([np.sqrt(1 - nv * nv), 0.0, nv])
    h = ggx_half_vectors(hammersley(samples), alpha)
    vh = h @ v
    lz = 2 * vh * h[:, 2] - v[2]
    ok = lz > 0
    nl = np.where(ok, lz, 0.0)
    gvis = GEOMETRY[geometry](nv, nl, alpha) * vh / (h[:, 2] * nv)
    fc = (1 - vh) ** 5
    a = np.sum(np.where(ok, (1 - fc) * gvis, 0.0)) / samples
    b = np.sum(np.where(ok, fc * gvis, 0.0)) / samples
    return float(a), float(b)


def uniform_hemisphere(n_dot_v: float, samples: int, seed: int = 0):
    """(NV, V, L, H) for ``samples`` directions L uniform on the hemisphere around n = +z (pdf
    1 / 2π) and V in the xz-plane at N·V = max(n_dot_v, 1e-3); H the unit half vectors."""
    rng = np.random.default_rng(seed)
    nv = max(n_dot_v, 1e-3)
    v = np.array([np.sqrt(1 - nv * nv), 0.0, nv])
    z, ph = rng.random(samples), 2 * np.pi * rng.random(samples)
    rr = np.sqrt(np.maximum(0, 1 - z * z))
    l = np.stack([rr * np.cos(ph), rr * np.sin(ph), z], axis=1)
    h = l + v
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    return nv, v, l, h


def lut_monte_carlo(n_dot_v: float, roughness: float, samples: int, seed: int = 0,
                    geometry: str = "smith-schlick") -> tuple[float, float, float]:
    """(A, B, standard error of A) from uniform random L on the hemisphere: checks the others."""
    alpha = roughness * roughness
    # uniform hemisphere L: pdf 1 / (2 pi); the integrand per dw_l is D G F / (4 NV)
    nv, v, l, hvec = uniform_hemisphere(n_dot_v, samples, seed)
    vh = hvec @ v
    f = ggx_d(hvec[:, 2], alpha) * GEOMETRY[geometry](nv, l[:, 2], alpha) / (4 * nv)
    fc = (1 - vh) ** 5
    est_a = f * (1 - fc) * 2 * np.pi
    est_b = f * fc * 2 * np.pi
    return float(est_a.mean()), float(est_b.mean()), float(est_a.std() / np.sqrt(samples))
