// Equirect -> cube mip 0 with a footprint filter: each cube texel is the solid-angle-weighted
// mean of ns x nt stratified bilinear taps over its own area, where ns, nt are chosen so that
// consecutive taps are at most `spacing` equirect pixels apart (at least 1, at most max_sub).
// The sampler repeats in u (the -X seam wraps) and clamps in v; one tap when the face is denser.
//!include common
//!include cube_f16

struct Params { size: u32, max_sub: u32, eq_width: f32, eq_height: f32, spacing: f32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var equirect: texture_2d<f32>;
@group(0) @binding(2) var eq_sampler: sampler;
@group(0) @binding(3) var dst: texture_storage_2d_array<rgba16float, write>;

// Equirect position (in pixels) of the point uv of a face.
fn eq_pixels(face: u32, uv: vec2<f32>) -> vec2<f32> {
    return dir_to_equirect_uv(cube_face_dir(face, uv)) * vec2<f32>(params.eq_width, params.eq_height);
}

// Taps needed along one texel edge: its span in equirect pixels (u wrapped) over the spacing.
fn taps_along(a: vec2<f32>, b: vec2<f32>) -> u32 {
    var d = abs(b - a);
    d.x = min(d.x, params.eq_width - d.x);
    let n = ceil(max(d.x, d.y) / params.spacing);
    return clamp(u32(n), 1u, params.max_sub);
}

// Direction of tap (i, j) of an ns x nt grid over the texel centred at c (face uv, texel 1/inv).
fn tap_dir(face: u32, c: vec2<f32>, inv: f32, i: u32, j: u32, ns: u32, nt: u32) -> vec3<f32> {
    let sub = (vec2<f32>(f32(i), f32(j)) + 0.5) / vec2<f32>(f32(ns), f32(nt)) - 0.5;
    return cube_face_dir(face, c + sub * inv);
}

fn tap(d: vec3<f32>) -> vec3<f32> {
    return textureSampleLevel(equirect, eq_sampler, dir_to_equirect_uv(d), 0.0).rgb;
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = params.size;
    if gid.x >= n || gid.y >= n { return; }
    let face = gid.z;
    let inv = 1.0 / f32(n);
    let c = (vec2<f32>(gid.xy) + 0.5) * inv;
    let hx = vec2<f32>(0.5 * inv, 0.0);
    let hy = vec2<f32>(0.0, 0.5 * inv);
    let ns = taps_along(eq_pixels(face, c - hx), eq_pixels(face, c + hx));
    let nt = taps_along(eq_pixels(face, c - hy), eq_pixels(face, c + hy));
    // accumulate differences from the first tap, so a constant map stays exactly constant
    let first = tap(tap_dir(face, c, inv, 0u, 0u, ns, nt));
    var acc = vec3<f32>(0.0);
    var wsum = 0.0;
    for (var j = 0u; j < nt; j++) {
        for (var i = 0u; i < ns; i++) {
            let d = tap_dir(face, c, inv, i, j, ns, nt);
            // solid angle per unit face area is |d|^-3 for d = (s, t, 1) up to a constant
            let r = inverseSqrt(dot(d, d));
            let w = r * r * r;
            acc += w * (tap(d) - first);
            wsum += w;
        }
    }
    textureStore(dst, gid.xy, face, f16_nearest4(vec4<f32>(first + acc / wsum, 1.0)));
}
