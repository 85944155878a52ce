// Sum of (ln(1+decoded) - ln(1+source))^2 over RGB of one mip of a layered texture, where
// `decoded` is the BC6H texture sampled through the driver's own decoder. One partial sum
// per workgroup; the host adds them up (f32 per group of 64 texels, f64 on the host).

struct Params { width: u32, height: u32, groups_x: u32, groups_y: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var source: texture_2d_array<f32>;
@group(0) @binding(2) var decoded: texture_2d_array<f32>;
@group(0) @binding(3) var<storage, read_write> partial: array<f32>;

var<workgroup> sums: array<f32, 64>;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>,
        @builtin(local_invocation_index) lid: u32,
        @builtin(workgroup_id) wid: vec3<u32>) {
    var e = 0.0;
    if gid.x < params.width && gid.y < params.height {
        let c = vec2<i32>(gid.xy);
        let a = max(textureLoad(source, c, i32(gid.z), 0).rgb, vec3<f32>(0.0));
        let b = max(textureLoad(decoded, c, i32(gid.z), 0).rgb, vec3<f32>(0.0));
        // the encoder clamps to the half range; so must the reference
        let d = log(vec3<f32>(1.0) + b) - log(vec3<f32>(1.0) + min(a, vec3<f32>(65504.0)));
        e = dot(d, d);
    }
    sums[lid] = e;
    workgroupBarrier();
    for (var s = 32u; s > 0u; s = s >> 1u) {
        if lid < s { sums[lid] = sums[lid] + sums[lid + s]; }
        workgroupBarrier();
    }
    if lid == 0u {
        partial[(wid.z * params.groups_y + wid.y) * params.groups_x + wid.x] = sums[0];
    }
}
