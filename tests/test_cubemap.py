"""Equirect -> cube and the source mip chain, against float64 numpy references."""

from __future__ import annotations

import numpy as np
import pytest

from iblkit.errors import GpuError, InputError
from iblkit.gpu.textures import create_cube, mip_count, read_level, write_level
from iblkit.ibl.cubemap import HALF_MAX, equirect_to_cube, face_size_for, generate_cube_mips
from reference import ibl_ref as ref


def cube_of(ctx, rgb: np.ndarray, face: int, mips: bool = False) -> np.ndarray:
    res = equirect_to_cube(ctx, rgb.astype(np.float32), face)
    if mips:
        generate_cube_mips(ctx, res.texture)
    return read_level(ctx, res.texture, 0)[..., :3].astype(np.float64)


def disc_equirect(h: int, w: int, centre: np.ndarray, radius: float, value) -> np.ndarray:
    """Black equirect with a disc of angular radius `radius` (rad) around `centre`."""
    d = ref.equirect_dirs(h, w)
    inside = d @ (centre / np.linalg.norm(centre)) > np.cos(radius)
    img = np.zeros((h, w, 3))
    img[inside] = value
    return img


@pytest.mark.parametrize(
    ("width", "face"),
    [
        (0, 1),
        (4, 1),
        (7, 1),
        (8, 2),
        (12, 4),
        (1000, 256),
        (1024, 256),
        (2048, 512),
        (3000, 1024),
        (4096, 1024),
        (8192, 2048),
        (16384, 2048),
    ],
)
def test_face_size_rule(width, face):
    assert face_size_for(width) == face


def test_cube_texture_has_full_chain(ctx):
    res = equirect_to_cube(ctx, np.ones((16, 32, 3), np.float32), 16)
    assert res.face_size == 16
    assert res.texture.mip_level_count == 5
    assert res.texture.format == "rgba16float"
    assert res.texture.depth_or_array_layers == 6


@pytest.mark.parametrize("face", range(6))
def test_axis_marker_lands_on_face_centre(ctx, face):
    axis = ref.face_dirs(2)[face].mean(axis=(0, 1))  # the face's centre direction
    axis = np.round(axis / np.abs(axis).max())
    cube = cube_of(ctx, disc_equirect(256, 512, axis, np.radians(3.0), 50.0), 16)
    lum = cube.sum(-1)
    f, y, x = np.unravel_index(lum.argmax(), lum.shape)
    assert f == face and y in (7, 8) and x in (7, 8)
    centre = lum[face, 7:9, 7:9]
    np.testing.assert_allclose(centre, centre.mean(), rtol=0.02)  # symmetric about the centre
    others = np.delete(lum, face, axis=0)
    assert others.max() < 1e-3 * lum.max()


@pytest.mark.parametrize("face", range(6))
def test_off_centre_marker_lands_on_its_texel(ctx, face):
    """A disc at the direction of texel (row 3, col 11) shows up at exactly that texel."""
    size = 16
    target = ref.face_dirs(size)[face, 3, 11]
    assert ref.dir_to_face_texel(target, size) == (face, 3, 11)
    cube = cube_of(ctx, disc_equirect(256, 512, target, np.radians(1.5), 80.0), size)
    lum = cube.sum(-1)
    assert np.unravel_index(lum.argmax(), lum.shape) == (face, 3, 11)


def test_coloured_markers_all_faces_at_once(ctx):
    """Six distinct colours at +-X, +-Y, +-Z; each face centre shows its own colour."""
    colours = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1.0]])
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    img = sum(
        disc_equirect(256, 512, a, np.radians(4.0), 10.0 * c)
        for a, c in zip(axes, colours, strict=True)
    )
    cube = cube_of(ctx, img, 16)
    for face in range(6):
        centre = cube[face, 7:9, 7:9].mean(axis=(0, 1))
        np.testing.assert_allclose(centre / centre.max(), colours[face], atol=1e-3)


def test_direction_gradient_matches_face_directions(ctx):
    """RGB = d * 0.5 + 0.5 in the equirect gives face_dir * 0.5 + 0.5 on every face."""
    h, w, size = 256, 512, 16
    img = ref.equirect_dirs(h, w) * 0.5 + 0.5
    cube = cube_of(ctx, img, size)
    want = ref.face_dirs(size) * 0.5 + 0.5
    # half-float rounding (<= 5e-4) plus averaging a curved function over a 5-degree texel
    np.testing.assert_allclose(cube, want, atol=2e-3)


