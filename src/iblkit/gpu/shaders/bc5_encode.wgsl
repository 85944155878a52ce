// BC5 and BC4 encoder: one thread per channel of a 4x4 block (BC5: R and G, each an
// independent BC4 block; BC4: R alone, CHANNELS = 1), TPB threads per workgroup (kernel
// version 2, issue 29; version 1 had one workgroup of 64 threads per block and a serial
// reduction; version 3 searches in floats, f32 or f16, see `cost`; version 4 prunes the search
// with lower bounds and sorts a workgroup's block channels by how long their search will run,
// see `main`; every version writes the same bytes).
//
// One dispatch encodes the blocks of every level (and texture) it is given as one flat list,
// as bc7_encode.wgsl does: thread g takes channel g % CHANNELS of block g / CHANNELS, found
// through `levels`.
//
// Per channel both BC4 modes are searched: 8 values (e0 > e1) with endpoints within `radius`
// of the block's max / min, and 6 values plus 0 and 255 (e0 <= e1) with endpoints within
// `radius` of the min / max of the texels that are not 0 or 255. Every candidate's indices
// are chosen against its exact palette, decoded as the decoders do it (integer division,
// truncating: imagecodecs and texture2ddecoder agree on that). The least squared error wins,
// ties to the earliest candidate in the order (mode, e0, e1): candidates are visited in
// another order (nearest the extremes first, so that the bounds prune early) and compared as
// (error, place in that order), so the bytes are those of version 1 (which split the
// candidates over threads and took the least (error, candidate)) on every run, workgroup
// size and driver (exact arithmetic throughout: integers, in f32 below 2^24).

struct Params { blocks: u32, levels: u32, radius: u32, pad0: u32 }

//!include block_levels

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;  // packed RGBA8, R in the low byte
@group(0) @binding(2) var<storage, read> levels: array<Level>;
@group(0) @binding(3) var<storage, read_write> out: array<u32>;  // 2 words a block channel

// Threads per workgroup, at most MAX_TPB (tests run several: same bytes).
override TPB: u32 = 256u;
const MAX_TPB: u32 = 256u;
// Channels per block: 2 (BC5, R then G) or 1 (BC4, R).
override CHANNELS: u32 = 2u;

fn palette(e0: i32, e1: i32, i: i32) -> i32 {
    if i == 0 { return e0; }
    if i == 1 { return e1; }
    if e0 > e1 { return (e0 * (8 - i) + e1 * (i - 1)) / 7; }
    if i == 6 { return 0; }
    if i == 7 { return 255; }
    return (e0 * (6 - i) + e1 * (i - 1)) / 5;
}

// The search's number type: f32, or f16 on a GPU with shader-f16 (bc5_gpu.py, `f16_search`,
// then compiles this text with `enable f16;` and SS = f16: NVIDIA runs two f16 lanes an
// instruction; lavapipe emulates f16, 80x slower). Either is exact: texels, palette entries
// and their differences are integers of at most 255 (f16 holds integers to 2048), and the
// squares are summed in f32.
alias SS = f32;
alias SV = vec4<SS>;

// This thread's channel of its block: as integers (extremes, packing) and as four vectors
// (the search), with each texel's distance to the nearer of 0 and 255 (mode 1's fixed entries,
// the same for every candidate).
var<private> cur: array<i32, 16>;
var<private> v0: SV;
var<private> v1: SV;
var<private> v2: SV;
var<private> v3: SV;
var<private> z0: SV;
var<private> z1: SV;
var<private> z2: SV;
var<private> z3: SV;

// floor(n / 7) and floor(n / 5) for integers n <= 7 x 255 as a product: both reciprocals round
// up, so multiples land on their quotient and the others stay below the next one
// (tests/test_bc5_gpu.py checks every n).
const R7: f32 = 0.14285715;
const R5: f32 = 0.2;

fn sq(x: SV) -> f32 {
    let y = vec4<f32>(x);
    return dot(y, y);
}

