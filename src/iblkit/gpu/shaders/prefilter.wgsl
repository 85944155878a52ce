// GGX prefilter of one output mip (split sum, n = v = r). The host precomputes every tap in
// tangent space (z = normal) with its source lod, since they are the same for all texels;
// the kernel only rotates each tap into the texel's frame and samples the source cube.
//
// A workgroup of 256 threads covers a tile of texels with 2^lanes_log2 threads per texel:
// lane p sums taps p, p + lanes, ... in order, then the lanes' partial sums are added in a
// fixed tree, so the result is deterministic. Small mips have few texels and many taps; one
// thread per texel would leave the GPU idle behind a few long serial loops.
//!include common

const GROUP: u32 = 256u;

struct Params {
    face: u32,
    count: u32,
    inv_weight: f32,
    lanes_log2: u32,
    tile_w_log2: u32,
    tile_h_log2: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// xyz = tangent-space L (its z is the N.L weight), w = source lod
@group(0) @binding(1) var<storage, read> taps: array<vec4<f32>>;
@group(0) @binding(2) var src: texture_cube<f32>;
@group(0) @binding(3) var src_sampler: sampler;
@group(0) @binding(4) var dst: texture_storage_2d_array<rgba16float, write>;

var<workgroup> partial: array<vec3<f32>, GROUP>;

@compute @workgroup_size(256, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let n = params.face;
    let lanes = 1u << params.lanes_log2;
    let lane = li & (lanes - 1u);
    let slot = li >> params.lanes_log2;
    let tile_w = 1u << params.tile_w_log2;
    let x = (wid.x << params.tile_w_log2) + (slot & (tile_w - 1u));
    let y = (wid.y << params.tile_h_log2) + (slot >> params.tile_w_log2);
    let inside = x < n && y < n;
    // threads past the face edge skip the taps but still meet every barrier
    let count = select(0u, params.count, inside);
    let uv = (vec2<f32>(f32(x), f32(y)) + 0.5) / f32(n);
    let frame = tangent_frame(normalize(cube_face_dir(wid.z, uv)));
    var sum = vec3<f32>(0.0);
    for (var i = lane; i < count; i += lanes) {
        let t = taps[i];
        let c = textureSampleLevel(src, src_sampler, frame * t.xyz, t.w).rgb;
        sum += c * t.z;
    }
    if lanes > 1u {
        partial[li] = sum;
        workgroupBarrier();
        for (var s = lanes >> 1u; s > 0u; s >>= 1u) {
            if lane < s { partial[li] += partial[li + s]; }
            workgroupBarrier();
        }
        sum = partial[li];
    }
    if inside && lane == 0u {
        textureStore(dst, vec2<u32>(x, y), wid.z, vec4<f32>(sum * params.inv_weight, 1.0));
    }
}
