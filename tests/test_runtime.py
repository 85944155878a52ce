"""Runtime: registry slots and generations, uploads sampled back, destruction order, fallback."""

from __future__ import annotations

import json

import numpy as np
import pytest
import wgpu

from iblkit.errors import FormatError, GpuError, IblkitError, InputError
from iblkit.ibl.decode import decode_level
from iblkit.io.ktx2 import read_ktx2
from iblkit.runtime import EnvironmentLighting, ResourceRegistry, StaleHandleError, upload_ktx2
from iblkit.runtime.upload import choose_format
from reference.shading_ref import texel_directions, write_products
from testenv import DATA

GOLDEN = DATA.golden


@pytest.fixture
def products(tmp_path):
    return write_products(tmp_path / "env")[0]


def _views(ctx, n, dim="cube"):
    tex = ctx.device.create_texture(size=(1, 1, 6 if dim == "cube" else 1),
                                    format="rgba16float",
                                    usage=wgpu.TextureUsage.TEXTURE_BINDING)
    return [tex.create_view(dimension=dim) for _ in range(n)]


# -- registry -----------------------------------------------------------------------------------


def test_registry_reuses_freed_slots_with_a_new_generation(ctx):
    reg = ResourceRegistry(ctx, texture_slots=2, cube_slots=3)
    views = _views(ctx, 4)
    a, b, c = (reg.register_cubemap(v) for v in views[:3])
    assert [h.index for h in (a, b, c)] == [0, 1, 2]
    assert {h.generation for h in (a, b, c)} == {0}
    with pytest.raises(GpuError, match="slots are in use"):
        reg.register_cubemap(views[3])
    reg.unregister(b)
    d = reg.register_cubemap(views[3])
    assert (d.kind, d.index, d.generation) == ("cube", 1, 1)
    assert reg.view(d) is views[3] and reg.view(a) is views[0]
    t = reg.register_texture(_views(ctx, 1, "2d")[0])
    assert (t.kind, t.index) == ("texture", 0)  # the two kinds have separate arrays
    assert reg.in_use("cube") == 3 and reg.in_use("texture") == 1


def test_stale_handles_are_detected_never_reused(ctx):
    reg = ResourceRegistry(ctx, texture_slots=1, cube_slots=1)
    old = reg.register_cubemap(_views(ctx, 1)[0])
    reg.unregister(old)
    with pytest.raises(StaleHandleError, match="free"):
        reg.view(old)
    new = reg.register_cubemap(_views(ctx, 1)[0])
    assert new.index == old.index
    for op in (reg.view, reg.unregister):  # the slot is live again, but not for `old`
        with pytest.raises(StaleHandleError, match="generation 1"):
            op(old)
    assert not reg.is_valid(old) and reg.is_valid(new)
    assert isinstance(StaleHandleError("h", "x"), IblkitError)
    with pytest.raises(StaleHandleError):
        reg.view(type(new)("texture", 5, 0))  # no such slot


def test_registry_respects_the_sampled_texture_limit(ctx):
    limit = ctx.limits["max-sampled-textures-per-shader-stage"]
    with pytest.raises(GpuError, match="sampled"):
        ResourceRegistry(ctx, texture_slots=limit, cube_slots=1)


def test_registry_individual_bindings_sample_by_index(ctx):
    """The fallback path: slot i is its own binding; the generated switch reaches each slot."""
    reg = ResourceRegistry(ctx, texture_slots=2, cube_slots=3)
    assert reg.binding_mode == "individual"
    handles = []
    for value in (0.25, 0.5, 2.0):
        tex = ctx.device.create_texture(size=(1, 1, 6), format="rgba16float",
                                        usage=wgpu.TextureUsage.TEXTURE_BINDING
                                        | wgpu.TextureUsage.COPY_DST)
        ctx.queue.write_texture({"texture": tex, "mip_level": 0, "origin": (0, 0, 0)},
                                np.full((6, 1, 1, 4), value, np.float16),
                                {"offset": 0, "bytes_per_row": 8, "rows_per_image": 1},
                                (1, 1, 6))
        handles.append((reg.register_cubemap(tex.create_view(dimension="cube")), value, tex))
    reg.unregister(handles[0][0])  # slot 0 now samples the placeholder, not the old view
    code = reg.wgsl(group=1) + """
@group(0) @binding(0) var smp: sampler;
@group(0) @binding(1) var<storage, read_write> out: array<vec4<f32>>;
@compute @workgroup_size(1)
fn main(@builtin(global_invocation_id) g: vec3<u32>) {
    out[g.x] = registry_sample_cube(g.x, smp, vec3<f32>(0.3, 0.5, -0.8), 0.0);
}
"""
    out = _run(ctx, code, reg, 3)
    assert np.allclose(out[1:, 0], [0.5, 2.0])
    assert out[0, 0] != 0.25


