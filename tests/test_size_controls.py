"""--max-size (one linear-light Mitchell step to a ×4 base, aspect kept) and --no-mips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import pattern, t2d, write_png
from iblkit.cache import Cache
from iblkit.errors import UsageError
from iblkit.io.ktx2 import read_ktx2
from iblkit.texture.options import TextureOptions
from iblkit.texture.process import process_texture
from reference import mips_ref as ref


@pytest.fixture
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


def expected_base(w: int, h: int, n: int) -> tuple[int, int]:
    """Independent statement of the rule: largest side <= N, aspect kept, sides ×4."""
    if max(4 * math.ceil(w / 4), 4 * math.ceil(h / 4)) <= n:
        return 4 * math.ceil(w / 4), 4 * math.ceil(h / 4)
    s = n / max(w, h)
    return tuple(min(n - n % 4, max(4, 4 * round(d * s / 4))) for d in (w, h))


@pytest.mark.parametrize(("w", "h", "n"), [(200, 100, 64), (100, 300, 50), (64, 64, 64),
                                           (30, 30, 64), (90, 7, 16), (1022, 8, 1022)])
def test_max_size_base_and_chain(tmp_path, cache, w, h, n):
    src = write_png(tmp_path / "m.png", pattern(h, w))
    res = process_texture(src, "linear", TextureOptions(max_size=n), cache=cache)
    tex = read_ktx2(res.output)
    bw, bh = expected_base(w, h, n)
    assert (tex.width, tex.height) == (bw, bh)
    assert max(bw, bh) <= n and bw % 4 == 0 and bh % 4 == 0
    assert abs(bw / bh - w / h) <= 4 / min(bw, bh) * (w / h) + 1e-9  # aspect within rounding
    assert tex.level_count == max(bw, bh).bit_length()


def test_max_size_colour_is_one_linear_light_mitchell_step(tmp_path, cache):
    rgb = pattern(96, 160, 3, seed=4)
    src = write_png(tmp_path / "albedo.png", rgb)
    res = process_texture(src, "color", TextureOptions(max_size=64), cache=cache)
    tex = read_ktx2(res.output)
    assert (tex.width, tex.height) == (64, 40)
    rgba = np.concatenate([rgb, np.full((96, 160, 1), 255)], axis=2) / 255.0
    lin = ref.srgb_decode(rgba[..., :3])
    want = ref.quantize(ref.srgb_encode(np.clip(ref.resize(lin, 64, 40), 0, 1)))
    got = t2d(tex.levels[0], 64, 40, "bc7")[..., :3]
    assert ref.psnr(want, got) == pytest.approx(res.quality["psnr_rgb"], abs=0.05)
    # filtering the sRGB bytes directly (the mistake) is measurably further away
    wrong = ref.quantize(np.clip(ref.resize(rgba[..., :3], 64, 40), 0, 1))
    assert np.abs(wrong.astype(int) - want).max() >= 2


def test_no_mips_writes_the_base_only(tmp_path, cache):
    src = write_png(tmp_path / "n.png", pattern(30, 50))
    for role in ("color", "linear", "mask", "normal"):
        res = process_texture(src, role, TextureOptions(mips=False), cache=cache)
        tex = read_ktx2(res.output)
        assert tex.level_count == res.levels == 1 and (tex.width, tex.height) == (52, 32)
    full = process_texture(src, "color", cache=cache)
    assert not full.cache_hit and full.levels == 6


@pytest.mark.parametrize("bad", [3, 0, -5, 2.0, True, "64"])
def test_bad_max_size_is_a_usage_error(tmp_path, cache, bad):
    src = write_png(tmp_path / "b.png", pattern(8, 8))
    with pytest.raises(UsageError, match="max size"):
        process_texture(src, "color", TextureOptions(max_size=bad), cache=cache)