def test_seam_wraps_instead_of_clamping(ctx):
    """u = 0/1 (-X) mixes the first and last columns, as the float64 wrap reference does."""
    h, w, size = 8, 16, 64  # face much denser than the map: one bilinear tap per texel
    rng = np.random.default_rng(7)
    img = rng.random((h, w, 3))
    img[:, 0] = 1.0
    img[:, -1] = 0.0
    cube = cube_of(ctx, img, size)
    u, v = ref.dir_to_equirect_uv(ref.face_dirs(size)[1])
    want = ref.sample_bilinear_wrap(img, u, v)
    slack = ref.bilinear_weight_bound(img, u, v)
    assert np.all(np.abs(cube[1] - want) <= 4e-3 + slack)
    # the two centre columns sit 0.04 px either side of the seam: a mix, not 0 or 1
    mid = cube[1, size // 2 - 1 : size // 2 + 1, size // 2 - 1 : size // 2 + 1, 0]
    assert np.all((mid > 0.4) & (mid < 0.6))


@pytest.mark.parametrize("face", [0, 2, 4])
def test_single_tap_regime_matches_bilinear_reference(ctx, face):
    rng = np.random.default_rng(face)
    img = rng.random((8, 16, 3))
    cube = cube_of(ctx, img, 64)
    u, v = ref.dir_to_equirect_uv(ref.face_dirs(64)[face])
    want = ref.sample_bilinear_wrap(img, u, v)
    slack = ref.bilinear_weight_bound(img, u, v)
    if face == 2:  # near the pole the footprint spans many columns and is filtered instead
        ring = np.hypot(*np.meshgrid(np.arange(64) - 31.5, np.arange(64) - 31.5)) > 20
        cube, want, slack = cube[face][ring], want[ring], slack[ring]
    else:
        cube = cube[face]
    err = np.abs(cube - want)
    assert np.all(err <= 4e-3 + slack), f"worst excess {(err - 4e-3 - slack).max():.2e}"


def test_constant_map_is_constant_at_every_mip(ctx):
    value = np.array([1.5, 0.25, 3.0])  # exact in half float
    res = equirect_to_cube(ctx, np.broadcast_to(value, (64, 128, 3)).astype(np.float32), 32)
    generate_cube_mips(ctx, res.texture)
    for mip in range(mip_count(32)):
        level = read_level(ctx, res.texture, mip).astype(np.float64)
        assert np.all(level[..., :3] == value)
        assert np.all(level[..., 3] == 1.0)


def test_stripes_are_area_filtered(ctx):
    """Alternating 0/1 columns (2048 wide) into 32^2 faces: ~0.5 everywhere, not aliased."""
    img = np.zeros((1024, 2048, 3), np.float32)
    img[:, 1::2] = 1.0
    cube = cube_of(ctx, img, 32)
    assert abs(cube.mean() - 0.5) < 0.005
    np.testing.assert_allclose(cube, 0.5, atol=0.05)


def test_energy_of_a_one_pixel_sun_is_kept(ctx):
    """A single bright pixel's energy (L * pixel solid angle) survives the resampling."""
    h, w = 512, 1024
    om = ref.equirect_solid_angles(h, w)
    for row, col in [(200, 300), (131, 707), (256, 511)]:
        img = np.zeros((h, w, 3), np.float32)
        img[row, col] = 20000.0
        res = equirect_to_cube(ctx, img, 256)
        got = ref.cube_energy(read_level(ctx, res.texture, 0))
        np.testing.assert_allclose(got, 20000.0 * om[row], rtol=0.02)


def test_values_beyond_half_range_are_clamped_and_counted(ctx):
    img = np.full((32, 64, 3), 2.0, np.float32)
    img[3, 5, 0] = 1e5
    img[10, 7] = 7e4
    img[20, 30, 2] = 65505.0
    img[21, 30, 1] = HALF_MAX  # representable: not clamped
    res = equirect_to_cube(ctx, img, 16)
    assert res.clamped_texels == 3
    cube = read_level(ctx, res.texture, 0).astype(np.float64)
    assert np.all(np.isfinite(cube)) and cube.max() <= HALF_MAX
    hot = equirect_to_cube(ctx, np.full((16, 32, 3), 1e6, np.float32), 8)
    assert hot.clamped_texels == 16 * 32
    assert np.all(read_level(ctx, hot.texture, 0)[..., :3].astype(np.float64) == HALF_MAX)


def test_mips_are_exact_box_averages(ctx):
    size = 16
    rng = np.random.default_rng(3)
    base = (rng.random((6, size, size, 4)) * 8.0).astype(np.float16)
    tex = create_cube(ctx, size, mips=mip_count(size))
    write_level(ctx, tex, base, 0)
    generate_cube_mips(ctx, tex)
    prev = base
    for mip in range(1, mip_count(size)):
        got = read_level(ctx, tex, mip)
        want = ref.box_downsample(prev).astype(np.float16)  # one rounding per level
        np.testing.assert_array_equal(got, want, err_msg=f"mip {mip}")
        prev = got


def test_rejects_bad_inputs(ctx):
    with pytest.raises(InputError):
        equirect_to_cube(ctx, np.zeros((8, 16), np.float32), 4)
    with pytest.raises(InputError):
        equirect_to_cube(ctx, np.zeros((8, 16, 3), np.float32), 6)
    limit = ctx.limits["max-texture-dimension-2d"]
    with pytest.raises(GpuError, match="max-texture-dimension-2d"):
        equirect_to_cube(ctx, np.zeros((1, limit + 1, 3), np.float32), 4)


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
def test_upload_in_row_blocks_equals_one_block(ctx, monkeypatch, dtype):
    """The equirect goes up in row blocks (a partial last one too), float32 or half input."""
    from iblkit.ibl import cubemap

    rng = np.random.default_rng(3)
    img = rng.gamma(0.7, 1.5, (37, 64, 3)).astype(dtype)
    one = read_level(ctx, equirect_to_cube(ctx, img, 16).texture, 0)
    monkeypatch.setattr(cubemap, "UPLOAD_BLOCK_TEXELS", 64 * 5)  # 5 rows a block: 8 blocks
    many = read_level(ctx, equirect_to_cube(ctx, img, 16).texture, 0)
    np.testing.assert_array_equal(many, one)
    np.testing.assert_allclose(one[..., :3].mean(), img.astype(np.float64).mean(), rtol=0.05)


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
def test_upload_threads_give_the_same_texture_and_count(ctx, monkeypatch, dtype):
    """Blocks filled on 1 or 3 threads (more blocks than buffers, a partial last block)
    give the same texel bits and clamp count; a NaN in one block does not hide the +Inf
    of another (float32), and the clamp count is per pixel, not per channel."""
    from iblkit import chunked
    from iblkit.ibl import cubemap

    rng = np.random.default_rng(5)
    img = rng.gamma(0.7, 1.5, (41, 32, 3)).astype(dtype)
    img[2, 3] = np.inf  # one pixel, three channels
    img[30, 5, 1] = 7e4 if dtype == np.float32 else np.inf
    if dtype == np.float32:
        img[20, 9, 2] = np.nan
    monkeypatch.setattr(cubemap, "UPLOAD_BLOCK_TEXELS", 32 * 3)  # 3 rows: 14 blocks
    got = {}
    for n in (1, 3):
        monkeypatch.setattr(chunked, "threads", n)
        cube = equirect_to_cube(ctx, img, 8)
        got[n] = (cube.clamped_texels, read_level(ctx, cube.texture, 0).view(np.uint16))
    assert got[1][0] == got[3][0] == 2
    np.testing.assert_array_equal(got[1][1], got[3][1])


def test_half_input_with_infinity_is_clamped_and_counted_like_float32(ctx):
    img = np.full((16, 32, 3), 0.5, np.float16)
    img[4, 7, 1] = np.inf
    img[9, 20] = np.inf
    from_half = equirect_to_cube(ctx, img, 8)
    from_f32 = equirect_to_cube(ctx, img.astype(np.float32), 8)
    assert from_half.clamped_texels == from_f32.clamped_texels == 2
    np.testing.assert_array_equal(read_level(ctx, from_half.texture, 0),
                                  read_level(ctx, from_f32.texture, 0))
    assert np.isfinite(read_level(ctx, from_half.texture, 0)).all()
