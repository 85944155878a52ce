// Test kernel for split dispatches: writes each workgroup's linear index, once per group.
//!include common

struct Params { count: u32, pad0: u32, pad1: u32, pad2: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;

@compute @workgroup_size(1, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_workgroup(wid, nwg);
    if i >= params.count { return; }
    out[i] = i + 1u;
}
