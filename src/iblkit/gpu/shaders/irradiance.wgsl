// Diffuse irradiance: every output texel (normal n) sums E_k * max(0, n . w_k) over all clusters
// k (from irradiance_clusters.wgsl) and stores E / pi. No firefly clamp. Each invocation does a
// 2x2 block of texels so every cluster read (the same address across the workgroup, served by
// the cache) feeds four dot products; on lavapipe this beat workgroup-memory tiling 3-7x.
//!include common
//!include cube_f16

struct Params { size: u32, count: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> params: Params;
// [2k] = mean direction (xyz), [2k + 1] = energy (rgb)
@group(0) @binding(1) var<storage, read> clusters: array<vec4<f32>>;
@group(0) @binding(2) var dst: texture_storage_2d_array<rgba16float, write>;

fn texel_normal(face: u32, p: vec2<u32>) -> vec3<f32> {
    return normalize(cube_face_dir(face, (vec2<f32>(p) + 0.5) / f32(params.size)));
}

fn store(face: u32, p: vec2<u32>, acc: vec3<f32>) {
    if p.x < params.size && p.y < params.size {
        textureStore(dst, p, face, f16_nearest4(vec4<f32>(acc * INV_PI, 1.0)));
    }
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.xy * 2u;
    if p.x >= params.size || p.y >= params.size { return; }
    let f = gid.z;
    let n00 = texel_normal(f, p);
    let n10 = texel_normal(f, p + vec2<u32>(1u, 0u));
    let n01 = texel_normal(f, p + vec2<u32>(0u, 1u));
    let n11 = texel_normal(f, p + vec2<u32>(1u, 1u));
    var a00 = vec3<f32>(0.0);
    var a10 = vec3<f32>(0.0);
    var a01 = vec3<f32>(0.0);
    var a11 = vec3<f32>(0.0);
    for (var k = 0u; k < params.count; k++) {
        let w = clusters[2u * k].xyz;
        let e = clusters[2u * k + 1u].xyz;
        a00 += max(0.0, dot(n00, w)) * e;
        a10 += max(0.0, dot(n10, w)) * e;
        a01 += max(0.0, dot(n01, w)) * e;
        a11 += max(0.0, dot(n11, w)) * e;
    }
    store(f, p, a00);
    store(f, p + vec2<u32>(1u, 0u), a10);
    store(f, p + vec2<u32>(0u, 1u), a01);
    store(f, p + vec2<u32>(1u, 1u), a11);
}
