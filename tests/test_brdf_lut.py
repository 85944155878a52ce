"""Split-sum BRDF LUT kernel against independent float64 quadrature and Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from iblkit.errors import UsageError
from iblkit.formats import unpack_rg16_unorm
from iblkit.gpu.textures import read_level
from iblkit.ibl.brdf_lut import brdf_lut, brdf_lut_rg16
from reference.specular_ref import lut_hammersley, lut_monte_carlo, lut_quadrature

SIZE = 256


def texel(i: int, j: int, size: int = SIZE) -> tuple[float, float]:
    return (i + 0.5) / size, (j + 0.5) / size


def checked_texels(size: int = SIZE) -> list[tuple[int, int]]:
    """A 16 x 16 sub-grid plus the grazing column, the smoothest rows and the last row."""
    grid = {(i, j) for i in range(3, size, 16) for j in range(5, size, 16)}
    grid |= {(0, j) for j in range(0, size, 2)} | {(1, j) for j in range(0, size, 8)}
    grid |= {(i, j) for i in range(0, size, 4) for j in (0, 1, size - 1)}
    return sorted(grid)


@pytest.mark.parametrize("geometry", ["smith-schlick", "height-correlated"])
def test_lut_within_5e4_of_reference(ctx, geometry):
    lut = read_level(ctx, brdf_lut(ctx, size=SIZE, geometry=geometry), 0)[0]
    worst = 0.0
    for i, j in checked_texels():
        ref = lut_quadrature(*texel(i, j), geometry, order=32)
        worst = max(worst, float(np.max(np.abs(lut[j, i] - np.array(ref)))))
    assert worst <= 5e-4


@pytest.mark.parametrize("nv, r", [(0.5, 0.5), (0.1, 0.6), (0.9, 0.3), (0.02, 0.8),
                                   (0.3, 1.0)])
def test_reference_agrees_with_monte_carlo(nv, r):
    # uniform-hemisphere MC over L shares no parametrisation with the quadrature over H
    a, b = lut_quadrature(nv, r, order=32)
    mc_a, mc_b, se = lut_monte_carlo(nv, r, 1 << 20, seed=7)
    assert abs(a - mc_a) < 5 * se + 1e-4
    assert abs(b - mc_b) < 5 * se + 1e-4


def test_reference_converged():
    for nv, r in [(0.5 / 256, 239.5 / 256), (0.002, 0.05), (0.7, 0.01)]:
        lo = np.array(lut_quadrature(nv, r, "height-correlated", order=32))
        hi = np.array(lut_quadrature(nv, r, "height-correlated", order=64))
        assert np.max(np.abs(lo - hi)) < 2e-5


def test_hammersley_estimator_is_the_seeds(ctx):
    size, n = 16, 256
    lut = read_level(ctx, brdf_lut(ctx, size=size, samples=n, estimator="hammersley"), 0)[0]
    ref = np.array([[lut_hammersley(*texel(i, j, size), n) for i in range(size)]
                    for j in range(size)])
    assert np.max(np.abs(lut - ref)) < 2e-4


def test_hammersley_1024_misses_the_target(ctx):
    # why the quadrature is the default: the seed's estimator fails 5e-4 near grazing N.V
    lut = read_level(ctx, brdf_lut(ctx, size=SIZE, samples=1024, estimator="hammersley"), 0)[0]
    errs = [np.max(np.abs(lut[j, 0] - np.array(lut_quadrature(*texel(0, j), order=32))))
            for j in range(32, 96, 4)]
    assert max(errs) > 1e-3


def test_multiscatter_layout(ctx):
    size = 16
    lut = read_level(ctx, brdf_lut(ctx, size=size, multiscatter=True,
                                   geometry="height-correlated"), 0)[0]
    for i, j in [(0, 0), (3, 7), (15, 15), (8, 2), (1, 12)]:
        a, b = lut_quadrature(*texel(i, j, size), "height-correlated", order=32)
        np.testing.assert_allclose(lut[j, i], [b, a + b], atol=5e-4)


def test_rg16_quantisation(ctx):
    size = 32
    codes = brdf_lut_rg16(ctx, size=size)
    assert codes.dtype == np.uint16 and codes.shape == (size, size, 2)
    vals = unpack_rg16_unorm(codes)
    for i, j in [(0, 0), (31, 31), (5, 20), (16, 3)]:
        ref = np.array(lut_quadrature(*texel(i, j, size), order=32))
        assert np.max(np.abs(vals[j, i] - ref)) <= 5e-4 + 0.5 / 65535


def test_bad_arguments(ctx):
    with pytest.raises(UsageError):
        brdf_lut(ctx, geometry="beckmann")
    with pytest.raises(UsageError):
        brdf_lut(ctx, estimator="random")
    with pytest.raises(UsageError):
        brdf_lut(ctx, samples=4)
