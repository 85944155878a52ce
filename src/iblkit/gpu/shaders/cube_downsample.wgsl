// One level of the source mip chain: each texel is the 2x2 box average of the level above,
// per face (no cross-face filtering), summed in f32 and rounded once to the nearest half.
//!include cube_f16

@group(0) @binding(0) var src: texture_2d_array<f32>;
@group(0) @binding(1) var dst: texture_storage_2d_array<rgba16float, write>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = textureDimensions(dst).x;
    if gid.x >= n || gid.y >= n { return; }
    let p = vec2<i32>(gid.xy) * 2;
    let f = i32(gid.z);
    let s = textureLoad(src, p, f, 0) + textureLoad(src, p + vec2<i32>(1, 0), f, 0)
        + textureLoad(src, p + vec2<i32>(0, 1), f, 0) + textureLoad(src, p + vec2<i32>(1, 1), f, 0);
    textureStore(dst, gid.xy, gid.z, f16_nearest4(s * 0.25));
}
