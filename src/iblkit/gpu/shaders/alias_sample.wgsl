// Environment importance sampling from an iblkit alias-table file (docs/alias.md).
// Include with `//!include alias_sample` and declare the table binding yourself, e.g.
//   @group(0) @binding(3) var<storage, read> alias_table: AliasTable;
// The buffer holds the whole file unchanged: the 32-byte header, then 12-byte entries.
//!include common

struct AliasEntry {
    prob: f32,       // probability of keeping this bucket's own cell
    alias_idx: u32,  // the other cell of the bucket
    pdf: f32,        // solid-angle density of this cell: L_i / total
}

struct AliasTable {
    magic_lo: u32,
    magic_hi: u32,
    version: u32,
    width: u32,
    height: u32,
    flags: u32,
    total: f32,
    count: u32,
    entries: array<AliasEntry>,
}

struct AliasSample {
    dir: vec3<f32>,
    pdf: f32,
}

// (1 - cos, 1 + cos) of the row edge theta = pi * k / height, each accurate near its pole.
fn alias_row_edge(k: u32, height: u32) -> vec2<f32> {
    let h = f32(height);
    let s_top = sin(0.5 * PI * f32(k) / h);
    let s_bottom = sin(0.5 * PI * f32(height - k) / h);
    return vec2<f32>(2.0 * s_top * s_top, 2.0 * s_bottom * s_bottom);
}

// High 32 bits of the 64-bit product a * b (WGSL has no u64).
fn alias_mul_hi(a: u32, b: u32) -> u32 {
    let a_lo = a & 0xffffu;
    let a_hi = a >> 16u;
    let b_lo = b & 0xffffu;
    let b_hi = b >> 16u;
    let hi_lo = a_hi * b_lo;
    let mid = ((a_lo * b_lo) >> 16u) + (hi_lo & 0xffffu) + a_lo * b_hi;  // < 2^32
    return a_hi * b_hi + (hi_lo >> 16u) + (mid >> 16u);
}

// Bucket floor(floor(r * 2^32) * n / 2^32), exactly as AliasTable.sample computes it: an f32
// product r * n would round into the neighbouring bucket once n nears 2^24.
fn alias_pick_bucket(r: f32, n: u32) -> u32 {
    let fixed = u32(clamp(r * 4294967296.0, 0.0, 4294967040.0));
    return min(alias_mul_hi(fixed, n), n - 1u);
}

// A direction (+Y up) and its pdf from four uniforms in [0, 1): r.x picks the bucket, r.y the
// cell of the bucket, r.z the longitude and r.w cos(theta) inside the cell.
fn alias_sample(r: vec4<f32>) -> AliasSample {
    let w = alias_table.width;
    let h = alias_table.height;
    let n = alias_table.count;
    let idx = alias_pick_bucket(r.x, n);
    let e = alias_table.entries[idx];
    var cell = e.alias_idx;
    if r.y < e.prob { cell = idx; }
    let px = cell % w;
    let py = cell / w;
    let phi = ((f32(px) + r.z) / f32(w) - 0.5) * TWO_PI;
    let e0 = alias_row_edge(py, h);
    let e1 = alias_row_edge(py + 1u, h);
    // t = 1 - cos(theta) in the northern half, 1 + cos(theta) in the southern one, each
    // interpolated as e0 (1 - r) + e1 r so a cell touching the pole stays exact next to it.
    var t: f32;
    var cos_t: f32;
    if 2u * py + 1u <= h {
        t = e0.x * (1.0 - r.w) + e1.x * r.w;
        cos_t = 1.0 - t;
    } else {
        t = e0.y * (1.0 - r.w) + e1.y * r.w;
        cos_t = t - 1.0;
    }
    let sin_t = sqrt(max(t * (2.0 - t), 0.0));
    let d = vec3<f32>(sin_t * cos(phi), cos_t, sin_t * sin(phi));
    return AliasSample(d, alias_table.entries[cell].pdf);
}

// Index of the table cell containing direction d (need not be normalised). theta comes from
// atan2 rather than asin(d.y), which loses precision next to the poles.
fn alias_cell_of_dir(d: vec3<f32>) -> u32 {
    let w = alias_table.width;
    let h = alias_table.height;
    let u = atan2(d.z, d.x) / TWO_PI + 0.5;
    let v = atan2(length(d.xz), d.y) / PI;
    let px = min(u32(max(u, 0.0) * f32(w)), w - 1u);
    let py = min(u32(max(v, 0.0) * f32(h)), h - 1u);
    return py * w + px;
}

// Solid-angle density with which alias_sample draws direction d (0 on black cells).
fn alias_pdf(d: vec3<f32>) -> f32 {
    return alias_table.entries[alias_cell_of_dir(d)].pdf;
}
