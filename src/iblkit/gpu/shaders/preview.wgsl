// Split-sum preview: the skybox behind the sphere grid of preview_scene.wgsl, each sphere lit
//   diffuse  = irradiance(N) * albedo                      (irradiance stores E / pi)
//   specular = prefiltered(R, lod = r (M - 1)) * (F0 A + B),  (A, B) = LUT(N.V, r)
// or, for a multiscatter (DFG) LUT storing (B, A + B), the same F0 A + B as mix(x, y, F0).
// The host prepends the resource registry's declarations (group 1): products are addressed by
// their registry slot index through registry_sample_cube / registry_sample_2d.
//!include preview_scene

override LUT_DFG: f32 = 0.0; // 1: the LUT holds Filament's DFG layout (bake --lut multiscatter)

@group(0) @binding(1) var ibl_sampler: sampler;
@group(0) @binding(2) var<storage, read_write> out_rgba: array<vec4<f32>>;

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= scene.width || gid.y >= scene.height { return; }
    let dir = camera_dir(gid.xy);
    let hit = trace(vec3<f32>(0.0, 0.0, scene.cam_z), dir);
    var rgb: vec3<f32>;
    var tag = 0.0;
    if hit.id < 0 {
        rgb = registry_sample_cube(scene.slots.x, ibl_sampler, to_env(dir), 0.0).rgb;
    } else {
        let m = material(u32(hit.id));
        let n = hit.normal;
        let n_dot_v = max(dot(n, -dir), 0.0);
        let r = reflect(dir, n);
        let irr = registry_sample_cube(scene.slots.y, ibl_sampler, to_env(n), 0.0).rgb;
        let lod = m.roughness * (scene.mip_count - 1.0);
        let pre = registry_sample_cube(scene.slots.z, ibl_sampler, to_env(r), lod).rgb;
        let ab = registry_sample_2d(scene.slots.w, ibl_sampler,
                                    vec2<f32>(n_dot_v, m.roughness), 0.0).rg;
        var scale = m.f0 * ab.x + ab.y;
        if LUT_DFG > 0.5 {
            scale = mix(vec3<f32>(ab.x), vec3<f32>(ab.y), m.f0);
        }
        rgb = irr * m.albedo + pre * scale;
        tag = f32(hit.id + 1);
    }
    out_rgba[gid.y * scene.width + gid.x] = vec4<f32>(rgb, tag);
}
