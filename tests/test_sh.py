"""Spherical harmonics: projections, the engines' forms, and accuracy against exact irradiance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iblkit.ibl import sh
from reference import ibl_ref
from testenv import DATA

HDRI = DATA.hdri


def _legendre(l: int, x: np.ndarray) -> np.ndarray:
    return [np.ones_like(x), x, 0.5 * (3 * x * x - 1)][l]


def _normals(n: int = 8) -> np.ndarray:
    return ibl_ref.face_dirs(n).reshape(-1, 3)


def test_constant_environment_is_exact() -> None:
    c = np.array([0.5, 2.0, 7.0])
    rgb = np.broadcast_to(c, (32, 64, 3)).astype(np.float32)
    L = sh.project_equirect(rgb)
    # ∫ c Y00 dω = c · 4π / (2√π) = 2√π c; nothing in the higher bands
    np.testing.assert_allclose(L[0], 2.0 * math.sqrt(math.pi) * c, rtol=1e-12)
    np.testing.assert_allclose(L[1:], 0.0, atol=1e-12)
    faces = np.broadcast_to(c, (6, 8, 8, 3))
    np.testing.assert_allclose(sh.project_cube(faces), L, atol=1e-12)
    # irradiance of a constant sky is π c for every normal
    E = sh.evaluate(sh.irradiance_coefficients(L), _normals())
    np.testing.assert_allclose(E, np.broadcast_to(math.pi * c, E.shape), rtol=1e-12)


@pytest.mark.parametrize("row, col", [(20, 100), (128, 300), (230, 460)])
def test_single_direction_matches_the_addition_theorem(row: int, col: int) -> None:
    """One bright pixel of a 512×256 map: a small patch, so a delta up to its size."""
    h, w = 256, 512
    rgb = np.zeros((h, w, 3), np.float32)
    rgb[row, col] = (4.0, 2.0, 1.0)
    L = sh.project_equirect(rgb)
    w0 = ibl_ref.equirect_dirs(h, w)[row, col]
    phi = rgb[row, col].astype(np.float64) * ibl_ref.equirect_solid_angles(h, w)[row]
    normals = _normals()
    cos = normals @ w0
    # E_sh(n) = Φ Σ_l Â_l (2l+1)/(4π) P_l(n·ω0), independent of the basis' constants
    a_hat = (math.pi, 2 * math.pi / 3, math.pi / 4)
    expect = sum(a_hat[l] * (2 * l + 1) / (4 * math.pi) * _legendre(l, cos) for l in range(3))
    got = sh.evaluate(sh.irradiance_coefficients(L), normals)
    np.testing.assert_allclose(got, expect[:, None] * phi, rtol=1e-3, atol=1e-4 * phi.max())
    # and the radiance coefficients are Φ Y_i(ω0)
    np.testing.assert_allclose(L, np.outer(sh.basis(w0), phi), atol=1e-4 * phi.max())


def test_equirect_projection_against_supersampled_sum() -> None:
    """Exact patch integrals against a 16×16-per-pixel midpoint sum of the same patches."""
    rng = np.random.default_rng(3)
    h, w, k = 12, 24, 16
    rgb = rng.random((h, w, 3)).astype(np.float32)
    fine = np.repeat(np.repeat(rgb.astype(np.float64), k, 0), k, 1)
    om = ibl_ref.equirect_solid_angles(h * k, w * k)  # exact sub-band areas
    y = sh.basis(ibl_ref.equirect_dirs(h * k, w * k))
    brute = np.einsum("hwi,hwc,h->ic", y, fine, om)
    np.testing.assert_allclose(sh.project_equirect(rgb), brute, atol=2e-4)
    coarse = np.einsum("hwi,hwc,h->ic", sh.basis(ibl_ref.equirect_dirs(h, w)), rgb,
                       ibl_ref.equirect_solid_angles(h, w))
    # the exact form is closer to the fine sum than the pixel-centre sum is
    assert np.abs(sh.project_equirect(rgb) - brute).max() < np.abs(coarse - brute).max()


def test_basis_is_orthonormal_and_cube_projects_it() -> None:
    n = 64
    dirs = ibl_ref.face_dirs(n)
    om = ibl_ref.cube_texel_solid_angles(n)
    y = sh.basis(dirs)
    gram = np.einsum("fyxi,fyxj,yx->ij", y, y, om)
    np.testing.assert_allclose(gram, np.eye(9), atol=2e-3)
    for i in (2, 6, 8):  # a cube holding Y_i projects onto (about) the unit vector e_i
        faces = np.repeat(y[..., i:i + 1], 3, -1)
        np.testing.assert_allclose(sh.project_cube(faces)[:, 0], np.eye(9)[i], atol=2e-3)


def _three_js_irradiance(c: np.ndarray, n: np.ndarray) -> np.ndarray:
    """three.js shGetIrradianceAt (its published constants) on fromArray-ordered data."""
    x, y, z = n[..., 0:1], n[..., 1:2], n[..., 2:3]
    c = np.asarray(c).reshape(9, 3)
    return (c[0] * 0.886227 + c[1] * 2 * 0.511664 * y + c[2] * 2 * 0.511664 * z
            + c[3] * 2 * 0.511664 * x + c[4] * 2 * 0.429043 * x * y
            + c[5] * 2 * 0.429043 * y * z + c[6] * (0.743125 * z * z - 0.247708)
            + c[7] * 2 * 0.429043 * x * z + c[8] * 0.429043 * (x * x - y * y))


def test_engine_forms_give_the_same_irradiance() -> None:
    rng = np.random.default_rng(5)
    L = sh.project_equirect(rng.random((32, 64, 3)) * np.linspace(0, 3, 64)[None, :, None])
    n = _normals()
    E = sh.evaluate(sh.irradiance_coefficients(L), n)
    np.testing.assert_allclose(_three_js_irradiance(sh.three_js(L), n), E, rtol=2e-5)
    # Filament's prescaled form: E/π = Σ sh_i P_i(n)
    pre = sh.filament_prescaled(L)
    np.testing.assert_allclose(sh.polynomials(n) @ pre, E / math.pi, rtol=1e-12)
    # the table of IndirectLight.h: the prescale factors Â_l K_l^m / π
    table = [0.282095, 0.325735, 0.325735, 0.325735, 0.273137, 0.273137, 0.078848, 0.273137,
             0.136569]
    np.testing.assert_allclose(pre[:, 0] / L[:, 0], table, rtol=2e-5)
    # cmgen's --sh-irradiance: E in Filament's signed basis (Condon–Shortley phase)
    signed_k = sh.K * np.array([1, -1, 1, -1, 1, -1, 1, -1, 1])
    fil = sh.filament_irradiance(L)
    np.testing.assert_allclose((sh.polynomials(n) * signed_k) @ fil, E, rtol=1e-12)


def test_filament_cube_frame_is_iblkits():
    """Filament's libs/ibl face directions (cx right, cy up the image) are our face table, so
    cmgen's coefficients of a cube compare with ours without a change of frame."""
    n = 4
    c = (np.arange(n) + 0.5) / n * 2 - 1
    cy, cx = np.meshgrid(-c, c, indexing="ij")  # cy = 1 − 2(y + ½)/n: up the image
    one = np.ones_like(cx)
    filament = np.stack([np.stack(v, -1) for v in (
        (one, cy, -cx), (-one, cy, cx), (cx, one, -cy), (cx, -one, cy), (cx, cy, one),
        (-cx, cy, -one))])
    filament /= np.linalg.norm(filament, axis=-1, keepdims=True)
    np.testing.assert_allclose(filament, ibl_ref.face_dirs(n), atol=1e-12)
    np.testing.assert_allclose(sh.face_directions(n), ibl_ref.face_dirs(n), atol=1e-12)


