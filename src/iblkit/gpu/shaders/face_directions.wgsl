// Writes the normalised direction of every texel centre of a cube (size n) into `out`,
// laid out [face][row][column] xyz + pad: the reference check of the face conventions.
//!include common

struct Params { size: u32, pad0: u32, pad1: u32, pad2: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = params.size;
    if gid.x >= n || gid.y >= n { return; }
    let uv = (vec2<f32>(gid.xy) + 0.5) / f32(n);
    let d = normalize(cube_face_dir(gid.z, uv));
    out[(gid.z * n + gid.y) * n + gid.x] = vec4<f32>(d, 0.0);
}
