"""The CPU BC6H path (ispc-texcomp), decoded by imagecodecs; the bake's choice of encoder."""

from __future__ import annotations

import imagecodecs
import ispc_texcomp
import numpy as np
import pytest

from iblkit.codecs import bc6h_cpu
from iblkit.formats import VkFormat
from iblkit.ibl.recipe import BakeRecipe, bc6h_encoder_for, digest, kernels_needed


def _decode(blob: bytes, layers: int, h: int, w: int) -> np.ndarray:
    """(layers, h, w, 3) float64 from row-major blocks, layers back to back (imagecodecs)."""
    ph, pw = -(-h // 4) * 4, -(-w // 4) * 4
    per = len(blob) // layers
    return np.stack([np.asarray(imagecodecs.bcn_decode(blob[f * per:(f + 1) * per], 6,
                                                       shape=(ph, pw, 3)), np.float64)[:h, :w]
                     for f in range(layers)])


def _rmsle(got: np.ndarray, want: np.ndarray) -> float:
    d = np.log1p(np.maximum(got, 0.0)) - np.log1p(np.maximum(want, 0.0))
    return float(np.sqrt(np.mean(d * d)))


def _hdr(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Smooth HDR content spanning several stops, rounded to half floats."""
    layers, h, w = shape
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    out = np.empty((layers, h, w, 4), np.float16)
    for f in range(layers):
        ph = rng.random(3) * 6.28
        base = np.sin(5 * x + ph[0]) * np.cos(3 * y + ph[1])
        out[f, ..., :3] = np.stack([np.exp2(3 * base + k) for k in (0.0, 0.4, -0.5)], -1)
        out[f, ..., 3] = 1
    return out


@pytest.mark.parametrize("quality", ["fast", "default", "best"])
def test_levels_of_any_size_decode_close_to_the_source(quality):
    rng = np.random.default_rng(4)
    levels = [_hdr(rng, (6, 16, 16)), _hdr(rng, (6, 8, 8)), _hdr(rng, (6, 2, 2)),
              _hdr(rng, (6, 1, 1)), _hdr(rng, (2, 10, 6))]
    blobs = bc6h_cpu.encode_levels(levels, quality)
    for lv, blob in zip(levels, blobs, strict=True):
        layers, h, w = lv.shape[:3]
        assert len(blob) == layers * -(-h // 4) * -(-w // 4) * 16
        want = lv[..., :3].astype(np.float64)
        # the content spans 6 stops across 16 texels; a block of its mean colour is ~0.2 off
        assert _rmsle(_decode(blob, layers, h, w), want) < 0.025, (quality, lv.shape)


def test_strips_and_threads_give_the_bytes_of_one_whole_layer_call():
    rng = np.random.default_rng(5)
    level = _hdr(rng, (3, 72, 40))  # 72 rows: strips of 32 rows plus an 8-row rest
    one_thread = bc6h_cpu.encode_levels([level], "default", threads=1)[0]
    assert bc6h_cpu.encode_levels([level], "default", threads=2)[0] == one_thread
    settings = ispc_texcomp.BC6HEncSettings.from_profile(bc6h_cpu.PROFILES["default"])
    whole = []
    for layer in level:  # one native call per layer, no strips
        raw = np.ascontiguousarray(layer).tobytes()
        whole.append(ispc_texcomp.compress_blocks_bc6h(
            ispc_texcomp.RGBASurface(raw, 40, 72, 40 * 8), settings))
    assert one_thread == b"".join(whole)


def test_edge_texels_are_replicated_like_the_gpu_kernel_loads():
    """A 6×5 level pads to 8×8 by repeating its last column and row, not with black."""
    rng = np.random.default_rng(6)
    level = _hdr(rng, (1, 5, 6))
    padded = np.pad(level, ((0, 0), (0, 3), (0, 2), (0, 0)), mode="edge")
    assert bc6h_cpu.encode_levels([level])[0] == bc6h_cpu.encode_levels([padded])[0]


def test_out_of_range_values_are_clamped_as_the_gpu_kernel_does():
    level = np.ones((1, 4, 8, 4), np.float16)  # two blocks: the bad texel's, and all ones
    level[0, 0, 0, :3] = [np.nan, -5.0, np.inf]
    got = _decode(bc6h_cpu.encode_levels([level])[0], 1, 4, 8)
    assert np.all(np.isfinite(got)) and got.min() >= 0
    assert got[0, 0, 0, 1] < 0.5 and got[0, 0, 0, 2] > 30000  # -5 → 0, inf → 65504
    np.testing.assert_allclose(got[0, :, 4:], 1.0, atol=0.01)


def test_bad_shape_and_quality_are_usage_errors():
    from iblkit.errors import UsageError

    with pytest.raises(UsageError, match=r"expected \(layers, h, w, 3\|4\)"):
        bc6h_cpu.encode_levels([np.zeros((4, 4, 4), np.float16)])
    with pytest.raises(UsageError, match="quality 'fastest'"):
        bc6h_cpu.encode_levels([np.zeros((1, 4, 4, 4), np.float16)], "fastest")  # type: ignore


def test_auto_is_the_gpu_kernel_on_a_gpu_and_ispc_on_a_cpu_driver():
    assert bc6h_encoder_for("auto", "CPU") == "cpu"
    for kind in ("DiscreteGPU", "IntegratedGPU", "VirtualGPU", "Unknown"):
        assert bc6h_encoder_for("auto", kind) == "gpu"
    assert bc6h_encoder_for("gpu", "CPU") == "gpu" and bc6h_encoder_for("cpu", "x") == "cpu"


def test_cube_key_names_the_resolved_encoder_not_the_choice():
    gpu_fields = BakeRecipe().cube_fields(64, "gpu")
    assert "bc6h_encoder" not in gpu_fields
    for choice in ("gpu", "cpu", "auto"):  # the choice alone never changes a key
        assert BakeRecipe(bc6h_encoder=choice).cube_fields(64, "gpu") == gpu_fields
    cpu_fields = BakeRecipe().cube_fields(64, "cpu")
    assert cpu_fields["encoder"] == f"ispc-texcomp {ispc_texcomp.__version__} bc6h " \
        f"{bc6h_cpu.PROFILES['default']}"
    assert digest(cpu_fields) != digest(gpu_fields)
    fast = BakeRecipe(bc6h_quality="fast").cube_fields(64, "cpu")
    assert digest(fast) != digest(cpu_fields)
    plain = BakeRecipe(compress=False)  # no BC6H: the encoder plays no part
    assert plain.cube_fields(64, "cpu") == plain.cube_fields(64, "gpu")


def test_cpu_encoder_compiles_no_encoder_kernel():
    names = {n for n, _, _ in kernels_needed(BakeRecipe(), cubes=True, lut=False,
                                             encoder="cpu")}
    assert "bc6h_encode" not in names and "bc6h_rmsle" in names
    assert "bc6h_encode" in {n for n, _, _ in kernels_needed(BakeRecipe(), cubes=True,
                                                              lut=False, encoder="gpu")}


def test_sheen_key_builds_on_the_cube_key_of_the_resolved_encoder():
    sheen = BakeRecipe(sheen=True)
    for kind in ("gpu", "cpu"):
        fields = sheen.sheen_fields(64, kind)
        assert fields["encoder"] == sheen.cube_fields(64, kind)["encoder"]
        for choice in ("gpu", "cpu", "auto"):  # the choice alone never changes a key
            assert BakeRecipe(sheen=True, bc6h_encoder=choice).sheen_fields(64, kind) == fields
    assert digest(sheen.sheen_fields(64, "cpu")) != digest(sheen.sheen_fields(64, "gpu"))
    plain = BakeRecipe(sheen=True, compress=False)
    assert plain.sheen_fields(64, "cpu") == plain.sheen_fields(64, "gpu")


def test_cpu_encoder_with_sheen_still_needs_the_sheen_lut_kernel():
    names = {n for n, _, _ in kernels_needed(BakeRecipe(sheen=True), cubes=True, lut=True,
                                             sheen_lut=True, encoder="cpu")}
    assert "bc6h_encode" not in names and {"bc6h_rmsle", "sheen_lut"} <= names


def test_unknown_encoder_is_a_usage_error():
    from iblkit.errors import UsageError

    with pytest.raises(UsageError, match="BC6H encoder 'ispc' must be one of auto, gpu, cpu"):
        BakeRecipe(bc6h_encoder="ispc").validate()  # type: ignore[arg-type]


# --- the bake with each encoder ---------------------------------------------------------

SMALL = BakeRecipe(face_size=32, irradiance_size=8, prefilter_size=16, prefilter_mips=5,
                   samples=64, lut_size=16)


@pytest.fixture()
def sky_env(tmp_path):
    from helpers import write_exr

    rng = np.random.default_rng(8)
    y = np.linspace(0, 1, 64)[:, None, None]
    img = (0.2 + 3.0 * np.exp(-30 * (y - 0.3) ** 2)) * np.ones((64, 128, 3))
    img = img * rng.uniform(0.8, 1.2, (64, 128, 3))
    return write_exr(tmp_path / "sky.exr", img.astype(np.float32))


def _recipe(**kw) -> BakeRecipe:
    return BakeRecipe(**{**SMALL.__dict__, **kw})


def test_cpu_bake_decodes_close_to_the_half_float_products(ctx, sky_env):
    from iblkit.ibl.bake import bake_environment

    plain = bake_environment(sky_env, recipe=_recipe(compress=False), use_cache=False)
    bake = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="cpu"), use_cache=False)
    m = bake.manifest
    assert m["recipe"]["bc6h_encoder"] == "cpu"
    assert m["recipe"]["bc6h_encoder_name"] == bc6h_cpu.encoder_name("default")
    assert "bc6h_cpu" in m["timings_ms"]["wall"] and "bc6h" not in m["timings_ms"]["gpu"]
    for name in ("skybox", "prefiltered"):
        tex, ref = bake.texture(name), plain.texture(name)
        assert tex.level_count == ref.level_count and tex.face_count == 6
        err = _cube_rmsle(tex, ref)
        assert err < 0.02, (name, err)
        # the manifest's RMSLE (the driver's decoder) agrees with imagecodecs'
        assert m["quality"]["rmsle"][name] == pytest.approx(err, rel=0.05, abs=1e-4)


def test_each_encoder_has_its_own_cache_entries(ctx, sky_env):
    from iblkit.ibl.bake import bake_environment

    gpu = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="gpu"))
    assert gpu.manifest["recipe"]["bc6h_encoder"] == "gpu"
    assert gpu.manifest["recipe"]["bc6h_encoder_name"] == "iblkit-wgsl"
    cpu = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="cpu"))
    assert not cpu.cache_hits["cubemaps"]  # the GPU encoder's products are not served
    assert cpu.paths["skybox"] != gpu.paths["skybox"]
    assert cpu.texture("prefiltered").levels != gpu.texture("prefiltered").levels
    again = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="gpu"))
    assert again.cache_hits["cubemaps"] and again.paths["skybox"] == gpu.paths["skybox"]
    auto = bake_environment(sky_env, recipe=_recipe())  # resolves, then hits the right one
    kind = bc6h_encoder_for("auto", ctx.info.adapter_type)
    assert auto.cache_hits["cubemaps"] and auto.manifest["recipe"]["bc6h_encoder"] == kind
    assert auto.paths["skybox"] == (cpu if kind == "cpu" else gpu).paths["skybox"]


def test_auto_on_a_cpu_driver_never_compiles_the_gpu_encoder(ctx, sky_env, monkeypatch):
    import iblkit.gpu
    from iblkit.gpu.device import GpuContext
    from iblkit.ibl.bake import bake_environment

    if ctx.info.adapter_type != "CPU":
        pytest.skip("auto takes the GPU encoder on a real GPU")
    fresh = GpuContext(None)  # a context with nothing compiled yet
    monkeypatch.setattr(iblkit.gpu, "get_context", lambda adapter=None: fresh)
    bake = bake_environment(sky_env, recipe=_recipe(), use_cache=False)
    assert bake.manifest["recipe"]["bc6h_encoder"] == "cpu"
    compiled = bake.manifest["timings_ms"]["background"]["compile"]
    assert "bc6h_rmsle:main" in compiled and "bc6h_encode:main" not in compiled
    assert "compile" not in bake.manifest["timings_ms"]["wall"]


def _cube_rmsle(tex, ref) -> float:
    """RMSLE over every level of a BC6H cube (imagecodecs) against its float16 twin."""
    num = den = 0.0
    for lv in range(tex.level_count):
        n = max(1, tex.width >> lv)
        got = _decode(tex.levels[lv], 6, n, n)
        want = np.frombuffer(ref.levels[lv], "<f2").reshape(6, n, n, 4)[..., :3]
        num += _rmsle(got, want.astype(np.float64)) ** 2 * got.size
        den += got.size
    return float(np.sqrt(num / den))


def test_sheen_bake_under_auto_on_a_cpu_driver_encodes_sheen_with_ispc(ctx, sky_env,
                                                                      monkeypatch):
    import iblkit.gpu
    from iblkit.gpu.device import GpuContext
    from iblkit.ibl.bake import bake_environment

    if ctx.info.adapter_type != "CPU":
        pytest.skip("auto takes the GPU encoder on a real GPU")
    sheen = {"sheen": True, "sheen_samples": 128}
    plain = bake_environment(sky_env, recipe=_recipe(compress=False, **sheen), use_cache=False)
    fresh = GpuContext(None)  # nothing compiled yet: the bake's compiles are all listed
    monkeypatch.setattr(iblkit.gpu, "get_context", lambda adapter=None: fresh)
    bake = bake_environment(sky_env, recipe=_recipe(**sheen), use_cache=False)
    m = bake.manifest
    assert m["recipe"]["bc6h_encoder"] == "cpu" and "sheen" in m
    assert m["recipe"]["bc6h_encoder_name"] == bc6h_cpu.encoder_name("default")
    compiled = m["timings_ms"]["background"]["compile"]
    assert "sheen_lut:main" in compiled and "bc6h_rmsle:main" in compiled
    assert "bc6h_encode:main" not in compiled and "bc6h" not in m["timings_ms"]["gpu"]
    tex = bake.texture("sheen")
    assert tex.vk_format == VkFormat.BC6H_UFLOAT_BLOCK and tex.level_count == 5
    err = _cube_rmsle(tex, plain.texture("sheen"))
    assert err < 0.02
    assert m["quality"]["rmsle"]["sheen"] == pytest.approx(err, rel=0.05, abs=1e-4)


def test_sheen_cube_alone_on_the_cpu_encoder_has_the_bytes_of_a_full_bake(ctx, sky_env,
                                                                         tmp_path):
    """Cubemaps cached, sheen missing: only the sheen chain goes through ispc, with the same
    bytes as when the skybox and prefiltered chain share the pool; each encoder keys its own."""
    from iblkit.cache import Cache
    from iblkit.ibl.bake import bake_environment

    sheen = {"sheen": True, "sheen_samples": 128}
    full = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="cpu", **sheen),
                            cache=Cache(tmp_path / "own-cache"))  # the shared one stays empty
    assert not full.cache_hits["cubemaps"] and not full.cache_hits["sheen"]
    bake_environment(sky_env, recipe=_recipe(bc6h_encoder="cpu"))  # caches the cubemaps
    alone = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="cpu", **sheen))
    assert alone.cache_hits["cubemaps"] and not alone.cache_hits["sheen"]
    assert alone.texture("sheen").levels == full.texture("sheen").levels
    gpu = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="gpu", **sheen))
    assert not gpu.cache_hits["sheen"] and gpu.paths["sheen"] != alone.paths["sheen"]
    again = bake_environment(sky_env, recipe=_recipe(bc6h_encoder="cpu", **sheen))
    assert again.cache_hits["sheen"] and again.paths["sheen"] == alone.paths["sheen"]


def test_cpu_encode_stage_has_a_display_name():
    from iblkit.cli.progress import _STAGE_NAMES

    assert "CPU" in _STAGE_NAMES["bc6h_cpu"] and "ispc-texcomp" in _STAGE_NAMES["bc6h_cpu"]