// How `cost` loops over the interpolated entries: a fixed count for both modes (mode 1's two
// last entries repeat e0), which a CPU driver unrolls (lavapipe: 1.4x faster than the mode's own
// count), or each mode's own count (NVIDIA: 7 % faster; bc5_gpu.py picks by driver).
override FIXED_LOOP: bool = true;

// Squared error of the channel for endpoints e0, e1 in mode 0 (e0 > e1, 8 values) or mode 1
// (`six`: 6 values, 0 and 255, which come from z), indices the nearest entry. In floats on the
// texels as vectors, each entry an abs and a min per texel. Exact: every value is an integer
// below 2^24 (16 x 255^2 at most), so the sums and their order are the integer version's.
fn cost(e0: i32, e1: i32, six: bool) -> f32 {
    let a = f32(e0);
    let b = f32(e1);
    let va = SV(SS(a));
    let vb = SV(SS(b));
    var b0 = min(abs(v0 - va), abs(v0 - vb));
    var b1 = min(abs(v1 - va), abs(v1 - vb));
    var b2 = min(abs(v2 - va), abs(v2 - vb));
    var b3 = min(abs(v3 - va), abs(v3 - vb));
    let n = select(8.0, 6.0, six);
    let rn = select(R7, R5, six);
    for (var i = 2; i < select(8, 6, six && !FIXED_LOOP); i++) {
        let w = f32(i);
        let p = SV(SS(select(floor((a * (n - w) + b * (w - 1.0)) * rn), a, six && i >= 6)));
        b0 = min(b0, abs(v0 - p));
        b1 = min(b1, abs(v1 - p));
        b2 = min(b2, abs(v2 - p));
        b3 = min(b3, abs(v3 - p));
    }
    if six {
        b0 = min(b0, z0);
        b1 = min(b1, z1);
        b2 = min(b2, z2);
        b3 = min(b3, z3);
    }
    return sq(b0) + sq(b1) + sq(b2) + sq(b3);
}

// The 64-bit BC4 block (low, high) of the channel in `cur` for endpoints e0, e1.
fn pack(e0: i32, e1: i32) -> vec2<u32> {
    var pal: array<i32, 8>;
    for (var i = 0; i < 8; i++) { pal[i] = palette(e0, e1, i); }
    var lo = u32(e0) | (u32(e1) << 8u);
    var hi = 0u;
    for (var t = 0u; t < 16u; t++) {
        let x = cur[t];
        var best = 1 << 20;
        var bi = 0u;
        for (var i = 0; i < 8; i++) {
            let d = pal[i] - x;
            if d * d < best { best = d * d; bi = u32(i); }
        }
        let pos = 16u + 3u * t;  // 48 index bits from bit 16
        if pos < 32u { lo |= bi << pos; }
        if pos + 3u > 32u && pos < 32u { hi |= bi >> (32u - pos); }
        if pos >= 32u { hi |= bi << (pos - 32u); }
    }
    return vec2<u32>(lo, hi);
}

// The channel's min, max, and min, max over the texels that are not 0 or 255.
fn extremes() -> vec4<i32> {
    var mn = 255;
    var mx = 0;
    var mn6 = 255;
    var mx6 = 0;
    for (var t = 0u; t < 16u; t++) {
        let x = cur[t];
        mn = min(mn, x);
        mx = max(mx, x);
        if x != 0 && x != 255 { mn6 = min(mn6, x); mx6 = max(mx6, x); }
    }
    if mn6 > mx6 { mn6 = mx6; }
    return vec4<i32>(mn, mx, mn6, mx6);
}

