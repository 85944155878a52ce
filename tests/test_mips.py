"""Mip chains: filters, sizes, colour space, alpha weighting, normals, 16-bit precision."""

from __future__ import annotations

import numpy as np
import pytest

from iblkit.texture import mips
from reference import mips_ref as ref


def test_kernels_analytic_values():
    x = np.array([0.0, 1.0, 2.0, 0.5, 1.5, 2.5])
    # Mitchell B = C = 1/3: k(0) = 8/9, k(1) = 1/18, zero from 2 on.
    np.testing.assert_allclose(mips.mitchell(x)[:3], [8 / 9, 1 / 18, 0.0], atol=1e-12)
    # Catmull-Rom interpolates: 1 at 0, 0 at the other integers.
    np.testing.assert_allclose(mips.catmull_rom(x)[:3], [1.0, 0.0, 0.0], atol=1e-12)
    for kernel in (mips.mitchell, mips.catmull_rom):
        # Partition of unity: integer-spaced taps sum to 1 for every phase.
        for phase in np.linspace(0, 1, 7):
            assert kernel(phase + np.arange(-3, 4)).sum() == pytest.approx(1.0, abs=1e-12)
    ref_vals = [ref.mitchell_netravali(v) for v in x]
    np.testing.assert_allclose(mips.mitchell(x), ref_vals, atol=1e-12)


@pytest.mark.parametrize(
    ("size", "expected"),
    [
        ((1, 1), [(4, 4), (2, 2), (1, 1)]),
        ((3, 5), [(4, 8), (2, 4), (1, 2), (1, 1)]),
        ((1000, 1), [(1000, 4), (500, 2), (250, 1), (125, 1), (62, 1), (31, 1), (15, 1),
                     (7, 1), (3, 1), (1, 1)]),
        ((4097, 3), None),
        ((1023, 1024), None),
    ],
)
def test_level_sizes(size, expected):
    got = mips.level_sizes(*size)
    assert got == ref.chain_sizes(*size)
    if expected is not None:
        assert got == expected
    assert got[0][0] % 4 == 0 and got[0][1] % 4 == 0
    assert got[-1] == (1, 1)


@pytest.mark.parametrize(
    ("shape", "out"),
    [((16, 16), (8, 8)), ((9, 125), (4, 62)), ((5, 3), (8, 4)), ((1, 7), (1, 3)), ((6, 1), (3, 4))],
)
def test_resample_matches_dense_reference(shape, out):
    rng = np.random.default_rng(1)
    img = rng.random((*shape, 3)).astype(np.float32)
    got = mips.resample(img, out[1], out[0])
    want = ref.resize(img, out[1], out[0])
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, atol=2e-6)


def test_constant_image_stays_constant_everywhere():
    # Clamp-to-edge with normalised weights: no darkening at the borders.
    img = np.full((13, 10, 1), 0.3, np.float32)
    for level in mips.linear_chain(img):
        np.testing.assert_allclose(level, 0.3, atol=1e-6)


def test_srgb_curve_exact():
    c = np.array([0.0, 0.04045, 0.5, 1.0], np.float32)
    np.testing.assert_allclose(
        mips.srgb_to_linear(c), [0.0, 0.04045 / 12.92, ((0.555) / 1.055) ** 2.4, 1.0], rtol=1e-6
    )
    v = np.linspace(0, 1, 1001, dtype=np.float32)
    np.testing.assert_allclose(mips.srgb_to_linear(mips.linear_to_srgb(v)), v, atol=2e-6)
    np.testing.assert_allclose(mips.linear_to_srgb(v), ref.srgb_encode(v), atol=2e-6)


def test_checkerboard_filters_in_linear_light():
    # 0/255 checkerboard: the average light is 0.5 linear, i.e. sRGB 188, not 128.
    board = (np.indices((64, 64)).sum(axis=0) % 2).astype(np.float32)
    rgb = mips.srgb_to_linear(np.repeat(board[..., None], 3, axis=2))
    level1 = mips.color_chain(rgb, None)[1][0]
    srgb8 = mips.quantize_u8(mips.linear_to_srgb(level1))
    assert np.all(srgb8[2:-2, 2:-2] == 188)
    assert abs(float(ref.srgb_encode(0.5)) * 255 - 188) < 0.5


