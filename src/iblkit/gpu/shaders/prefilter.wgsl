// GGX prefilter of one output mip (split sum, n = v = r). The host precomputes every tap in
// tangent space (z = normal) with its source lod, since they are the same for all texels;
// the kernel only rotates each tap into the texel's frame and samples the source cube.
//!include common

struct Params { face: u32, count: u32, inv_weight: f32, pad: u32 }

@group(0) @binding(0) var<uniform> params: Params;
// xyz = tangent-space L (its z is the N.L weight), w = source lod
@group(0) @binding(1) var<storage, read> taps: array<vec4<f32>>;
@group(0) @binding(2) var src: texture_cube<f32>;
@group(0) @binding(3) var src_sampler: sampler;
@group(0) @binding(4) var dst: texture_storage_2d_array<rgba16float, write>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = params.face;
    if gid.x >= n || gid.y >= n { return; }
    let uv = (vec2<f32>(gid.xy) + 0.5) / f32(n);
    let frame = tangent_frame(normalize(cube_face_dir(gid.z, uv)));
    var sum = vec3<f32>(0.0);
    for (var i = 0u; i < params.count; i++) {
        let t = taps[i];
        let c = textureSampleLevel(src, src_sampler, frame * t.xyz, t.w).rgb;
        sum += c * t.z;
    }
    textureStore(dst, gid.xy, gid.z, vec4<f32>(sum * params.inv_weight, 1.0));
}
