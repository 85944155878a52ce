// BC5 and BC4 encoder: one thread per channel of a 4x4 block (BC5: R and G, each an
// independent BC4 block; BC4: R alone, CHANNELS = 1), TPB threads per workgroup, no workgroup
// memory or barriers (kernel version 2, issue 29; version 1 had one workgroup of 64 threads
// per block and a serial reduction; version 3 searches in floats, f32 or f16, see `cost`;
// every version writes the same bytes).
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
// ties to the earliest candidate in the order (mode, e0, e1): the thread tries them in that
// order and keeps a later one only when strictly better, so the bytes are those of version 1
// (which split the candidates over threads and took the least (error, candidate)) on every
// run, workgroup size and driver (exact arithmetic throughout: integers, in f32 below 2^24).

struct Params { blocks: u32, levels: u32, radius: u32, pad0: u32 }

//!include block_levels

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;  // packed RGBA8, R in the low byte
@group(0) @binding(2) var<storage, read> levels: array<Level>;
@group(0) @binding(3) var<storage, read_write> out: array<u32>;  // 2 words a block channel

const WORST: i32 = 1 << 30;
// Threads per workgroup (tests run several: same bytes).
override TPB: u32 = 64u;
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
// ... and to the nearest of the entries that e0 fixes (e0; mode 1 also 0 and 255): set once
// per e0 by `fix_e0`, not per candidate.
var<private> u0: SV;
var<private> u1: SV;
var<private> u2: SV;
var<private> u3: SV;

// floor(n / 7) and floor(n / 5) for integers n <= 7 x 255 as a product: both reciprocals round
// up, so multiples land on their quotient and the others stay below the next one
// (tests/test_bc5_gpu.py checks every n).
const R7: f32 = 0.14285715;
const R5: f32 = 0.2;

fn sq(x: SV) -> f32 {
    let y = vec4<f32>(x);
    return dot(y, y);
}

fn fix_e0(e0: i32, mode1: bool) {
    let va = SV(SS(f32(e0)));
    u0 = abs(v0 - va);
    u1 = abs(v1 - va);
    u2 = abs(v2 - va);
    u3 = abs(v3 - va);
    if mode1 {
        u0 = min(u0, z0);
        u1 = min(u1, z1);
        u2 = min(u2, z2);
        u3 = min(u3, z3);
    }
}

// Squared error of the channel for endpoints e0, e1 (indices: nearest entry; `fix_e0` ran for
// this e0). Kernel version 3: in floats on the texels as vectors, each palette entry an abs
// and a min per texel (a GPU's float rate is about twice its integer rate; no per-thread array
// in the loop). Exact: every value is an integer below 2^24 (16 x 255^2 at most), so the sums
// and their order are the integer version's.
fn cost(e0: i32, e1: i32) -> f32 {
    let a = f32(e0);
    let b = f32(e1);
    let vb = SV(SS(b));
    var b0 = min(u0, abs(v0 - vb));
    var b1 = min(u1, abs(v1 - vb));
    var b2 = min(u2, abs(v2 - vb));
    var b3 = min(u3, abs(v3 - vb));
    if e0 > e1 {
        for (var i = 2; i < 8; i++) {
            let p = SV(SS(floor((a * f32(8 - i) + b * f32(i - 1)) * R7)));
            b0 = min(b0, abs(v0 - p));
            b1 = min(b1, abs(v1 - p));
            b2 = min(b2, abs(v2 - p));
            b3 = min(b3, abs(v3 - p));
        }
    } else {
        // mode 1: 6 interpolated values (0 and 255 are in u)
        for (var i = 2; i < 6; i++) {
            let p = SV(SS(floor((a * f32(6 - i) + b * f32(i - 1)) * R5)));
            b0 = min(b0, abs(v0 - p));
            b1 = min(b1, abs(v1 - p));
            b2 = min(b2, abs(v2 - p));
            b3 = min(b3, abs(v3 - p));
        }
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

@compute @workgroup_size(TPB, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) t: u32) {
    let g = (wid.x + nwg.x * (wid.y + nwg.y * wid.z)) * TPB + t;
    let blk = g / CHANNELS;
    let c = g % CHANNELS;
    if blk >= params.blocks { return; }
    let lv = levels[block_level(blk, params.levels)];
    let b = blk - lv.first;
    for (var i = 0u; i < 16u; i++) {
        let x = min((b % lv.bw) * 4u + (i & 3u), lv.width - 1u);
        let y = min((b / lv.bw) * 4u + (i >> 2u), lv.height - 1u);
        cur[i] = i32((src[lv.texels + y * lv.width + x] >> (8u * c)) & 0xFFu);
    }
    v0 = SV(vec4<f32>(f32(cur[0]), f32(cur[1]), f32(cur[2]), f32(cur[3])));
    v1 = SV(vec4<f32>(f32(cur[4]), f32(cur[5]), f32(cur[6]), f32(cur[7])));
    v2 = SV(vec4<f32>(f32(cur[8]), f32(cur[9]), f32(cur[10]), f32(cur[11])));
    v3 = SV(vec4<f32>(f32(cur[12]), f32(cur[13]), f32(cur[14]), f32(cur[15])));
    z0 = min(v0, SV(SS(255.0)) - v0);
    z1 = min(v1, SV(SS(255.0)) - v1);
    z2 = min(v2, SV(SS(255.0)) - v2);
    z3 = min(v3, SV(SS(255.0)) - v3);
    let ex = extremes();
    var e = vec2<i32>(ex.x, ex.x);  // a flat channel is exact with e0 = e1
    if ex.x != ex.y {
        // candidates in the order (mode, e0, e1): mode 0 (e0 > e1) around (max, min), mode 1
        // (e0 <= e1) around (min6, max6), each endpoint within `radius`, clamped ones skipped
        let r = i32(params.radius);
        var best = f32(WORST);
        for (var mode = 0; mode < 2; mode++) {
            let c0 = select(ex.y, ex.z, mode == 1);
            let c1 = select(ex.x, ex.w, mode == 1);
            for (var e0 = max(c0 - r, 0); e0 <= min(c0 + r, 255); e0++) {
                // e1 within radius of c1 and on the mode's side of e0
                let lo = max(c1 - r, select(0, e0, mode == 1));
                let hi = min(c1 + r, select(e0 - 1, 255, mode == 1));
                fix_e0(e0, mode == 1);
                for (var e1 = lo; e1 <= hi; e1++) {
                    let cc = cost(e0, e1);
                    if cc < best { best = cc; e = vec2<i32>(e0, e1); }
                }
            }
        }
    }
    let bits = pack(e.x, e.y);
    out[2u * (CHANNELS * blk + c)] = bits.x;
    out[2u * (CHANNELS * blk + c) + 1u] = bits.y;
}
