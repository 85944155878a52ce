// Reads every texel of a block-compressed texture with textureLoad (the driver decodes it),
// writing rgba32float rows: the Vulkan driver as an independent BC6H decoder in tests.

struct Params { width: u32, height: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var src: texture_2d<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.width || gid.y >= params.height { return; }
    out[gid.y * params.width + gid.x] = textureLoad(src, vec2<i32>(gid.xy), 0);
}
