"""Order-2 spherical harmonics (9 coefficients × RGB) of an environment's radiance.

Convention (docs/ibl.md, "Spherical harmonics"): the real, orthonormal SH basis
(∫ Y_i² dω = 1) without the Condon–Shortley phase, as functions of iblkit's world direction
d = (x, y, z) (+Y up; the equirect and face orientation of docs/architecture.md), in the
order i = l(l+1)+m:

    Y0 = K0·1, Y1 = K1·y, Y2 = K1·z, Y3 = K1·x, Y4 = K2·xy, Y5 = K2·yz,
    Y6 = K20·(3z²−1), Y7 = K2·xz, Y8 = K22·(x²−y²)

``radiance`` coefficients are L_i = ∫ L(ω) Y_i(ω) dω, nothing folded in. The irradiance
E(n) = ∫ L max(0, n·ω) dω is Σ Â_l L_i Y_i(n) with Ramamoorthi–Hanrahan's Â_l = π, 2π/3, π/4.
All sums are float64.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from iblkit import chunked
from iblkit.errors import InputError

#: Normalisation constants of the 9 basis functions (orthonormal, no Condon–Shortley sign).
K = np.array([
    0.5 * math.sqrt(1.0 / math.pi),
    math.sqrt(3.0 / (4.0 * math.pi)), math.sqrt(3.0 / (4.0 * math.pi)),
    math.sqrt(3.0 / (4.0 * math.pi)),
    math.sqrt(15.0 / (4.0 * math.pi)), math.sqrt(15.0 / (4.0 * math.pi)),
    math.sqrt(5.0 / (16.0 * math.pi)),
    math.sqrt(15.0 / (4.0 * math.pi)), math.sqrt(15.0 / (16.0 * math.pi)),
])
#: The band of each coefficient.
BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
#: Ramamoorthi–Hanrahan's clamped-cosine convolution factors Â_l per coefficient.
A_HAT = np.array([math.pi, 2.0 * math.pi / 3.0, math.pi / 4.0])[BAND]
#: Filament's basis carries the Condon–Shortley phase: negative for odd m.
FILAMENT_SIGN = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1], np.float64)
NAMES = ("L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22")
_ROWS = 64  # equirect rows per float64 block


def polynomials(d: np.ndarray) -> np.ndarray:
    """(..., 3) unit directions → (..., 9) basis polynomials (the Y_i without K)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3.0 * z * z - 1.0, x * z,
                     x * x - y * y], -1)


def basis(d: np.ndarray) -> np.ndarray:
    """(..., 3) unit directions → (..., 9) orthonormal basis values Y_i(d)."""
    return polynomials(np.asarray(d, np.float64)) * K


def project_equirect(rgb: np.ndarray) -> np.ndarray:
    """(9, 3) radiance coefficients of an (H, W, ≥3) equirect, each pixel a constant patch.

    The basis is integrated exactly over each pixel's patch (dω = d(sin lat) dφ), so a
    constant map has exactly zero higher bands. Every basis function is a function of latitude
    times one of 1, cos φ, sin φ, cos 2φ, sin 2φ, so each row is first reduced to its sums
    against those φ-integrals and the map is read once.
    """
    if rgb.ndim != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1 or rgb.shape[2] < 3:
        raise InputError("spherical harmonics", f"expected an (H, W, 3) image, got {rgb.shape}")
    h, w = rgb.shape[:2]
    p = (np.arange(w + 1) / w - 0.5) * 2.0 * math.pi  # column edges
    trig = np.stack([np.diff(p), np.diff(np.sin(p)), -np.diff(np.cos(p)),
                     np.diff(np.sin(2 * p)) / 2, -np.diff(np.cos(2 * p)) / 2], 1)
    rows = np.empty((h, 5, 3))

    def reduce_rows(a: int, b: int) -> None:  # each row's sums are its own: any split, same bits
        for r0 in range(a, b, _ROWS):
            r1 = min(b, r0 + _ROWS)
            block = np.asarray(rgb[r0:r1, :, :3], np.float64)
            rows[r0:r1] = np.matmul(block.transpose(0, 2, 1), trig).transpose(0, 2, 1)

    # row spans on the shared pool: the float64 conversion and matmul free the GIL
    chunked.for_spans(reduce_rows, h, _ROWS)
    s = np.clip(np.cos(np.arange(h + 1) * math.pi / h), -1.0, 1.0)  # sin(lat) at row edges
    c = np.sqrt(1.0 - s * s)

    def band(f: np.ndarray) -> np.ndarray:  # ∫ over each row band (top edge to bottom edge)
        return (f[:-1] - f[1:])[:, None]

    one, sy = band(s), band(s * s / 2)  # ∫1, ∫s
    cz = band((s * c + np.arcsin(s)) / 2)  # ∫√(1−s²)
    sc = band(-(c ** 3) / 3)  # ∫s√(1−s²)
    cc = band(s - s ** 3 / 3)  # ∫(1−s²)
    ss = band(s ** 3 / 3)  # ∫s²
    t0, tc, ts, tc2, ts2 = (rows[:, k] for k in range(5))
    terms = [one * t0, sy * t0, cz * ts, cz * tc, sc * tc, sc * ts,
             (1.5 * cc - one) * t0 - 1.5 * cc * tc2, 0.5 * cc * ts2,
             (0.5 * cc - ss) * t0 + 0.5 * cc * tc2]
    return np.stack([t.sum(0) for t in terms]) * K[:, None]