// `cur` as the search's vectors (and mode 1's distances to 0 and 255).
fn load_vectors() {
    v0 = SV(vec4<f32>(f32(cur[0]), f32(cur[1]), f32(cur[2]), f32(cur[3])));
    v1 = SV(vec4<f32>(f32(cur[4]), f32(cur[5]), f32(cur[6]), f32(cur[7])));
    v2 = SV(vec4<f32>(f32(cur[8]), f32(cur[9]), f32(cur[10]), f32(cur[11])));
    v3 = SV(vec4<f32>(f32(cur[12]), f32(cur[13]), f32(cur[14]), f32(cur[15])));
    z0 = min(v0, SV(SS(255.0)) - v0);
    z1 = min(v1, SV(SS(255.0)) - v1);
    z2 = min(v2, SV(SS(255.0)) - v2);
    z3 = min(v3, SV(SS(255.0)) - v3);
}

// The p-th endpoint offset of a row or column: 0, then 1..r in the direction `free` (where the
// extreme texel needs no bound), then 1..r the other way (where the bound grows with each).
fn offset(p: i32, free: i32, r: i32) -> i32 {
    if p <= r { return free * p; }
    return -free * (p - r);
}

// Lower bounds on a candidate's error from the texels at the extremes alone: mode 0, the max
// texel is at least max - e0 from every entry when e0 is below it (and the min texel e1 - min);
// mode 1, the texel at min6 is at least min(min6, e0 - min6) from the palette (0 is one of its
// entries; 255 is farther than e0), the one at max6 likewise. Two terms of one texel (min6 =
// max6) bound its error by the larger, not the sum.
fn row_bound(e0: i32, ex: vec4<i32>, six: bool) -> f32 {
    let d = select(max(ex.y - e0, 0), min(ex.z, max(e0 - ex.z, 0)), six);
    return f32(d * d);
}

fn column_bound(e1: i32, ex: vec4<i32>, six: bool) -> f32 {
    let d = select(max(e1 - ex.x, 0), min(255 - ex.w, max(ex.w - e1, 0)), six);
    return f32(d * d);
}

// A workgroup's block channels sorted by how long their search runs (a bucket of the first
// candidate's error: the bounds prune less the larger it is), so that the threads of a warp
// end their loops together; a counting sort in workgroup memory.
const BUCKETS: u32 = 64u;
var<workgroup> counts: array<atomic<u32>, BUCKETS>;
var<workgroup> cursor: array<atomic<u32>, BUCKETS>;
var<workgroup> bucket_start: array<u32, BUCKETS>;
var<workgroup> sorted_thread: array<u32, MAX_TPB>;
var<workgroup> sorted_texels: array<vec4<u32>, MAX_TPB>;
var<workgroup> sorted_first: array<f32, MAX_TPB>;

fn bucket(err: f32) -> u32 {
    return min(u32(floor(log2(1.0 + err) * 3.0)), BUCKETS - 1u);
}

// This thread's channel: `cur` from the source (nothing for threads past the last block).
fn load_channel(g: u32) {
    let blk = g / CHANNELS;
    let c = g % CHANNELS;
    let lv = levels[block_level(blk, params.levels)];
    let b = blk - lv.first;
    for (var i = 0u; i < 16u; i++) {
        let x = min((b % lv.bw) * 4u + (i & 3u), lv.width - 1u);
        let y = min((b / lv.bw) * 4u + (i >> 2u), lv.height - 1u);
        cur[i] = i32((src[lv.texels + y * lv.width + x] >> (8u * c)) & 0xFFu);
    }
}

fn packed_channel() -> vec4<u32> {
    var w = vec4<u32>(0u);
    for (var i = 0u; i < 16u; i++) { w[i >> 2u] |= u32(cur[i]) << (8u * (i & 3u)); }
    return w;
}

fn unpack_channel(w: vec4<u32>) {
    for (var i = 0u; i < 16u; i++) { cur[i] = i32((w[i >> 2u] >> (8u * (i & 3u))) & 0xFFu); }
}

