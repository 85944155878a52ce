// BC5 encoder: one workgroup per 4x4 block, its 64 threads over the endpoint candidates of
// channel R and G, each an independent BC4 block.
//
// One dispatch encodes the blocks of every level (and texture) it is given as one flat list,
// as bc7_encode.wgsl does (workgroup g: block g, found through `levels`).
//
// Per channel both BC4 modes are searched: 8 values (e0 > e1) with endpoints within `radius`
// of the block's max / min, and 6 values plus 0 and 255 (e0 <= e1) with endpoints within
// `radius` of the min / max of the texels that are not 0 or 255. Every candidate's indices
// are chosen against its exact palette, decoded as the decoders do it (integer division,
// truncating: imagecodecs and texture2ddecoder agree on that). The least squared error wins,
// ties to the earliest candidate in the order (mode, e0, e1): each thread keeps its own best
// and one thread picks the least (error, candidate) of them, so the bytes are the same on every
// run, workgroup size and driver (integer arithmetic throughout).

struct Params { blocks: u32, levels: u32, radius: u32, pad0: u32 }

//!include block_levels

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;  // packed RGBA8, R in the low byte
@group(0) @binding(2) var<storage, read> levels: array<Level>;
@group(0) @binding(3) var<storage, read_write> out: array<vec4<u32>>;

const THREADS: u32 = 64u;
const WORST: i32 = 1 << 30;

var<workgroup> v: array<i32, 32>;  // channel c's texel t at 16c + t
var<workgroup> red_cost: array<i32, 128>;  // per channel c at 64c + thread
var<workgroup> red_idx: array<u32, 128>;

fn palette(e0: i32, e1: i32, i: i32) -> i32 {
    if i == 0 { return e0; }
    if i == 1 { return e1; }
    if e0 > e1 { return (e0 * (8 - i) + e1 * (i - 1)) / 7; }
    if i == 6 { return 0; }
    if i == 7 { return 255; }
    return (e0 * (6 - i) + e1 * (i - 1)) / 5;
}

// This thread's copy of the channel being searched (read 324 / 64 times per channel: a
// private copy keeps CPU drivers from gathering each read from workgroup memory).
var<private> cur: array<i32, 16>;

// Squared error of the channel in `cur` for endpoints e0, e1 (indices: nearest entry).
fn cost(e0: i32, e1: i32) -> i32 {
    var pal: array<i32, 8>;
    for (var i = 0; i < 8; i++) { pal[i] = palette(e0, e1, i); }
    var err = 0;
    for (var t = 0u; t < 16u; t++) {
        let x = cur[t];
        var best = 1 << 20;
        for (var i = 0; i < 8; i++) {
            let d = pal[i] - x;
            best = min(best, d * d);
        }
        err += best;
    }
    return err;
}

// The 64-bit BC4 block (low, high) of channel c for endpoints e0, e1.
fn pack(c: u32, e0: i32, e1: i32) -> vec2<u32> {
    var pal: array<i32, 8>;
    for (var i = 0; i < 8; i++) { pal[i] = palette(e0, e1, i); }
    var lo = u32(e0) | (u32(e1) << 8u);
    var hi = 0u;
    for (var t = 0u; t < 16u; t++) {
        let x = v[16u * c + t];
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

// Channel c's min, max, and min, max over the texels that are not 0 or 255.
fn extremes(c: u32) -> vec4<i32> {
    var mn = 255;
    var mx = 0;
    var mn6 = 255;
    var mx6 = 0;
    for (var t = 0u; t < 16u; t++) {
        let x = v[16u * c + t];
        mn = min(mn, x);
        mx = max(mx, x);
        if x != 0 && x != 255 { mn6 = min(mn6, x); mx6 = max(mx6, x); }
    }
    if mn6 > mx6 { mn6 = mx6; }
    return vec4<i32>(mn, mx, mn6, mx6);
}

// Endpoints of candidate j of a channel: j = (mode * side + a) * side + b; mode 0 is
// e0 > e1 around (max, min), mode 1 e0 <= e1 around (min6, max6). (-1, -1): not a valid one
// (an endpoint clamped, or the wrong order for its mode).
fn endpoints(j: u32, ex: vec4<i32>, r: i32) -> vec2<i32> {
    let side = u32(2 * r + 1);
    let mode = j / (side * side);
    let a = i32((j / side) % side) - r;
    let b = i32(j % side) - r;
    let e0 = select(ex.y, ex.z, mode == 1u) + a;
    let e1 = select(ex.x, ex.w, mode == 1u) + b;
    let inside = e0 >= 0 && e0 <= 255 && e1 >= 0 && e1 <= 255;
    let ordered = select(e0 > e1, e0 <= e1, mode == 1u);
    if !inside || !ordered { return vec2<i32>(-1); }
    return vec2<i32>(e0, e1);
}

@compute @workgroup_size(THREADS, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) t: u32) {
    let g = wid.x + nwg.x * (wid.y + nwg.y * wid.z);
    if g >= params.blocks { return; }
    let lv = levels[block_level(g, params.levels)];
    if t < 32u {
        let i = t & 15u;
        let b = g - lv.first;
        let x = min((b % lv.bw) * 4u + (i & 3u), lv.width - 1u);
        let y = min((b / lv.bw) * 4u + (i >> 2u), lv.height - 1u);
        v[t] = i32((src[lv.texels + y * lv.width + x] >> (8u * (t >> 4u))) & 0xFFu);
    }
    workgroupBarrier();
    let r = i32(params.radius);
    let side = u32(2 * r + 1);
    let per = 2u * side * side;  // candidates per channel
    var ex = array<vec4<i32>, 2>(extremes(0u), extremes(1u));
    var best = array<i32, 2>(WORST, WORST);
    var best_j = array<u32, 2>(0u, 0u);
    for (var c = 0u; c < 2u; c++) {
        if ex[c].x == ex[c].y { continue; }  // a flat channel is exact with e0 = e1
        for (var i = 0u; i < 16u; i++) { cur[i] = v[16u * c + i]; }
        // this thread's candidates k = t, t + THREADS, ... that belong to channel c
        let skip = select(0u, (c * per - t + THREADS - 1u) / THREADS, c * per > t);
        let first = t + skip * THREADS;
        for (var k = first; k < (c + 1u) * per; k += THREADS) {
            let j = k - c * per;
            let e = endpoints(j, ex[c], r);
            if e.x >= 0 {
                let cc = cost(e.x, e.y);
                if cc < best[c] { best[c] = cc; best_j[c] = j; }
            }
        }
    }
    for (var c = 0u; c < 2u; c++) {
        red_cost[64u * c + t] = best[c];
        red_idx[64u * c + t] = best_j[c];
    }
    workgroupBarrier();
    if t == 0u {
        // the least (error, candidate) per channel, over the threads' own bests
        var win = array<u32, 2>(0u, 0u);
        for (var c = 0u; c < 2u; c++) {
            var bc = WORST;
            for (var k = 0u; k < THREADS; k++) {
                let e = red_cost[64u * c + k];
                let i = red_idx[64u * c + k];
                if e < bc || (e == bc && i < win[c]) { bc = e; win[c] = i; }
            }
        }
        var res: vec4<u32>;
        for (var c = 0u; c < 2u; c++) {
            var e = vec2<i32>(ex[c].x, ex[c].x);
            if ex[c].x != ex[c].y { e = endpoints(win[c], ex[c], r); }
            let blk = pack(c, e.x, e.y);
            res[2u * c] = blk.x;
            res[2u * c + 1u] = blk.y;
        }
        out[g] = res;
    }
}