def face_directions(n: int) -> np.ndarray:
    """(6, n, n, 3) unit directions of texel centres, faces +X, −X, +Y, −Y, +Z, −Z."""
    cc = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    t, s = np.meshgrid(cc, cc, indexing="ij")
    one = np.ones_like(s)
    d = np.stack([np.stack(v, -1) for v in (
        (one, -t, -s), (-one, -t, s), (s, one, t), (s, -one, -t), (s, -t, one), (-s, -t, -one))])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def texel_solid_angles(n: int) -> np.ndarray:
    """(n, n) exact solid angle of each texel of a face (the area-element integral)."""
    e = np.linspace(-1.0, 1.0, n + 1)
    y, x = np.meshgrid(e, e, indexing="ij")
    a = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return a[1:, 1:] - a[1:, :-1] - a[:-1, 1:] + a[:-1, :-1]


def project_cube(faces: np.ndarray) -> np.ndarray:
    """(9, 3) radiance coefficients of a (6, n, n, ≥3) cube, texel centres weighted by their
    exact solid angles."""
    if faces.ndim != 4 or faces.shape[0] != 6 or faces.shape[1] != faces.shape[2]:
        raise InputError("spherical harmonics", f"expected (6, n, n, 3) faces, got {faces.shape}")
    n = faces.shape[1]
    omega = texel_solid_angles(n)
    dirs = face_directions(n)
    out = np.zeros((9, 3))
    for f in range(6):
        y = basis(dirs[f]) * omega[..., None]
        out += np.einsum("yxi,yxc->ic", y, np.asarray(faces[f, ..., :3], np.float64))
    return out


def irradiance_coefficients(radiance: np.ndarray) -> np.ndarray:
    """SH coefficients of the irradiance E (cosine lobe folded in, no 1/π): Â_l · L_i."""
    return np.asarray(radiance, np.float64) * A_HAT[:, None]


