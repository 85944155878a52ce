// Test kernel for alias_sample.wgsl: samples from given uniforms, evaluates pdf at given
// directions, and picks buckets of a table of `pick_count` entries from uniforms[i].x.
//!include alias_sample

struct Params { samples: u32, queries: u32, pick_count: u32, pad: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> alias_table: AliasTable;
@group(0) @binding(2) var<storage, read> uniforms: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> queries: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> samples_out: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> pdf_out: array<f32>;
@group(0) @binding(6) var<storage, read_write> bucket_out: array<u32>;

@compute @workgroup_size(64, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = linear_workgroup(wid, nwg) * 64u + lid;
    if i < params.samples {
        let s = alias_sample(uniforms[i]);
        samples_out[i] = vec4<f32>(s.dir, s.pdf);
        bucket_out[i] = alias_pick_bucket(uniforms[i].x, params.pick_count);
    }
    if i < params.queries {
        pdf_out[i] = alias_pdf(queries[i].xyz);
    }
}