def _run(ctx, code, reg, count, extra=None, kinds=("cube",), sampler=True):
    from iblkit.gpu.resources import COPY_SRC, STORAGE, bind, empty_buffer, read_buffer

    module = ctx.device.create_shader_module(code=code)
    pipe = ctx.device.create_compute_pipeline(layout="auto",
                                              compute={"module": module, "entry_point": "main"})
    out = empty_buffer(ctx, count * 16, STORAGE | COPY_SRC)
    smp = ctx.device.create_sampler(mag_filter="linear", min_filter="linear",
                                    mipmap_filter="linear")
    entries = {**({0: smp} if sampler else {}), 1: out, **(extra or {})}
    enc = ctx.device.create_command_encoder()
    p = enc.begin_compute_pass()
    p.set_pipeline(pipe)
    p.set_bind_group(0, bind(ctx, pipe, entries))
    if reg is not None:
        p.set_bind_group(1, reg.bind_group(pipe.get_bind_group_layout(1), kinds))
    p.dispatch_workgroups(count)
    p.end()
    ctx.queue.submit([enc.finish()])
    return np.frombuffer(read_buffer(ctx, out, count * 16), np.float32).reshape(count, 4)


# -- uploads sampled back --------------------------------------------------------------------------

_LOAD = """
struct P { w: u32, h: u32, layers: u32, level: u32 }
@group(0) @binding(1) var<storage, read_write> out: array<vec4<f32>>;
@group(0) @binding(2) var tex: texture_2d_array<f32>;
@group(0) @binding(3) var<uniform> p: P;
@compute @workgroup_size(1)
fn main(@builtin(global_invocation_id) g: vec3<u32>) {
    let x = g.x % p.w;
    let y = (g.x / p.w) % p.h;
    let layer = g.x / (p.w * p.h);
    out[g.x] = textureLoad(tex, vec2<u32>(x, y), layer, p.level);
}
"""

_CUBE_SAMPLE = """
@group(0) @binding(0) var smp: sampler;
@group(0) @binding(1) var<storage, read_write> out: array<vec4<f32>>;
@group(0) @binding(2) var tex: texture_cube<f32>;
@group(0) @binding(3) var<storage, read> dirs: array<vec4<f32>>;
@compute @workgroup_size(1)
fn main(@builtin(global_invocation_id) g: vec3<u32>) {
    out[g.x] = textureSampleLevel(tex, smp, dirs[g.x].xyz, dirs[g.x].w);
}
"""


def _load_level(ctx, up, level, layers):
    from iblkit.gpu.resources import uniform_from

    w, h = max(1, up.width >> level), max(1, up.height >> level)
    view = up.texture.create_view(dimension="2d-array")
    n = w * h * layers
    out = _run(ctx, _LOAD, None, n, {2: view, 3: uniform_from(ctx, w, h, layers, level)},
               sampler=False)
    return out.reshape(layers, h, w, 4)


