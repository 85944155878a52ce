// Reduces source mip 0 to 6*m*m clusters (m = cluster face size, a divisor of the source size):
// each cluster keeps its exact radiant energy sum(L * solid angle) and the luminance-weighted
// mean direction of its texels, so a sun smaller than a cluster keeps both energy and position.
//!include common

struct Params { m: u32, ratio: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var src: texture_2d_array<f32>;
// [2k] = mean direction (xyz), [2k + 1] = energy (rgb)
@group(0) @binding(2) var<storage, read_write> clusters: array<vec4<f32>>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let m = params.m;
    if gid.x >= m || gid.y >= m { return; }
    let face = gid.z;
    let r = params.ratio;
    let n = f32(m * r);
    var rad = vec3<f32>(0.0);
    var wsum = 0.0;
    var ydir = vec3<f32>(0.0);
    var gdir = vec3<f32>(0.0);
    for (var j = 0u; j < r; j++) {
        for (var i = 0u; i < r; i++) {
            let p = gid.xy * r + vec2<u32>(i, j);
            let d = cube_face_dir(face, (vec2<f32>(p) + 0.5) / n);
            let inv_len = inverseSqrt(dot(d, d));
            // child solid angles are proportional to |d|^-3; exact normalisation below
            let w = inv_len * inv_len * inv_len;
            let l = textureLoad(src, vec2<i32>(p), i32(face), 0).rgb;
            let y = max(0.0, dot(l, vec3<f32>(0.2126, 0.7152, 0.0722)));
            rad += w * l;
            wsum += w;
            ydir += (w * y * inv_len) * d;
            gdir += (w * inv_len) * d;
        }
    }
    var dir = gdir;
    if dot(ydir, ydir) > 0.0 { dir = ydir; }
    let omega = cube_texel_solid_angle(f32(gid.x), f32(gid.y), f32(m));
    let k = (face * m + gid.y) * m + gid.x;
    clusters[2u * k] = vec4<f32>(normalize(dir), 0.0);
    clusters[2u * k + 1u] = vec4<f32>(rad * (omega / wsum), 0.0);
}