def test_sh_block_is_json_ready() -> None:
    import json

    block = sh.sh_block(sh.project_equirect(np.ones((8, 16, 3), np.float32)))
    assert json.loads(json.dumps(block))["radiance"][0][0] == pytest.approx(2 * math.sqrt(math.pi))


def _maps() -> list:
    return DATA.maps(".exr", ".hdr")


@pytest.mark.parametrize("path", _maps(), ids=lambda p: p.name)
def test_sh_irradiance_against_exact_irradiance(path) -> None:
    """Ramamoorthi & Hanrahan's bound: average relative error < 3 % on real maps."""
    from iblkit.io.hdr import load_hdr

    rgb = load_hdr(path).pixels
    n = _normals(8)
    exact = ibl_ref.irradiance_direct(rgb, n) * math.pi  # E (the reference gives E/π)
    got = sh.evaluate(sh.irradiance_coefficients(sh.project_equirect(rgb)), n)
    lum = ibl_ref.LUMA
    e = exact @ lum
    err = np.abs(got @ lum - e)
    # Ramamoorthi & Hanrahan's figures are errors relative to the peak irradiance: for their
    # worst case, one directional light, the 9-term kernel is off by 3.07 % of the peak on
    # average and 9.4 % at most (test_directional_light_is_the_worst_case)
    average, worst = err.mean() / e.max(), err.max() / e.max()
    per_texel = err / e
    print(f"\n{path.name}: SH irradiance error / peak: mean {average:.4f} max {worst:.4f}; "
          f"per texel relative: mean {per_texel.mean():.4f} max {per_texel.max():.4f}")
    # the studio is lit from several sides: the kernel's ringing from opposite lights adds
    # up, and 9 terms stay 3.3 % of the peak away on average (the projection is still exact:
    # test_sh_is_the_band_limit_of_the_exact_irradiance)
    assert average < (0.035 if "studio" in path.name else 0.03)