@compute @workgroup_size(TPB, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) t: u32) {
    let first_thread = (wid.x + nwg.x * (wid.y + nwg.y * wid.z)) * TPB;
    let live = first_thread + t < params.blocks * CHANNELS;
    // 1. Each thread its own channel: the first candidate (mode 0 at the max and min) and the
    // bucket of its error (flat channels and threads past the end: 0, no search).
    var first = 0.0;
    for (var i = 0u; i < 16u; i++) { cur[i] = 0; }
    if live {
        load_channel(first_thread + t);
        let ex = extremes();
        if ex.x != ex.y {
            load_vectors();
            first = cost(ex.y, ex.x, false);
        }
    }
    let key = bucket(first);
    for (var k = t; k < BUCKETS; k += TPB) {
        atomicStore(&counts[k], 0u);
        atomicStore(&cursor[k], 0u);
    }
    workgroupBarrier();
    atomicAdd(&counts[key], 1u);
    workgroupBarrier();
    for (var k = t; k < BUCKETS; k += TPB) {
        var s = 0u;
        for (var j = 0u; j < k; j++) { s += atomicLoad(&counts[j]); }
        bucket_start[k] = s;
    }
    workgroupBarrier();
    // (the order within a bucket varies from run to run; each channel's result does not)
    let place = bucket_start[key] + atomicAdd(&cursor[key], 1u);
    sorted_thread[place] = t;
    sorted_texels[place] = packed_channel();
    sorted_first[place] = first;
    workgroupBarrier();

    // 2. This thread searches the channel sorted to its place.
    let g = first_thread + sorted_thread[t];
    if g >= params.blocks * CHANNELS { return; }
    unpack_channel(sorted_texels[t]);
    load_vectors();
    let ex = extremes();
    var e = vec2<i32>(ex.x, ex.x);  // a flat channel is exact with e0 = e1
    if ex.x != ex.y {
        let r = i32(params.radius);
        let side = 2 * r + 1;
        // the best so far as (error, place in the order (mode, e0, e1)): the first candidate
        var best = sorted_first[t];
        var best_at = r * side + r;
        e = vec2<i32>(ex.y, ex.x);
        var mode = 0;
        var pa = 0;  // row (e0) and column (e1) positions, see `offset`
        var pb = 0;
        loop {
            // the next candidate the bounds cannot rule out
            var found = false;
            var e0 = 0;
            var e1 = 0;
            var at = 0;
            loop {
                pb++;
                if pb > 2 * r {
                    pb = 0;
                    pa++;
                    if pa > 2 * r {
                        pa = 0;
                        mode++;
                        if mode > 1 { break; }
                    }
                }
                let six = mode == 1;
                // mode 0 around (max, min), e0 free upwards; mode 1 around (min6, max6),
                // e0 free downwards
                let da = offset(pa, select(1, -1, six), r);
                let db = offset(pb, select(-1, 1, six), r);
                e0 = select(ex.y, ex.z, six) + da;
                e1 = select(ex.x, ex.w, six) + db;
                if e0 < 0 || e0 > 255 { pb = 2 * r; continue; }  // the row is out
                let ra = row_bound(e0, ex, six);
                if ra > best { pa = 2 * r; pb = 2 * r; continue; }  // so are the mode's next rows
                if e1 < 0 || e1 > 255 || (e0 > e1) == six { continue; }
                let rb = column_bound(e1, ex, six);
                let lb = select(ra + rb, max(ra, rb), six && ex.z == ex.w);
                if lb > best { if pb > r { pb = 2 * r; } continue; }  // so are the row's next
                at = mode * side * side + (da + r) * side + (db + r);
                if lb == best && at > best_at { continue; }
                found = true;
                break;
            }
            if !found { break; }
            let cc = cost(e0, e1, mode == 1);
            if cc < best || (cc == best && at < best_at) {
                best = cc;
                best_at = at;
                e = vec2<i32>(e0, e1);
            }
        }
    }
    let blk = g / CHANNELS;
    let c = g % CHANNELS;
    let bits = pack(e.x, e.y);
    out[2u * (CHANNELS * blk + c)] = bits.x;
    out[2u * (CHANNELS * blk + c) + 1u] = bits.y;
}