def test_color_chain_matches_reference_with_alpha():
    rng = np.random.default_rng(2)
    rgba = rng.random((20, 28, 4)).astype(np.float32)
    rgba[..., 3] = np.where(rgba[..., 3] < 0.3, 0.0, rgba[..., 3])  # some fully clear texels
    chain = mips.color_chain(mips.srgb_to_linear(rgba[..., :3]), rgba[..., 3:4])
    want = ref.color_chain(rgba)
    assert len(chain) == len(want)
    for (rgb, a), w in zip(chain, want, strict=True):
        np.testing.assert_allclose(mips.linear_to_srgb(rgb), w[..., :3], atol=2e-5)
        np.testing.assert_allclose(a, w[..., 3:], atol=2e-6)


def test_transparent_texel_does_not_bleed():
    rgb = np.zeros((16, 16, 3), np.float32)
    rgb[..., 1] = 1.0  # green everywhere ...
    rgb[7, 7] = (1.0, 0.0, 0.0)  # ... except one red texel that is fully transparent
    alpha = np.ones((16, 16, 1), np.float32)
    alpha[7, 7] = 0.0
    for level_rgb, _ in mips.color_chain(rgb, alpha)[1:]:
        assert float(level_rgb[..., 0].max()) < 1e-6
    # Without alpha weighting the red would show up around (3, 3) of level 1.
    plain = mips.color_chain(rgb, None)[1][0]
    assert float(plain[..., 0].max()) > 0.1


def _random_normals(shape, seed=3):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(*shape, 3))
    v[..., 2] = np.abs(v[..., 2]) + 0.5
    return (v / np.linalg.norm(v, axis=2, keepdims=True)).astype(np.float32)


def test_normals_renormalised_and_match_reference():
    v = _random_normals((24, 20))
    chain = mips.normal_chain(v)
    want = ref.normal_chain(v)
    for got, w in zip(chain, want, strict=True):
        np.testing.assert_allclose(np.linalg.norm(got, axis=2), 1.0, atol=1e-5)
        np.testing.assert_allclose(got, w, atol=1e-5)
        # After quantisation the decoded vectors are unit length within the 8-bit step.
        q = mips.quantize_u8(got * 0.5 + 0.5).astype(np.float64) / 255 * 2 - 1
        assert np.max(np.abs(np.linalg.norm(q, axis=2) - 1)) < 2 * np.sqrt(3) / 255


def test_decode_normals_flip_and_rebuilt_z():
    texel = np.array([[[0.75, 0.25, 0.0]]], np.float32)  # x = 0.5, y = -0.5 (DirectX)
    v = mips.decode_normals(texel, has_z=False, flip_y=True)
    np.testing.assert_allclose(v[0, 0], [0.5, 0.5, np.sqrt(0.5)], atol=1e-6)
    v = mips.decode_normals(texel, has_z=False, flip_y=False)
    np.testing.assert_allclose(v[0, 0], [0.5, -0.5, np.sqrt(0.5)], atol=1e-6)
    # A zero vector becomes the flat normal instead of NaN.
    flat = mips.decode_normals(np.full((1, 1, 3), 0.5, np.float32), has_z=True, flip_y=False)
    np.testing.assert_allclose(flat[0, 0], [0, 0, 1])


def test_16_bit_precision_kept_through_filtering():
    rng = np.random.default_rng(4)
    u16 = rng.integers(0, 65536, size=(18, 22, 1), dtype=np.uint16)
    data = u16.astype(np.float32) / 65535
    chain = mips.linear_chain(data)
    want = ref.linear_chain(u16.astype(np.float64) / 65535)
    for got, w in zip(chain, want, strict=True):
        np.testing.assert_allclose(got, w, atol=2e-6)  # far below one 8-bit step (3.9e-3)
    # The same chain from 8-bit-reduced input is measurably different: precision matters here.
    coarse = ref.linear_chain(np.round(u16.astype(np.float64) / 257) / 255)
    assert np.max(np.abs(coarse[1] - want[1])) > 1e-4


def test_quantize_rounds_to_nearest():
    vals = np.array([0.0, 0.4 / 255, 0.6 / 255, 254.6 / 255, 1.2, -0.1])
    assert mips.quantize_u8(vals).tolist() == [0, 0, 1, 255, 255, 0]