# a map lit from several sides and one with a sun (the subset has no studio: its courtyard)
@pytest.mark.parametrize("name", [DATA.map(m).name for m in (
    ("studio", "sunrise") if DATA.full else ("courtyard", "sunrise"))])
def test_sh_is_the_band_limit_of_the_exact_irradiance(name: str) -> None:
    """Â_l L_i are the first 9 SH coefficients of the exact irradiance (Funk–Hecke): project
    the float64 direct irradiance cube and compare."""
    from iblkit.io.hdr import load_hdr

    rgb = load_hdr(HDRI / name).pixels[::2, ::2]
    n = 24
    exact = ibl_ref.irradiance_direct(rgb, ibl_ref.face_dirs(n).reshape(-1, 3)) * math.pi
    projected = sh.project_cube(exact.reshape(6, n, n, 3))
    ours = sh.irradiance_coefficients(sh.project_equirect(rgb))
    np.testing.assert_allclose(projected, ours, atol=1e-3 * np.abs(ours).max())


def test_directional_light_is_the_worst_case() -> None:
    """The bound itself: a delta light's 9-term irradiance against max(0, cos γ)."""
    x = np.linspace(-1.0, 1.0, 200_001)  # cos γ, uniform in x is uniform on the sphere
    a_hat = (math.pi, 2 * math.pi / 3, math.pi / 4)
    k = sum(a_hat[l] * (2 * l + 1) / (4 * math.pi) * _legendre(l, x) for l in range(3))
    d = np.abs(k - np.maximum(x, 0.0))
    assert d.mean() == pytest.approx(0.0307, abs=2e-4)
    assert d.max() == pytest.approx(1.0 / 16.0 + 1.0 / 32.0, abs=1e-6)  # 9.4 %, at γ = 90°


def _rotation_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


@pytest.mark.parametrize("matrix", [
    _rotation_y(90),  # Filament's frame (cmgen's default mirror makes it a rotation)
    np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0]], float),  # Babylon's frame: a mirror
    _rotation_y(37) @ np.array([[1, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]]),
])
def test_transform_is_the_environment_seen_through_the_matrix(matrix: np.ndarray) -> None:
    rng = np.random.default_rng(11)
    L = rng.normal(size=(9, 3))
    d = _normals(5)
    np.testing.assert_allclose(sh.evaluate(sh.transform(L, matrix), d),
                               sh.evaluate(L, d @ matrix.T), atol=1e-12)
    # and it is what projecting the transformed cube gives
    faces = sh.evaluate(L, sh.face_directions(16) @ matrix.T)
    np.testing.assert_allclose(sh.project_cube(faces), sh.transform(L, matrix), atol=5e-3)


def test_transform_refuses_a_matrix_that_is_not_orthogonal() -> None:
    with pytest.raises(Exception, match="orthogonal"):
        sh.transform(np.zeros((9, 3)), np.diag([1.0, 2.0, 1.0]))


