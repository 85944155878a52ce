"""The texture pipeline a band of rows at a time (texture/rows.py): the levels, floats and
quality figures do not depend on the band size, bit for bit, and the angle sums are numpy's.

One-row bands against one band for the whole image: every level of every role, resized bases
(rounded up to x4, ``max_size``), alpha-weighted colour, 16-bit sources, and the figures
that the files carry (the texture tests check the values against float64 references).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from iblkit.codecs.bc5 import decode_bc5
from iblkit.io.ldr import LdrImage
from iblkit.texture import levels as lv
from iblkit.texture import mips, quality, rows
from iblkit.texture.build import build_texture
from iblkit.texture.options import TextureOptions
from iblkit.texture.roles import Role


def _image(h: int, w: int, channels: int, dtype=np.uint8, seed: int = 0) -> LdrImage:
    rng = np.random.default_rng(seed)
    peak = np.iinfo(dtype).max
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    smooth = np.stack([np.sin(7 * x + k) * np.cos(5 * y - k) for k in range(channels)], -1)
    px = np.clip(smooth * 0.45 + 0.5 + rng.normal(0, 0.05, smooth.shape), 0, 1)
    if channels in (2, 4):  # some transparent texels
        px[..., -1] = np.where(px[..., -1] > 0.4, px[..., -1], 0.0)
    return LdrImage(np.round(px * peak).astype(dtype), 8 * np.dtype(dtype).itemsize,
                    Path("t.png"), channels in (2, 4), None)


@pytest.fixture
def one_row_bands(monkeypatch):
    def use() -> None:
        monkeypatch.setattr(rows, "BAND_TEXELS", 1)
        monkeypatch.setattr(rows, "MIN_BAND_ROWS", 1)
    return use


CASES = [
    ((67, 45, 4), np.uint8, (None, True)),   # rounded up to 68 x 48: a resized base
    ((64, 96, 3), np.uint16, (None, True)),
    ((90, 130, 2), np.uint8, (32, True)),    # max_size: the base filtered from the source
    ((40, 52, 1), np.uint8, (None, False)),
]


@pytest.mark.parametrize(("shape", "dtype", "size"), CASES)
def test_levels_do_not_depend_on_the_band_size(shape, dtype, size, one_row_bands):
    img = _image(*shape[:2], shape[2], dtype)
    makers = {
        "color": lambda: lv.color_levels(img, size)[0],
        "color opaque": lambda: lv.color_levels(img, size, keep_alpha=False)[0],
        "linear": lambda: lv.linear_levels(img, size)[0],
        "mask": lambda: lv.mask_levels(img, size),
    }
    if shape[2] >= 2:
        makers["normal"] = lambda: lv.normal_levels(img, False, size)[0]
    whole = {k: make() for k, make in makers.items()}
    one_row_bands()
    for k, make in makers.items():
        banded = make()
        assert len(banded) == len(whole[k]), k
        for a, b in zip(whole[k], banded, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=k)


def _flat(chain: list) -> np.ndarray:
    parts = [c for lv_ in chain for c in (lv_ if isinstance(lv_, tuple) else (lv_,))]
    return np.concatenate([np.ravel(c) for c in parts if c is not None])


def test_float_chains_do_not_depend_on_the_band_size(one_row_bands):
    rng = np.random.default_rng(3)
    rgba = rng.random((37, 29, 4)).astype(np.float32)
    normals = rng.normal(size=(37, 29, 3)).astype(np.float32)

    def chains() -> list[np.ndarray]:
        return [_flat(mips.color_chain(rgba[..., :3], rgba[..., 3:])),
                _flat(mips.color_chain(rgba[..., :3], None, max_size=16)),
                _flat(mips.linear_chain(rgba)), _flat(mips.normal_chain(normals)),
                mips.resample(rgba, 13, 71)]

    whole = chains()
    one_row_bands()
    for a, b in zip(whole, chains(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_streamed_normals_are_the_chains_normals():
    """The normal levels' float rows (the quality's true normals, the base computed again on
    request) are the float chain's levels."""
    img = _image(52, 40, 3)
    _, floats = lv.normal_levels(img, False, (None, True))
    f = lv.unit_float(img.pixels)
    chain = mips.normal_chain(mips.decode_normals(f, has_z=True, flip_y=False))
    for level, want in zip(floats, chain, strict=True):
        np.testing.assert_array_equal(rows.materialize(level), want)


@pytest.mark.parametrize("shape", [(1, 1), (3, 5), (129, 1), (17, 9), (256, 256), (1023, 517)])
def test_pairwise_sum_is_numpys_sum(shape):
    rng = np.random.default_rng(shape[0])
    v = (rng.random(shape) * 10.0 ** rng.uniform(-4, 4, shape)).reshape(-1)
    for leaf in (128, 1000, 1 << 17):
        total, most = quality.pairwise_sum(lambda a, b: v[a:b].copy(), v.size, leaf)
        assert total == np.sum(v.reshape(shape)) and total / v.size == np.mean(v)
        assert most == np.max(v)
    with pytest.raises(ValueError):
        quality.pairwise_sum(lambda a, b: v[a:b], v.size, 64)


def test_quality_figures_do_not_depend_on_the_band_size(one_row_bands, monkeypatch):
    img = _image(64, 48, 3)
    opts = TextureOptions(preset="fast")
    whole = {r: build_texture(img, r, opts)[2] for r in (Role.NORMAL, Role.COLOR, Role.MASK)}
    one_row_bands()
    monkeypatch.setattr(quality, "ANGLE_VALUES", quality.PAIRWISE_BLOCK)
    for role, want in whole.items():
        assert build_texture(img, role, opts)[2] == want, role


def test_the_angle_figures_are_the_whole_level_figures():
    """normal_quality's angles against the whole-level expressions it replaced."""
    img = _image(48, 64, 3)
    opts = TextureOptions(preset="fast")
    blocks, levels, got = build_texture(img, Role.NORMAL, opts)
    _, floats = lv.normal_levels(img, False, (None, True))
    angles = []
    for data, ref, true in zip(blocks, levels, floats, strict=True):
        dec = decode_bc5(data, ref.shape[1], ref.shape[0])
        angles.append(quality.angle_deg(quality.decoded_normals(dec), rows.materialize(true)))
    assert got["angle_mean_deg"] == float(np.mean(angles[0]))
    assert got["angle_max_deg"] == float(np.max(angles[0]))
    assert got["angle_mean_deg_all"] == sum(float(np.sum(a)) for a in angles) / sum(
        a.size for a in angles)