def _sample_cube(ctx, up, dirs, lod):
    from iblkit.gpu.resources import buffer_from

    d = np.concatenate([dirs.reshape(-1, 3), np.full((dirs.size // 3, 1), lod)], 1)
    return _run(ctx, _CUBE_SAMPLE, None, len(d),
                {2: up.view, 3: buffer_from(ctx, d.astype(np.float32))})


class _NoFeatures:
    """The shared context seen without any optional feature (forces the decode paths)."""

    def __init__(self, ctx):
        self.device, self.queue, self.limits = ctx.device, ctx.queue, ctx.limits

    def has(self, feature):
        return False


def _check_upload(ctx, tex, *, cube, rtol, atol, want_format, upload_ctx=None):
    up = upload_ktx2(upload_ctx or ctx, tex, cube=cube, label="t")
    assert up.gpu_format == want_format
    layers = 6 if cube else 1
    for level in range(tex.level_count):
        want = decode_level(tex, level).astype(np.float64)
        got = _load_level(ctx, up, level, layers)[..., : want.shape[-1]]
        np.testing.assert_allclose(got, want, rtol=rtol, atol=atol, err_msg=f"level {level}")
    if cube:  # the cube view's orientation: texel-centre directions sample their own texel
        for level in range(tex.level_count):
            n = max(1, tex.width >> level)
            got = _sample_cube(ctx, up, texel_directions(n), level)[:, :3]
            want = decode_level(tex, level).reshape(-1, 3)
            np.testing.assert_allclose(got, want, rtol=max(rtol, 2e-3), atol=atol)
    return up


def test_upload_every_product_format_samples_like_the_decoder(ctx, products):
    for name, cube, fmt in (("skybox", True, "rgba16float"),
                            ("irradiance", True, "rg11b10ufloat"),
                            ("prefiltered", True, "rgba16float")):
        _check_upload(ctx, read_ktx2(products[name]), cube=cube, rtol=0, atol=0,
                      want_format=fmt)
    lut = read_ktx2(products["brdf_lut"])
    fmt, _ = choose_format(ctx, lut.vk_format)
    _check_upload(ctx, lut, cube=False, rtol=0, atol=1e-7, want_format=fmt)
    assert fmt in ("rg16unorm", "rg32float")


def test_upload_bc6h_cube_with_small_mips(ctx):
    tex = read_ktx2(GOLDEN / "ref_bc6h_cube_mips.ktx2")
    assert tex.level_count == 7  # 64 … 1: the last levels are smaller than a block
    if not ctx.has("texture-compression-bc"):
        pytest.skip("adapter lacks texture-compression-bc")
    # the hardware decoder against iblkit's numpy decoder (half precision)
    _check_upload(ctx, tex, cube=True, rtol=2e-3, atol=1e-4, want_format="bc6h-rgb-ufloat")
    # and the decode-on-upload path a device without BC gets, reported as a conversion
    up = _check_upload(ctx, tex, cube=True, rtol=1e-3, atol=1e-4, want_format="rgba16float",
                       upload_ctx=_NoFeatures(ctx))
    assert "texture-compression-bc" in up.conversion


def test_formats_without_features_are_decoded_and_reported(ctx, products):
    plain = _NoFeatures(ctx)
    lut = read_ktx2(products["brdf_lut"])
    assert choose_format(plain, lut.vk_format)[0] == "rg16float"
    up = _check_upload(ctx, lut, cube=False, rtol=1e-3, atol=1e-4, want_format="rg16float",
                       upload_ctx=plain)
    assert "texture-format16bit-norm" in up.conversion


# -- lighting lifetimes -------------------------------------------------------------------------


def test_load_registers_products_and_reports_formats(ctx, products):
    reg = ResourceRegistry(ctx)
    with EnvironmentLighting.load(ctx, products, registry=reg) as light:
        assert [light.handles[n].kind for n in ("skybox", "irradiance", "prefiltered")] == \
            ["cube"] * 3
        assert light.handles["brdf_lut"].kind == "texture"
        assert light.indices == {"skybox": 0, "irradiance": 1, "prefiltered": 2, "brdf_lut": 0}
        assert light.prefiltered_mip_count == 5
        assert light.dimensions["prefiltered"] == (16, 16, 5)
        assert light.alias_dimensions == (32, 16) and light.alias_buffer is not None
        assert light.upload_formats["irradiance"] == "rg11b10ufloat"
        if light.upload_formats["brdf_lut"] != "rg16unorm":
            assert "brdf_lut" in light.conversions
        handles = dict(light.handles)
    assert reg.in_use("cube") == 0 and reg.in_use("texture") == 0
    assert not any(reg.is_valid(h) for h in handles.values())


def test_failed_reload_leaves_the_grey_fallback_and_nothing_stale(ctx, products, tmp_path):
    reg = ResourceRegistry(ctx)
    light = EnvironmentLighting.load(ctx, products, registry=reg)
    old = dict(light.handles)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "manifest.json").write_text(json.dumps(
        {"products": {p: {"file": f"{p}.ktx2"} for p in products}}))
    (bad / "skybox.ktx2").write_bytes(b"\xabKTX 20\xbb\r\n\x1a\ntruncated")
    assert light.reload(bad) is False
    assert light.fallback and "skybox.ktx2" in light.fallback_reason
    for h in old.values():
        assert not reg.is_valid(h)
        with pytest.raises(StaleHandleError):
            reg.view(h)
    assert light.alias_table is None and light.alias_buffer is None
    assert light.alias_dimensions == (0, 0)
    assert light.prefiltered_mip_count == 1
    assert all(light.dimensions[n] == (1, 1, 1) for n in ("skybox", "irradiance", "prefiltered"))
    assert all(reg.is_valid(h) for h in light.handles.values())
    assert reg.in_use("cube") == 3 and reg.in_use("texture") == 1  # only the fallback's
    from iblkit.preview.render import render_split_sum

    img = render_split_sum(light, 16, 8)
    sky = img[img[..., 3] == 0][:, :3]
    np.testing.assert_allclose(sky, np.float16(0.1), rtol=1e-6)
    assert light.reload(products) is True  # and back to a real environment
    assert not light.fallback and light.fallback_reason is None
    assert light.alias_dimensions == (32, 16) and light.prefiltered_mip_count == 5
    light.close()
    light.close()  # idempotent
    assert reg.in_use("cube") == 0


def test_load_failure_raises_and_registers_nothing(ctx, tmp_path):
    reg = ResourceRegistry(ctx)
    with pytest.raises(InputError):
        EnvironmentLighting.load(ctx, tmp_path / "missing_folder.exr", registry=reg)
    assert reg.in_use("cube") == 0 and reg.in_use("texture") == 0
    light = EnvironmentLighting.load(ctx, {"skybox": tmp_path / "nope.ktx2"}, registry=reg,
                                     fallback=True)
    assert light.fallback and "missing products" in light.fallback_reason
    light.close()


# -- destruction order on a recording fake device -----------------------------------------------


class _Log(list):
    pass


class _FakeObj:
    def __init__(self, log, kind, label):
        self.log, self.kind, self.label = log, kind, label

    def destroy(self):
        self.log.append(f"destroy {self.kind} {self.label}")

    def create_view(self, **kw):
        return ("view", self.label)


class _FakeSampler:
    def __init__(self, log):
        self.log = log

    def __del__(self):
        self.log.append("release sampler")


class _FakeDevice:
    features = ()

    def __init__(self, log):
        self.log = log

    def create_texture(self, label="", **kw):
        return _FakeObj(self.log, "texture", label)

    def create_buffer(self, **kw):
        return _FakeObj(self.log, "buffer", "alias")

    def create_buffer_with_data(self, **kw):  # resources.buffer_from
        return _FakeObj(self.log, "buffer", "alias")

    def create_sampler(self, **kw):
        return _FakeSampler(self.log)


class _FakeQueue:
    def write_texture(self, *a):
        pass

    def write_buffer(self, *a):
        pass


class _FakeCtx:
    def __init__(self, log):
        self.limits = {}
        self.device, self.queue = _FakeDevice(log), _FakeQueue()

    def has(self, feature):
        return False


class _RecordingRegistry(ResourceRegistry):
    def __init__(self, ctx, log):
        super().__init__(ctx)
        self.log = log

    def unregister(self, handle):
        self.log.append(f"unregister {handle.kind} {handle.index}")
        super().unregister(handle)


def test_destruction_runs_in_strict_order(products):
    log = _Log()
    fake = _FakeCtx(log)
    light = EnvironmentLighting.load(fake, products, registry=_RecordingRegistry(fake, log))
    assert log == []
    light.close()
    kinds = [entry.split()[0] + " " + entry.split()[1] for entry in log]
    assert log[:4] == ["unregister cube 0", "unregister cube 1", "unregister cube 2",
                       "unregister texture 0"]
    assert log[4:8] == [f"destroy texture {n}" for n in
                        ("skybox", "irradiance", "prefiltered", "brdf_lut")]
    assert log[8:] == ["destroy buffer alias", "release sampler"]
    assert kinds.count("release sampler") == 1
    light.close()
    assert len(log) == 10


def test_a_bake_folder_with_a_changed_product_is_refused(ctx, tmp_path):
    from helpers import write_exr
    from iblkit import bake_environment
    from iblkit.ibl.recipe import BakeRecipe

    small = BakeRecipe(face_size=16, irradiance_size=8, prefilter_size=16, prefilter_mips=5,
                       samples=64, lut_size=16, compress=False)
    env = write_exr(tmp_path / "e.exr", np.linspace(0, 2, 32 * 64 * 3, dtype=np.float32)
                    .reshape(32, 64, 3))
    out = tmp_path / "bake"
    bake_environment(env, output_dir=out, recipe=small)
    reg = ResourceRegistry(ctx)
    with EnvironmentLighting.load(ctx, out, registry=reg) as light:
        assert not light.fallback
    # another valid KTX2 in its place (the irradiance cube) must not load as the skybox
    (out / "skybox.ktx2").write_bytes((out / "irradiance.ktx2").read_bytes())
    with pytest.raises(FormatError, match=r"skybox\.ktx2: content differs from manifest\.json"):
        EnvironmentLighting.load(ctx, out, registry=reg)
    assert reg.in_use("cube") == 0
    light = EnvironmentLighting.load(ctx, out, registry=reg, fallback=True)
    assert light.fallback and "changed after the bake" in light.fallback_reason
    light.close()


def test_a_bake_folder_with_a_symlinked_or_odd_product_is_refused(ctx, tmp_path):
    """The runtime loader refuses what ``info --verify`` refuses (ibl/manifest.py
    product_refusal), before reading anything: a product that is a symlink (here to a copy of
    itself outside the folder, whose hash matches), a FIFO in a product's place, a target
    sub-folder that is a symlink; nothing is registered."""
    import os

    from helpers import write_exr
    from iblkit import bake_environment
    from iblkit.ibl.manifest import verify_bake
    from iblkit.ibl.recipe import BakeRecipe
    from iblkit.runtime.lighting import bake_from_folder

    small = BakeRecipe(face_size=16, irradiance_size=8, prefilter_size=16, prefilter_mips=5,
                       samples=64, lut_size=16, compress=False)
    env = write_exr(tmp_path / "e.exr", np.linspace(0, 2, 32 * 64 * 3, dtype=np.float32)
                    .reshape(32, 64, 3))
    out = tmp_path / "bake"
    bake_environment(env, output_dir=out, recipe=small)
    assert bake_from_folder(out).paths["skybox"] == out / "skybox.ktx2"
    reg = ResourceRegistry(ctx)
    outside = tmp_path / "elsewhere.ktx2"
    os.replace(out / "skybox.ktx2", outside)
    (out / "skybox.ktx2").symlink_to(outside)
    refused = {c.product: c.detail for c in verify_bake(out) if c.status == "refused"}
    assert refused == {"skybox": "a symlink (products are plain files in the bake folder)"}
    with pytest.raises(InputError, match=r"skybox\.ktx2: a symlink \(products are plain"):
        EnvironmentLighting.load(ctx, out, registry=reg)
    assert reg.in_use("cube") == 0 and reg.in_use("texture") == 0
    (out / "skybox.ktx2").unlink()
    os.mkfifo(out / "skybox.ktx2")  # opening it would hang
    with pytest.raises(InputError, match=r"skybox\.ktx2: is a FIFO"):
        bake_from_folder(out)
    (out / "skybox.ktx2").unlink()
    os.replace(outside, out / "skybox.ktx2")
    with EnvironmentLighting.load(ctx, out, registry=reg) as light:  # a plain folder again
        assert not light.fallback
    # a product entry in a sub-folder that is a symlink (a --target layout)
    manifest = json.loads((out / "manifest.json").read_text())
    (tmp_path / "real").mkdir()
    os.replace(out / "irradiance.ktx2", tmp_path / "real" / "irradiance.ktx2")
    (out / "sub").symlink_to(tmp_path / "real")
    manifest["products"]["irradiance"]["folder"] = "sub"
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError, match=r"sub/irradiance\.ktx2: its folder is a symlink"):
        bake_from_folder(out)