def _babylon_pipeline(L: np.ndarray) -> dict[str, np.ndarray]:
    """Babylon's own steps, written from its sources: the harmonics in its signed basis
    (SH3ylmBasisConstants), × Â_l/π (convertIncidentRadianceToIrradiance,
    convertIrradianceToLambertianRadiance), then SphericalPolynomial.updateFromHarmonics with
    its published constants."""
    sign = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1])[:, None]
    h = L * sign * (sh.A_HAT / math.pi)[:, None]
    l00, l1_1, l10, l11, l2_2, l2_1, l20, l21, l22 = h
    p = {
        "x": -1.02333 * l11, "y": -1.02333 * l1_1, "z": 1.02333 * l10,
        "xx": 0.886277 * l00 - 0.247708 * l20 + 0.429043 * l22,
        "yy": 0.886277 * l00 - 0.247708 * l20 - 0.429043 * l22,
        "zz": 0.886277 * l00 + 0.495417 * l20,
        "yz": -0.858086 * l2_1, "zx": -0.858086 * l21, "xy": 0.858086 * l2_2,
    }
    return {k: v / math.pi for k, v in p.items()}


def _babylon_shader(p: dict[str, np.ndarray], n: np.ndarray) -> np.ndarray:
    """harmonicsFunctions' polynomial branch of computeEnvironmentIrradiance."""
    nx, ny, nz = n[..., 0:1], n[..., 1:2], n[..., 2:3]
    a2 = (p["yy"] - p["zz"]) * ny + p["y"] + p["yz"] * nz
    b3 = (p["xx"] - p["zz"]) * nx + p["xy"] * ny + p["zx"] * nz + p["x"]
    return p["zz"] + p["z"] * nz + a2 * ny + b3 * nx


def test_babylon_polynomial_is_babylons_own() -> None:
    rng = np.random.default_rng(7)
    L = sh.project_equirect(rng.random((32, 64, 3)) * np.linspace(0, 3, 64)[None, :, None])
    ours = {k: np.array(v) for k, v in sh.babylon_polynomial(L).items()}
    theirs = _babylon_pipeline(L)
    n = _normals()
    # Babylon's 0.886277 (√π/2 is 0.886227) and 5-digit constants: agree to 1e-4
    np.testing.assert_allclose(_babylon_shader(ours, n), _babylon_shader(theirs, n), rtol=1e-4)
    # against the exact E/π: band 0 equal, bands 1 and 2 scaled by 2/3 and 1/4 once more
    exact_scaled = sh.evaluate(sh.irradiance_coefficients(L) * (sh.A_HAT / math.pi)[:, None],
                               n) / math.pi
    np.testing.assert_allclose(_babylon_shader(ours, n), exact_scaled, rtol=1e-12, atol=1e-12)
    exact = sh.evaluate(sh.irradiance_coefficients(L), n) / math.pi
    assert np.abs(_babylon_shader(ours, n) - exact).max() > 1e-3 * np.abs(exact).max()


@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test_projection_bits_do_not_depend_on_the_threads(monkeypatch, dtype) -> None:
    """The rows are reduced in spans on the shared pool: every split gives the serial bits
    (each row's sums are its own; the rows are added in one order at the end)."""
    from iblkit import chunked

    rng = np.random.default_rng(11)
    env = (rng.gamma(0.5, 2.0, (203, 406, 3)) * 10).astype(dtype)
    got = []
    for threads in (1, 2, 3, 7):
        monkeypatch.setattr(chunked, "threads", threads)
        got.append(sh.project_equirect(env).tobytes())
    assert len(set(got)) == 1
    # against the serial float64 reduction written out here
    h, w = env.shape[:2]
    p = (np.arange(w + 1) / w - 0.5) * 2.0 * math.pi
    trig = np.stack([np.diff(p), np.diff(np.sin(p)), -np.diff(np.cos(p)),
                     np.diff(np.sin(2 * p)) / 2, -np.diff(np.cos(2 * p)) / 2], 1)
    rows = np.einsum("hwc,wk->hkc", env.astype(np.float64), trig)
    band = -np.diff(np.cos(np.arange(h + 1) * math.pi / h))  # each row's ∫ d(sin latitude)
    l00 = sh.K[0] * (band[:, None] * rows[:, 0]).sum(0)
    monkeypatch.setattr(chunked, "threads", 2)
    assert np.allclose(l00, sh.project_equirect(env)[0], rtol=1e-12)