def evaluate(coeffs: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Σ c_i Y_i(d): (9, 3) coefficients at (..., 3) unit directions → (..., 3)."""
    return basis(d) @ np.asarray(coeffs, np.float64)


def three_js(radiance: np.ndarray) -> list[float]:
    """three.js ``SphericalHarmonics3.fromArray`` input (27 floats, coefficient-major).

    three.js stores radiance coefficients in this same basis and order; its
    ``getIrradianceAt`` and the shader's ``shGetIrradianceAt`` apply Â_l · K themselves and
    give E (the Lambert BRDF's 1/π comes later in its shading).
    """
    return [float(v) for v in np.asarray(radiance, np.float64).reshape(-1)]


def filament_irradiance(radiance: np.ndarray) -> np.ndarray:
    """What Filament's ``cmgen --sh-irradiance --sh-window=no`` prints: the SH of E in
    Filament's basis, which has the Condon–Shortley sign (negative for odd m)."""
    return irradiance_coefficients(radiance) * FILAMENT_SIGN[:, None]


def filament_prescaled(radiance: np.ndarray) -> np.ndarray:
    """``IndirectLight::Builder::irradiance(3, sh)`` input (cmgen ``--sh-irradiance
    --sh-shader --sh-window=no``): L_i·Â_l·K_i/π, so that E(n)/π = Σ sh_i·P_i(n) with the
    polynomials P = (1, y, z, x, xy, yz, 3z²−1, xz, x²−y²). Filament's signed K_i times its
    signed L_i is the same product as ours, so no sign remains."""
    return irradiance_coefficients(radiance) * (K / math.pi)[:, None]


def transform(radiance: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Coefficients of the environment L'(d) = L(M d) for an orthogonal 3×3 ``matrix`` M.

    An engine whose lookup direction d means iblkit's direction M d (a rotation or a mirror)
    gets its SH from this. Each band is closed under orthogonal maps, so the 9×9 change of
    coefficients is exact: Y(Mᵀe) = Xᵀ Y(e) is solved on fixed directions and L' = Xᵀ L.
    """
    m = np.asarray(matrix, np.float64)
    if m.shape != (3, 3) or not np.allclose(m @ m.T, np.eye(3), atol=1e-9):
        raise InputError("spherical harmonics", f"expected an orthogonal 3x3 matrix, got {m}")
    e = face_directions(3).reshape(-1, 3)
    x, *_ = np.linalg.lstsq(basis(e), basis(e @ m), rcond=None)
    return x.T @ np.asarray(radiance, np.float64)


#: Babylon.js' ``SphericalPolynomial`` terms, in the order of its .env manifest.
BABYLON_TERMS = ("x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy")


def babylon_polynomial(radiance: np.ndarray) -> dict[str, list[float]]:
    """Babylon.js' ``SphericalPolynomial`` (the .env manifest's ``irradiance``), as Babylon's
    own pipeline computes it from the same environment.

    Babylon's shader (harmonicsFunctions, polynomial branch) evaluates
    x·n.x + y·n.y + z·n.z + xx·n.x² + yy·n.y² + zz·n.z² + yz·n.y·n.z + zx·n.z·n.x + xy·n.x·n.y
    as the Lambert radiance E/π. Babylon builds the terms in
    ``CubeMapToSphericalPolynomialTools.ConvertCubeMapToSphericalPolynomial``: radiance SH,
    then ``convertIncidentRadianceToIrradiance`` and ``convertIrradianceToLambertianRadiance``
    (× Â_l/π), then ``SphericalPolynomial.FromHarmonics``, whose constants fold Â_l in once
    more. Band l therefore carries (Â_l/π)² instead of Â_l/π: bands 1 and 2 come out at 2/3
    and 1/4 of the exact E/π. Every .env Babylon writes and every HDR it loads has this
    polynomial, so it is reproduced here (measured against ``HDRCubeTexture`` in
    tests/engines). With c_i = (Â_l/π)·Â_l·K_i·L_i/π, the constant c0 goes to each square
    (x²+y²+z² = 1) and c6·(3z²−1) = c6·(2z² − x² − y²). ``radiance`` must already be in
    Babylon's lookup frame (see ``transform``).
    """
    c = irradiance_coefficients(radiance) * (A_HAT / math.pi * K / math.pi)[:, None]
    terms = {
        "x": c[3], "y": c[1], "z": c[2],
        "xx": c[0] - c[6] + c[8], "yy": c[0] - c[6] - c[8], "zz": c[0] + 2.0 * c[6],
        "yz": c[5], "zx": c[7], "xy": c[4],
    }
    return {k: [float(v) for v in terms[k]] for k in BABYLON_TERMS}


def sh_block(radiance: np.ndarray) -> dict[str, Any]:
    """The manifest's ``sh`` entry: every form, rounded to 7 significant digits."""
    def rows(a: np.ndarray) -> list[list[float]]:
        return [[float(f"{v:.7g}") for v in row] for row in np.asarray(a)]

    return {
        "convention": "real orthonormal SH without Condon-Shortley phase, order 2, index "
                      "l(l+1)+m, of the world direction (+Y up; docs/ibl.md)",
        "order": NAMES,
        "radiance": rows(radiance),
        "irradiance": rows(irradiance_coefficients(radiance)),
        "filament_irradiance": rows(filament_irradiance(radiance)),
        "filament_prescaled": rows(filament_prescaled(radiance)),
    }
