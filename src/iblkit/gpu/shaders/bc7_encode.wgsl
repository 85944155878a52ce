// BC7 encoder: one thread per 4x4 block, TPB blocks per workgroup.
//
// One dispatch encodes the blocks of every level (and texture) it is given as one flat list:
// thread g (workgroups linear over x, y, z, TPB threads each) takes block g, whose level is
// the last entry of `levels` starting at or before g. Texels come from a buffer of packed
// RGBA8 (R in the low byte), clamped to the level (edge replication, like the CPU encoders).
//
// A candidate is one fit of one mode: mode 6; mode 5 per channel rotation; mode 4 per
// rotation and index mode; modes 1, 3, 7, 0, 2 per partition, in the order of `cands` (mode
// 6, 5, 4, 1, 3, 7, 0, 2; ranks in order). The search (kernel versions 2 and 3, issue 29):
// 1. Partitions are ranked per block and per index precision by an estimate of their error:
//    per subset, the variance left off its principal axis (moments of the subset, one pass)
//    plus the error of rounding each texel's place on that axis to an even ramp of 4 or 8
//    entries between the subset's extremes. Each partitioned mode keeps its best few.
// 2. The unpartitioned candidates (modes 6, 5, 4) get the full fit (estimate bit 2; else
//    estimates, which may be finalists), the partitioned ones a cheap estimate:
//    principal-axis endpoints, `iters` least-squares refits, each quantised once with the
//    p-bits nearest the float endpoints (estimate bit 1: with every p-bit combination),
//    indices by projection; an estimate stops above `slack` times the best unpartitioned
//    error (and is dropped).
// 3. The `finalists` least estimates get the full fit: `piters` refits, each quantised with
//    every allowed p-bit combination, indices against the exact decoded palette, then
//    `refine` rounds of +-1 steps on each stored endpoint value.
// 4. Near-lossless blocks (best unpartitioned error <= NEAR_LOSSLESS), with refinement on:
//    mode 1's best-ranked partition gets the full fit too, if its ranking cost is below
//    a quarter of that error (kernel version 3: estimates cannot see the exact fits that
//    refinement finds).
// 5. Further passes (kernel version 6, `best`), each a dispatch of its own: full fits of
//    partitions by number, a slice of them per pass, against the block the passes before
//    left in `out` and `errs`.
// Kernel version 7: a subset's principal axis is sought from the axis of its widest channel
// where its bounding box's diagonal lies across it (two colours whose channels move against
// each other: the power steps from the diagonal found nothing, or only rounding noise, which
// NVIDIA's arithmetic lacks).
// The least full error wins, ties to the earlier candidate. Opaque blocks decode with alpha
// exactly 255: modes 6 and 7 keep both p-bits 1 there, the others reach 255 by construction;
// candidates flagged by the host are skipped on blocks of alpha 255 (mode 7 where mode 3 is
// searched: same index bits, more colour bits; kernel version 4: rotation 0 of modes 4 and 5
// where rotations 1-3 are) or on grey blocks, R = G = B (rotations 2 and 3 of modes 4 and 5,
// which permute rotation 1's channels).
//
// Determinism: each block's arithmetic runs on one thread in a fixed order; ranks and
// finalists are kept as (value, order) with ties to the earlier entry, and a later full fit
// replaces the block only when strictly better. No atomics, no shared state between threads.

struct Params {
    blocks: u32,     // blocks in this dispatch, all levels
    levels: u32,     // entries of `levels`
    candidates: u32, // entries of `cands`
    early: u32,      // the first `early` candidates (modes 6, 5, 4) bound the others
    iters: u32,      // least-squares refits per subset in an estimate
    piters: u32,     // least-squares refits per subset in a full fit
    refine: u32,     // rounds of +-1 steps on each quantised endpoint channel (full fit)
    finalists: u32,  // candidates with the least estimates that get the full fit
    k1: u32,         // ranked partitions each block keeps: mode 1, ...
    k2: u32,         // ... modes 3 and 7 (two-subset), ...
    k0: u32,         // ... mode 0 (three-subset among the first 16), ...
    k3: u32,         // ... mode 2 (three-subset among the first n3)
    slack: f32,      // partitioned estimates stop above slack x the best unpartitioned one
    n3: u32,         // three-subset partitions ranked (16 or 64)
    estimate: u32,   // bit 0: estimates search the palette exactly; bit 1: every p-bit
                     // combination; bit 2: modes 6, 5, 4 get full fits, not estimates
    pass_first: u32, // a further pass (pass_count > 0): full fits of the candidates
    pass_count: u32, // [pass_first, pass_first + pass_count) from the block `out` holds
}

//!include block_levels
//!include bc_weights

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read> levels: array<Level>;
// Candidate c: mode in bits 0-3; bits 8-15 the rank (or, with bit 16, the partition number)
// of modes 0-3 and 7, or rotation | index mode << 2 of modes 4 and 5; bit 17: skipped on
// blocks of alpha 255, bit 18 on grey blocks (the host sets them where the search has the
// candidates that cover those: bc7_gpu.NOT_OPAQUE, NOT_GREY).
@group(0) @binding(3) var<storage, read> cands: array<u32>;
// [0, 64): two-subset partitions, [64, 128): three-subset (2 bits per texel),
// [128, 192): anchors (byte 0: two-subset subset 1, bytes 1, 2: three-subset subsets 1, 2)
@group(0) @binding(4) var<storage, read> tables: array<u32>;
@group(0) @binding(5) var<storage, read_write> out: array<vec4<u32>>;
@group(0) @binding(6) var<storage, read_write> errs: array<f32>;  // each block's squared error

const BIG: f32 = 3.0e38;
const NONE: u32 = 0xFFFFFFFFu;

// Blocks per workgroup, one thread each (tests run several: same bytes).
override TPB: u32 = 64u;
// false: alpha is ignored (texture/alpha.py), so opaque blocks may decode alpha 254 (mode 6
// and 7 p-bits chosen for RGB); true (the default): opaque blocks decode exactly 255.
override EXACT_ALPHA: bool = true;

const MAX_RANK: u32 = 16u;   // ranked partitions kept per list
const MAX_FINALS: u32 = 8u;  // finalists
// Blocks whose best unpartitioned error is at most this are near-lossless (a looser 16 fired
// on 39 % of the corpus's blocks, for the same ramp and ~0.002 dB elsewhere).
const NEAR_LOSSLESS: f32 = 4.0;

// Per thread (one block): its texels and ranked partition lists. The texels are floats, read
// as they are: an H100 ran 1.08x (`fast`) to 1.17x (`default`, `best`) faster with them than
// with RGBA8 words unpacked on each read (16 registers where these take 64, but the texels are
// read thousands of times a block), and 1.08x without the 64 registers of a centred copy.
var<private> tex: array<vec4<f32>, 16>;
var<private> bmean: vec4<f32>;  // the block's mean (set for the partition ranking)

fn texel(i: u32) -> vec4<f32> {
    return tex[i];
}

// Texel i less the block's mean (the partition ranking's moments).
fn centred(i: u32) -> vec4<f32> {
    return texel(i) - bmean;
}
struct Ranked {
    n: u32,
    id: array<u32, MAX_RANK>,
    cost: array<f32, MAX_RANK>,
}
var<private> list1: Ranked;  // two-subset partitions for mode 1, best first
var<private> list2: Ranked;  // two-subset, modes 3 and 7
var<private> list0: Ranked;  // three-subset among the first 16, mode 0
var<private> list3: Ranked;  // three-subset, mode 2
var<private> finals: Ranked;  // candidates (id) by estimate, for the full fit

// Keep (cost, id) among the `keep` least of l, in order; ties keep the earlier entry, so
// ids offered in increasing order rank by (cost, id).
fn rank_insert(l: ptr<private, Ranked>, keep: u32, id: u32, cost: f32) {
    var n = (*l).n;
    if n >= keep {
        if !(cost < (*l).cost[keep - 1u]) { return; }
        n = keep - 1u;
    }
    var i = n;
    while i > 0u && cost < (*l).cost[i - 1u] {
        (*l).cost[i] = (*l).cost[i - 1u];
        (*l).id[i] = (*l).id[i - 1u];
        i--;
    }
    (*l).cost[i] = cost;
    (*l).id[i] = id;
    (*l).n = n + 1u;
}

// Per thread: the candidate under evaluation. Subsets and indices are bit fields (2 and 4 bits
// per texel), texels are read from `tex` through the current rotation: no per-thread arrays
// in the inner loops.
var<private> rot: u32;                    // channel rotation of modes 4/5 (0: none)
var<private> pword: u32;                  // subset of each texel, 2 bits per texel
var<private> tidx: vec2<u32>;             // indices of the candidate under evaluation
var<private> bidx: vec2<u32>;             // indices of the best candidate of a subset fit
var<private> cidx: vec2<u32>;             // chosen colour (or all-channel) indices
var<private> aidx: vec2<u32>;             // chosen scalar-channel indices (modes 4/5)
var<private> q0: array<vec4<u32>, 3>;     // quantised endpoints per subset
var<private> q1: array<vec4<u32>, 3>;     // (modes 4/5: [0] colour, [1] scalar channel)
var<private> qp: array<vec2<u32>, 3>;     // p-bits per subset
var<private> opaque: bool;
var<private> bits: array<u32, 4>;
var<private> bitpos: u32;

fn px(i: u32) -> vec4<f32> {
    let v = texel(i);
    // Rotation r swaps alpha with channel r - 1 (the decoder swaps back); swizzles, not a
    // component indexed by a variable
    if rot == 1u { return v.wyzx; }
    if rot == 2u { return v.xwzy; }
    if rot == 3u { return v.xywz; }
    return v;
}

// The component of v in the lane that `lane` sets (exactly one).
fn pick(v: vec4<u32>, lane: vec4<bool>) -> u32 {
    let m = select(vec4<u32>(0u), v, lane);
    return m.x | m.y | m.z | m.w;
}

fn subset(i: u32) -> u32 {
    return (pword >> (2u * i)) & 3u;
}

fn get4(ix: vec2<u32>, i: u32) -> u32 {
    return (select(ix.x, ix.y, i >= 8u) >> (4u * (i & 7u))) & 15u;
}

fn set4(ix: vec2<u32>, i: u32, v: u32) -> vec2<u32> {
    let sh = 4u * (i & 7u);
    let m = ~(15u << sh);
    if i >= 8u { return vec2<u32>(ix.x, (ix.y & m) | (v << sh)); }
    return vec2<u32>((ix.x & m) | (v << sh), ix.y);
}

// --- quantisation ---------------------------------------------------------------------------

// Channel bits: colour `cb`, alpha `ab` (0: the mode has no alpha), +1 with a p-bit.
fn chan_bits(c: u32, cb: u32, ab: u32) -> u32 {
    return select(cb, ab, c == 3u);
}

// Per channel: the stored bits (colour `cb`, alpha `ab`).
fn bits4(cb: u32, ab: u32) -> vec4<u32> {
    return vec4<u32>(cb, cb, cb, ab);
}

// The 8-bit values of stored endpoint values q (channel bits cb/ab, plus p-bit p if has_p).
// Channel-wise vector code, not a loop over channels (lavapipe's loop cap: its callers run
// thousands of times per block).
fn dequantize(q: vec4<u32>, cb: u32, ab: u32, has_p: bool, p: u32) -> vec4<u32> {
    let b = bits4(cb, ab);
    let v = select(q, (q << vec4<u32>(1u)) | vec4<u32>(p), has_p);
    let n = max(b + vec4<u32>(select(0u, 1u, has_p)), vec4<u32>(4u));  // 4..8 where b > 0
    let wide = n >= vec4<u32>(8u);
    let m = min(n, vec4<u32>(8u));
    let e = select((v << (vec4<u32>(8u) - m)) | (v >> (vec4<u32>(2u) * m - vec4<u32>(8u))), v,
                   wide);
    return select(e, vec4<u32>(255u), b == vec4<u32>(0u));
}

// Quantise x (0..255) per channel to the nearest stored value for p-bit p (vector code, as
// dequantize).
fn quantize(x: vec4<f32>, cb: u32, ab: u32, has_p: bool, p: u32) -> vec4<u32> {
    let b = bits4(cb, ab);
    let n = b + vec4<u32>(select(0u, 1u, has_p));
    let v = clamp(x, vec4<f32>(0.0), vec4<f32>(255.0))
        * vec4<f32>((vec4<u32>(1u) << n) - vec4<u32>(1u)) / 255.0;
    let k = select(v, (v - f32(p)) * 0.5, has_p);
    let q = vec4<u32>(clamp(round(k), vec4<f32>(0.0),
                            vec4<f32>((vec4<u32>(1u) << b) - vec4<u32>(1u))));
    return select(q, vec4<u32>(0u), b == vec4<u32>(0u));
}

// --- index selection and error ----------------------------------------------------------------

// Decoded palette entry of weight w (of 64) between endpoints e0, e1, in floats, from
// base = e0 + 1/2 and step = (e1 - e0) / 64: the format's (e0 (64 - w) + e1 w + 32) >> 6
// exactly (base + step w is that numerator, an integer below 2^15, over 64: exact in f32,
// fused or not), without the four integer-to-float conversions per entry of the integer form
// (NVIDIA runs conversions at an eighth of its float rate, integer products at half) and with
// one product per channel.
fn decode_ch(base: vec4<f32>, step: vec4<f32>, w: f32) -> vec4<f32> {
    return floor(base + step * w);
}

// Squared error (channels in `cm`) of the texels of subset `s` against the palette of decoded
// endpoints e0, e1 with `ib`-bit indices; the chosen indices go to tidx. `exact`: each texel
// takes the nearest of the projection's entry and its neighbours, else the projection's. The
// sum stops once it reaches `limit` (the caller's best: such a palette is not kept).
fn eval_subset(s: u32, cm: vec4<f32>, e0: vec4<u32>, e1: vec4<u32>, ib: u32, exact: bool,
               limit: f32) -> f32 {
    let top = f32((1u << ib) - 1u);
    let f0 = vec4<f32>(e0);
    let diff = vec4<f32>(e1) - f0;
    let base = f0 + 0.5;
    let step = diff * 0.015625;
    let d = diff * cm;
    let dd = dot(d, d);
    // index scale along d: one division per palette, not one per texel (0 where the palette
    // is one colour: every texel takes index 0)
    let scale = select(0.0, top / dd, dd > 0.0);
    var err = 0.0;
    for (var i = 0u; i < 16u; i++) {
        if subset(i) == s {
            let p = px(i);
            // an index, as a float (d is 0 outside cm)
            let guess = clamp(round(dot(p - f0, d) * scale), 0.0, top);
            // The palette is nearly uniform: the nearest entry is the projection's or a neighbour.
            // the projection's entry, then (exact) its neighbours, lowest index first on ties;
            // written out, not a loop: lavapipe ends every loop of an invocation once their
            // iterations together pass 65535 (docs/textures.md)
            let dm = (decode_ch(base, step, bc_weight_f(ib, guess)) - p) * cm;
            var best = dot(dm, dm);
            var bi = guess;
            if exact {
                if guess > 0.0 {
                    let dl = (decode_ch(base, step, bc_weight_f(ib, guess - 1.0)) - p) * cm;
                    let el = dot(dl, dl);
                    if el <= best { best = el; bi = guess - 1.0; }
                }
                if guess < top {
                    let du = (decode_ch(base, step, bc_weight_f(ib, guess + 1.0)) - p) * cm;
                    let eu = dot(du, du);
                    if eu < best { best = eu; bi = guess + 1.0; }
                }
            }
            tidx = set4(tidx, i, u32(bi));
            err += best;
            if err >= limit { break; }
        }
    }
    return err;
}

// --- fitting one subset -----------------------------------------------------------------------

// The covariance row (rows c0..c3) of the channel with the largest variance, the first on ties.
fn widest_row(c0: vec4<f32>, c1: vec4<f32>, c2: vec4<f32>, c3: vec4<f32>) -> vec4<f32> {
    var row = c0;
    var most = c0.x;
    if c1.y > most { row = c1; most = c1.y; }
    if c2.z > most { row = c2; most = c2.z; }
    if c3.w > most { row = c3; }
    return row;
}

// Principal-axis endpoints of subset s over the channels in cm (power iteration on the
// covariance); returns e0 and writes e1.
fn axis_endpoints(s: u32, cm: vec4<f32>, e1: ptr<function, vec4<f32>>) -> vec4<f32> {
    var n = 0.0;
    var mean = vec4<f32>(0.0);
    var lo = vec4<f32>(255.0);
    var hi = vec4<f32>(0.0);
    for (var i = 0u; i < 16u; i++) {
        if subset(i) == s {
            let p = px(i);
            n += 1.0;
            mean += p;
            lo = min(lo, p);
            hi = max(hi, p);
        }
    }
    mean = mean / max(n, 1.0);
    var c0 = vec4<f32>(0.0);  // covariance rows
    var c1 = vec4<f32>(0.0);
    var c2 = vec4<f32>(0.0);
    var c3 = vec4<f32>(0.0);
    for (var i = 0u; i < 16u; i++) {
        if subset(i) == s {
            let v = (px(i) - mean) * cm;
            c0 += v * v.x;
            c1 += v * v.y;
            c2 += v * v.z;
            c3 += v * v.w;
        }
    }
    var axis = (hi - lo) * cm;
    let trace = c0.x + c1.y + c2.z + c3.w;
    for (var k = 0u; k < 4u; k++) {
        var m = vec4<f32>(dot(c0, axis), dot(c1, axis), dot(c2, axis), dot(c3, axis));
        // The box's diagonal lies across the principal axis where one channel falls as
        // another rises (red against green): steps from it grow nothing, or only rounding
        // noise, which one driver's arithmetic has and another's not (the fit stayed at the
        // mean). There, start from the axis of the channel that varies most (its covariance
        // row: one step from it).
        if k == 0u && trace > 0.0 && dot(m, m) <= 1e-6 * trace * trace * dot(axis, axis) {
            axis = widest_row(c0, c1, c2, c3);
            m = vec4<f32>(dot(c0, axis), dot(c1, axis), dot(c2, axis), dot(c3, axis));
        }
        let len = length(m);
        if len > 1e-12 { axis = m * (1.0 / len); }
    }
    let len = length(axis);
    if len <= 1e-12 {
        *e1 = mean;
        return mean;
    }
    axis = axis * (1.0 / len);
    var tmin = BIG;
    var tmax = -BIG;
    for (var i = 0u; i < 16u; i++) {
        if subset(i) == s {
            let t = dot((px(i) - mean) * cm, axis);
            tmin = min(tmin, t);
            tmax = max(tmax, t);
        }
    }
    *e1 = clamp(mean + axis * tmax, vec4<f32>(0.0), vec4<f32>(255.0));
    return clamp(mean + axis * tmin, vec4<f32>(0.0), vec4<f32>(255.0));
}

// Least-squares endpoints of subset s for the fixed indices bidx; returns e0 and writes e1.
fn refit(s: u32, ib: u32, e1: ptr<function, vec4<f32>>) -> vec4<f32> {
    var saa = 0.0;
    var sab = 0.0;
    var sbb = 0.0;
    var xa = vec4<f32>(0.0);
    var xb = vec4<f32>(0.0);
    var sx = vec4<f32>(0.0);
    var n = 0.0;
    for (var i = 0u; i < 16u; i++) {
        if subset(i) == s {
            let p = px(i);
            let b = bc_weight_f(ib, f32(get4(bidx, i))) / 64.0;
            let a = 1.0 - b;
            saa += a * a;
            sab += a * b;
            sbb += b * b;
            xa += p * a;
            xb += p * b;
            sx += p;
            n += 1.0;
        }
    }
    let det = saa * sbb - sab * sab;
    if abs(det) < 1e-6 {
        let m = sx / max(n, 1.0);
        *e1 = m;
        return m;
    }
    *e1 = clamp((xb * saa - xa * sab) / det, vec4<f32>(0.0), vec4<f32>(255.0));
    return clamp((xa * sbb - xb * sab) / det, vec4<f32>(0.0), vec4<f32>(255.0));
}

// Squared error, over the channels in cm, of endpoint x stored with p-bit p.
fn pbit_error(x: vec4<f32>, cm: vec4<f32>, cb: u32, ab: u32, p: u32) -> f32 {
    let d = (vec4<f32>(dequantize(quantize(x, cb, ab, true, p), cb, ab, true, p)) - x) * cm;
    return dot(d, d);
}

// Fit of subset s (channels cm, colour/alpha bits cb/ab, p-bits pbt: 0 none, 1 shared,
// 2 unique, ib-bit indices), stopping once its error reaches `bound`.
// `full` (a finalist): `piters` least-squares refits, each quantised with every allowed p-bit
// combination, indices against the exact decoded palette, then `refine` rounds of +-1 steps;
// the result goes to q0/q1/qp[slot] and to the indices (aidx when `scalar`, else cidx).
// Else (the estimate of every candidate): `iters` refits, each quantised once with the p-bits
// nearest the float endpoints, indices from the projection; only the error is kept.
fn fit_subset(s: u32, slot: u32, cm: vec4<f32>, cb: u32, ab: u32, pbt: u32, ib: u32,
              scalar: bool, full: bool) -> f32 {
    var f1: vec4<f32>;
    var f0 = axis_endpoints(s, cm, &f1);
    var best = BIG;
    var bq0 = vec4<u32>(0u);
    var bq1 = vec4<u32>(0u);
    var bp = vec2<u32>(0u);
    let has_p = pbt != 0u;
    let all_combos = select(select(4u, 2u, pbt == 1u), 1u, pbt == 0u);
    let combos = select(1u, all_combos, full || (params.estimate & 2u) != 0u);
    // Opaque blocks: modes with alpha and p-bits (6, 7) need both p-bits 1 to decode 255.
    let force_p = opaque && ab > 0u && has_p;
    let steps = select(0u, 16u * params.refine, full);
    // Candidates: per iteration every p-bit combination of the float fit, then the refinement
    // steps (endpoint e, channel c, direction) around the best so far.
    let iters = select(params.iters, params.piters, full);
    let total = (iters + 1u) * combos + steps;
    var step_improved = false;
    var done = false;
    let fits = (iters + 1u) * combos;
    for (var k = 0u; k < total; k++) {
        var c0 = vec4<u32>(0u);
        var c1 = vec4<u32>(0u);
        var p = vec2<u32>(0u);
        var live = !done && best > 0.0;
        if k < fits {
            let pc = k % combos;
            if pc == 0u && k > 0u && live { f0 = refit(s, ib, &f1); }
            if combos > 1u {
                p = vec2<u32>(pc & 1u, select(pc >> 1u, pc & 1u, pbt == 1u));
            } else if has_p {
                // the p-bit(s) whose quantised endpoints lie nearest the float ones
                let a0 = pbit_error(f0, cm, cb, ab, 0u) - pbit_error(f0, cm, cb, ab, 1u);
                let a1 = pbit_error(f1, cm, cb, ab, 0u) - pbit_error(f1, cm, cb, ab, 1u);
                if pbt == 1u {
                    let one = select(0u, 1u, a0 + a1 > 0.0);
                    p = vec2<u32>(one, one);
                } else {
                    p = vec2<u32>(select(0u, 1u, a0 > 0.0), select(0u, 1u, a1 > 0.0));
                }
            }
            if force_p {
                live = live && pc == 0u;
                p = vec2<u32>(1u, 1u);
            }
            c0 = quantize(f0, cb, ab, has_p, p.x);
            c1 = quantize(f1, cb, ab, has_p, p.y);
        } else {
            let j = (k - fits) % 16u;
            if j == 0u {
                // a round without improvement ends the refinement
                if k > fits && !step_improved { done = true; live = false; }
                step_improved = false;
            }
            let ch = (j >> 1u) & 3u;
            c0 = bq0;
            c1 = bq1;
            p = bp;
            let lim = (1u << chan_bits(ch, cb, ab)) - 1u;
            // channel ch as a lane mask: selects, not components indexed by a variable
            let lane = vec4<u32>(0u, 1u, 2u, 3u) == vec4<u32>(ch);
            let upper = j >= 8u;
            var v = pick(select(c0, c1, upper), lane);
            let down = (j & 1u) == 0u;
            live = live && any(lane & (cm != vec4<f32>(0.0))) && select((v < lim), (v > 0u), down);
            v = select(v + 1u, v - 1u, down);
            c0 = select(c0, vec4<u32>(v), lane & vec4<bool>(!upper));
            c1 = select(c1, vec4<u32>(v), lane & vec4<bool>(upper));
        }
        if live {
            let ev0 = dequantize(c0, cb, ab, has_p, p.x);
            let ev1 = dequantize(c1, cb, ab, has_p, p.y);
            let err = eval_subset(s, cm, ev0, ev1, ib, full || (params.estimate & 1u) != 0u,
                                   best);
            if err < best {
                best = err;
                bidx = tidx;
                bq0 = c0;
                bq1 = c1;
                bp = p;
                step_improved = true;
            }
        }
    }
    if full {
        q0[slot] = bq0;
        q1[slot] = bq1;
        qp[slot] = bp;
        for (var i = 0u; i < 16u; i++) {
            if subset(i) == s {
                let v = get4(bidx, i);
                if scalar { aidx = set4(aidx, i, v); } else { cidx = set4(cidx, i, v); }
            }
        }
    }
    return best;
}

// --- partition ranking ------------------------------------------------------------------------

fn partition_word(ns: u32, part: u32) -> u32 {
    if ns == 2u { return tables[part]; }
    if ns == 3u { return tables[64u + part]; }
    return 0u;
}

// Moments of a set of texels (centred on the block's mean): count, sum, and the rows of the
// sum of outer products.
struct Moments {
    n: f32,
    sum: vec4<f32>,
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
    r3: vec4<f32>,
}

fn add_texel(m: ptr<function, Moments>, v: vec4<f32>) {
    (*m).n += 1.0;
    (*m).sum += v;
    (*m).r0 += v * v.x;
    (*m).r1 += v * v.y;
    (*m).r2 += v * v.z;
    (*m).r3 += v * v.w;
}

// The variance of a set of texels left off its principal axis (power iteration); the
// axis goes to `axis`.
fn off_axis(m: Moments, axis: ptr<function, vec4<f32>>) -> f32 {
    if m.n < 1.0 { return 0.0; }
    let mean = m.sum * (1.0 / m.n);
    let c0 = m.r0 - m.sum * mean.x;  // covariance rows (times n)
    let c1 = m.r1 - m.sum * mean.y;
    let c2 = m.r2 - m.sum * mean.z;
    let c3 = m.r3 - m.sum * mean.w;
    let total = c0.x + c1.y + c2.z + c3.w;
    // Four steps, normalised once after the second (the rows' entries stay below 2^22, so two
    // steps stay below 2^45 and their squared lengths inside f32), the eigenvalue from the
    // last step's growth: two square roots, not four plus four reciprocals.
    var a = vec4<f32>(0.577, 0.577, 0.577, 0.1);
    var prev = a;
    for (var k = 0u; k < 4u; k++) {
        if k == 2u {
            let l2 = dot(a, a);
            if l2 > 0.0 { a = a * inverseSqrt(l2); }
        }
        prev = a;
        a = vec4<f32>(dot(c0, a), dot(c1, a), dot(c2, a), dot(c3, a));
    }
    let grown = dot(a, a);
    let before = dot(prev, prev);
    let lambda = select(0.0, sqrt(grown / before), before > 0.0);
    // (no growth: the start stands, as an axis of no variance)
    *axis = select(vec4<f32>(0.577, 0.577, 0.577, 0.1), a * inverseSqrt(grown), grown > 0.0);
    return max(total - lambda, 0.0);
}

var<private> whole: Moments;  // of all 16 texels (centred on the block's mean)

// The estimated error of a partition (RGBA): per subset, the variance left off its principal
// axis plus the error of rounding each texel's place on the axis to a ramp of 4 (returned in
// x) or 8 (in y) entries between the subset's extremes. One pass over the texels of subsets 1
// and 2 gives the moments (subset 0 is the rest of the block), two more the extremes and the
// rounding.
fn partition_cost(ns: u32, part: u32) -> vec2<f32> {
    pword = partition_word(ns, part);
    var m1 = Moments(0.0, vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0),
                     vec4<f32>(0.0));
    var m2 = m1;
    for (var i = 0u; i < 16u; i++) {
        let s = subset(i);
        if s == 1u { add_texel(&m1, centred(i)); }
        if s == 2u { add_texel(&m2, centred(i)); }
    }
    let m0 = Moments(whole.n - m1.n - m2.n, whole.sum - m1.sum - m2.sum, whole.r0 - m1.r0 - m2.r0,
                     whole.r1 - m1.r1 - m2.r1, whole.r2 - m1.r2 - m2.r2, whole.r3 - m1.r3 - m2.r3);
    var a0 = vec4<f32>(0.0);
    var a1 = vec4<f32>(0.0);
    var a2 = vec4<f32>(0.0);
    var off = off_axis(m0, &a0) + off_axis(m1, &a1);
    if ns == 3u { off += off_axis(m2, &a2); }
    // Each texel's place on its subset's axis; the extremes and the rounding only use
    // differences of places, so the texels need not be centred on their subset's mean.
    var lo = vec3<f32>(BIG);
    var hi = vec3<f32>(-BIG);
    for (var i = 0u; i < 16u; i++) {
        let s = subset(i);
        let a = select(select(a0, a1, s == 1u), a2, s == 2u);
        let t = dot(texel(i), a);
        // (lane masks, not components indexed by a variable)
        let lane = vec3<u32>(0u, 1u, 2u) == vec3<u32>(s);
        lo = select(lo, min(lo, vec3<f32>(t)), lane);
        hi = select(hi, max(hi, vec3<f32>(t)), lane);
    }
    // Rounding to a ramp of 4 or 8 entries between the extremes: each place in steps of the
    // ramp, its distance to the nearest entry squared, summed per subset, in place units at
    // the end (three divisions per partition, none per texel).
    let span = max(hi - lo, vec3<f32>(1e-6));
    let k4 = 3.0 / span;
    let k8 = 7.0 / span;
    let w4 = span * span * (1.0 / 9.0);
    let w8 = span * span * (1.0 / 49.0);
    var q = vec2<f32>(0.0);
    for (var i = 0u; i < 16u; i++) {
        let s = subset(i);
        let one = s == 1u;
        let two = s == 2u;
        // (scalars selected, not components indexed by a variable)
        let a = select(select(a0, a1, one), a2, two);
        // (the place again, not kept from the pass above: an H100 ran 1.02x faster without
        // that per-thread array)
        let u = dot(texel(i), a) - select(select(lo.x, lo.y, one), lo.z, two);
        let f4 = u * select(select(k4.x, k4.y, one), k4.z, two);
        let f8 = u * select(select(k8.x, k8.y, one), k8.z, two);
        let d4 = f4 - round(f4);
        let d8 = f8 - round(f8);
        q += vec2<f32>(d4 * d4, d8 * d8) * vec2<f32>(select(select(w4.x, w4.y, one), w4.z, two),
                                                     select(select(w8.x, w8.y, one), w8.z, two));
    }
    return vec2<f32>(off) + q;
}

// --- packing ----------------------------------------------------------------------------------

fn put(v: u32, n: u32) {
    if n == 0u { return; }
    let w = bitpos >> 5u;
    let o = bitpos & 31u;
    let m = select((1u << n) - 1u, 0xFFFFFFFFu, n == 32u);
    bits[w] |= (v & m) << o;
    if o + n > 32u { bits[w + 1u] |= (v & m) >> (32u - o); }
    bitpos += n;
}

fn anchor(ns: u32, part: u32, s: u32) -> u32 {
    if s == 0u { return 0u; }
    let a = tables[128u + part];
    if ns == 2u { return a & 0xFFu; }
    return (a >> (8u * s)) & 0xFFu;
}

// Swap a subset's endpoints where its anchor index has the top bit set (the format stores
// the anchor index with one bit less), inverting its indices.
fn orient(ns: u32, part: u32, slot_base: u32, ib: u32, scalar: bool) {
    let top = (1u << ib) - 1u;
    for (var s = 0u; s < ns; s++) {
        let a = anchor(ns, part, s);
        let cur = get4(select(cidx, aidx, scalar), a);
        if cur > (top >> 1u) {
            let slot = slot_base + s;
            let t = q0[slot];
            q0[slot] = q1[slot];
            q1[slot] = t;
            qp[slot] = qp[slot].yx;
            for (var i = 0u; i < 16u; i++) {
                if subset(i) == s {
                    if scalar {
                        aidx = set4(aidx, i, top - get4(aidx, i));
                    } else {
                        cidx = set4(cidx, i, top - get4(cidx, i));
                    }
                }
            }
        }
    }
}

fn put_indices(ns: u32, part: u32, ib: u32, scalar: bool) {
    let ix = select(cidx, aidx, scalar);
    for (var i = 0u; i < 16u; i++) {
        var n = ib;
        for (var s = 0u; s < ns; s++) {
            if anchor(ns, part, s) == i { n = ib - 1u; }
        }
        put(get4(ix, i), n);
    }
}

fn begin_block(mode: u32) {
    bits = array<u32, 4>(0u, 0u, 0u, 0u);
    bitpos = 0u;
    put(1u << mode, mode + 1u);
}

fn packed() -> vec4<u32> {
    return vec4<u32>(bits[0], bits[1], bits[2], bits[3]);
}

// Modes 0-3, 6, 7: ns subsets, all channels share the indices.
fn pack_shared(mode: u32, ns: u32, part: u32, cb: u32, ab: u32, pbt: u32, ib: u32,
               pb: u32) -> vec4<u32> {
    orient(ns, part, 0u, ib, false);
    begin_block(mode);
    put(part, pb);
    let nch = select(3u, 4u, ab > 0u);
    for (var c = 0u; c < nch; c++) {
        for (var s = 0u; s < ns; s++) {
            put(q0[s][c], chan_bits(c, cb, ab));
            put(q1[s][c], chan_bits(c, cb, ab));
        }
    }
    for (var s = 0u; s < ns; s++) {
        if pbt == 2u { put(qp[s].x, 1u); put(qp[s].y, 1u); }
        if pbt == 1u { put(qp[s].x, 1u); }
    }
    put_indices(ns, part, ib, false);
    return packed();
}

// Modes 4/5: colour endpoints in slot 0, scalar in slot 1.
fn pack_separate(mode: u32, imode: u32, cb: u32, ab: u32, cib: u32, aib: u32) -> vec4<u32> {
    pword = 0u;
    for (var g = 0u; g < 2u; g++) { orient(1u, 0u, g, select(cib, aib, g == 1u), g == 1u); }
    begin_block(mode);
    put(rot, 2u);
    if mode == 4u { put(imode, 1u); }
    for (var c = 0u; c < 3u; c++) {
        put(q0[0][c], cb);
        put(q1[0][c], cb);
    }
    put(q0[1][3], ab);
    put(q1[1][3], ab);
    // The 2-bit index stream comes first: colour's unless mode 4 swaps them.
    for (var g = 0u; g < 2u; g++) {
        let scalar = (g == 1u) != (imode == 1u);
        put_indices(1u, 0u, select(cib, aib, scalar), scalar);
    }
    return packed();
}

// --- candidates -------------------------------------------------------------------------------

var<private> cand_block: vec4<u32>;  // the block of the last candidate that beat its bound

fn alpha_fixed_error() -> f32 {
    var e = 0.0;
    for (var i = 0u; i < 16u; i++) { let d = 255.0 - texel(i).w; e += d * d; }
    return e;
}

// A mode with shared indices on one partition: its error if below `bound`, else at least
// `bound`. `full`: the full fit, its block in cand_block; else the estimate.
fn try_shared(mode: u32, part: u32, bound: f32, full: bool) -> f32 {
    var ns = 1u; var cb = 7u; var ab = 7u; var pbt = 2u; var ib = 4u; var pb = 0u;
    switch mode {
        case 0u: { ns = 3u; cb = 4u; ab = 0u; pbt = 2u; ib = 3u; pb = 4u; }
        case 1u: { ns = 2u; cb = 6u; ab = 0u; pbt = 1u; ib = 3u; pb = 6u; }
        case 2u: { ns = 3u; cb = 5u; ab = 0u; pbt = 0u; ib = 2u; pb = 6u; }
        case 3u: { ns = 2u; cb = 7u; ab = 0u; pbt = 2u; ib = 2u; pb = 6u; }
        case 7u: { ns = 2u; cb = 5u; ab = 5u; pbt = 2u; ib = 2u; pb = 6u; }
        default: {}
    }
    let cm = select(vec4<f32>(1.0, 1.0, 1.0, 0.0), vec4<f32>(1.0), ab > 0u);
    var err = select(alpha_fixed_error(), 0.0, ab > 0u);
    if err >= bound { return err; }
    rot = 0u;
    pword = partition_word(ns, part);
    for (var s = 0u; s < ns; s++) {
        if err < bound { err += fit_subset(s, s, cm, cb, ab, pbt, ib, false, full); }
    }
    if full && err < bound { cand_block = pack_shared(mode, ns, part, cb, ab, pbt, ib, pb); }
    return err;
}

// Mode 4 or 5 with one rotation and index mode; as try_shared.
fn try_separate(mode: u32, r: u32, im: u32, bound: f32, full: bool) -> f32 {
    let cb = select(7u, 5u, mode == 4u);
    let ab = select(8u, 6u, mode == 4u);
    rot = r;
    pword = 0u;
    let cib = select(2u, 3u, im == 1u);
    let aib = select(select(2u, 3u, mode == 4u), 2u, im == 1u);
    var err = 0.0;
    for (var g = 0u; g < 2u; g++) {
        let scalar = g == 1u;
        let cm = select(vec4<f32>(1.0, 1.0, 1.0, 0.0), vec4<f32>(0.0, 0.0, 0.0, 1.0), scalar);
        if err < bound {
            err += fit_subset(0u, g, cm, select(cb, 0u, scalar), select(0u, ab, scalar), 0u,
                              select(cib, aib, scalar), scalar, full);
        }
    }
    if full && err < bound { cand_block = pack_separate(mode, im, cb, ab, cib, aib); }
    rot = 0u;
    return err;
}

// Whether candidate word `word` is left out of a block of alpha 255 (`all255`) or grey one.
fn skipped(word: u32, all255: bool, grey: bool) -> bool {
    return (all255 && (word & 0x20000u) != 0u) || (grey && (word & 0x40000u) != 0u);
}

// Candidate c's error (estimate, or with `full` the fit whose block goes to cand_block) if
// below `bound`, else at least `bound`.
fn try_candidate(c: u32, bound: f32, full: bool) -> f32 {
    let word = cands[c];
    let mode = word & 15u;
    let arg = (word >> 8u) & 0xFFu;
    if mode == 4u || mode == 5u { return try_separate(mode, arg & 3u, arg >> 2u, bound, full); }
    var part = 0u;
    if mode != 6u {
        part = arg;
        if (word & 0x10000u) == 0u {
            if arg >= MAX_RANK { return BIG; }
            if mode == 0u { part = list0.id[arg]; }
            else if mode == 2u { part = list3.id[arg]; }
            else if mode == 1u { part = list1.id[arg]; }
            else { part = list2.id[arg]; }
        }
    }
    return try_shared(mode, part, bound, full);
}

@compute @workgroup_size(TPB, 1, 1)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) t: u32) {
    let g = (wid.x + nwg.x * (wid.y + nwg.y * wid.z)) * TPB + t;
    if g >= params.blocks { return; }
    let lv = levels[block_level(g, params.levels)];
    let b = g - lv.first;
    var all255 = true;
    var grey = true;  // R = G = B in every texel
    for (var i = 0u; i < 16u; i++) {
        let x = min((b % lv.bw) * 4u + (i & 3u), lv.width - 1u);
        let y = min((b / lv.bw) * 4u + (i >> 2u), lv.height - 1u);
        let w = src[lv.texels + y * lv.width + x];
        tex[i] = vec4<f32>(vec4<u32>(w, w >> 8u, w >> 16u, w >> 24u) & vec4<u32>(0xFFu));
        all255 = all255 && (w >> 24u) == 255u;
        grey = grey && ((w ^ (w >> 8u)) & 0xFFFFu) == 0u;
    }
    opaque = EXACT_ALPHA && all255;
    // 1. The candidates without partitions (modes 6, 5, 4): full fits (estimate bit 2) or
    // estimates; the best full one is the block so far, ties to the earlier candidate.
    let early_full = (params.estimate & 4u) != 0u;
    var best = BIG;
    var block = vec4<u32>(0u);
    finals.n = 0u;
    var bound = BIG;
    // A further pass (`best`: partitions by number) skips the search: its candidates are the
    // finalists, fitted against the block the passes before left (its own invocation, so that
    // the whole search stays under lavapipe's loop cap per invocation).
    let further = params.pass_count > 0u;
    if further {
        best = errs[g];
        block = out[g];
        for (var c = params.pass_first; c < params.pass_first + params.pass_count; c++) {
            if !skipped(cands[c], all255, grey) {
                finals.id[finals.n] = c;
                finals.n += 1u;
            }
        }
    }
    for (var c = 0u; c < select(params.early, 0u, further) && best > 0.0; c++) {
        if skipped(cands[c], all255, grey) { continue; }
        // (full fits stop once they reach the best so far: they could not replace it)
        let e = try_candidate(c, select(BIG, best, early_full), early_full);
        if early_full {
            if e < best { best = e; block = cand_block; }
        } else {
            rank_insert(&finals, params.finalists, c, e);
        }
        bound = min(bound, e);
    }
    // 2. Rank the partitions by their estimated errors (per index precision).
    if bound > 0.0 && !further {
        // (the block's mean and moments only now: fewer registers live through the fits above)
        var mean = vec4<f32>(0.0);
        for (var i = 0u; i < 16u; i++) { mean += texel(i); }
        bmean = mean / 16.0;
        var m = Moments(0.0, vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0),
                        vec4<f32>(0.0));
        for (var i = 0u; i < 16u; i++) {
            add_texel(&m, centred(i));
        }
        whole = m;
        list1.n = 0u; list2.n = 0u; list0.n = 0u; list3.n = 0u;
        if params.k1 + params.k2 > 0u {
            for (var p = 0u; p < 64u; p++) {
                let c = partition_cost(2u, p);
                if params.k2 > 0u { rank_insert(&list2, params.k2, p, c.x); }
                if params.k1 > 0u { rank_insert(&list1, params.k1, p, c.y); }
            }
        }
        if params.k0 + params.k3 > 0u {
            for (var p = 0u; p < params.n3; p++) {
                let c = partition_cost(3u, p);
                if params.k3 > 0u { rank_insert(&list3, params.k3, p, c.x); }
                if params.k0 > 0u && p < 16u { rank_insert(&list0, params.k0, p, c.y); }
            }
        }
        // 3. Estimates of the partitioned candidates, stopping above slack x the best
        // unpartitioned error; the least `finalists` estimates get the full fit.
        let limit = bound * params.slack;
        for (var c = params.early; c < params.candidates; c++) {
            if !skipped(cands[c], all255, grey) {
                let e = try_candidate(c, limit, false);
                if e < limit { rank_insert(&finals, params.finalists, c, e); }
            }
        }
    }
    // 4. Full fits of the finalists, in order of their estimates (ties to the earlier
    // candidate); one must be strictly better to replace the block so far.
    // 5. Near-lossless blocks, after the finalists: mode 1's best-ranked partition also gets
    // the full fit when its ranking cost is under a quarter of the bound, whatever its
    // estimate. There an exact fit needs
    // the refinement steps, which estimates lack (the 16-bit ramp: estimates 29-42 for fits of
    // error 0, above slack x bound = 1.5); so only with refinement. Mode 1's rank 0 is the
    // first candidate after modes 6, 5, 4 (ORDER).
    var rescue = NONE;
    if bound <= NEAR_LOSSLESS && params.refine > 0u && list1.n > 0u && list1.cost[0] < bound * 0.25
       && cands[params.early] == 1u {
        rescue = params.early;
    }
    for (var r = 0u; r < finals.n && best > 0.0; r++) {
        let c = finals.id[r];
        if c == rescue { rescue = NONE; }  // fitted already
        let e = try_candidate(c, best, true);
        if e < best {
            best = e;
            block = cand_block;
        }
    }
    if rescue != NONE && best > 0.0 {
        let e = try_candidate(rescue, best, true);
        if e < best {
            best = e;
            block = cand_block;
        }
    }
    out[g] = block;
    errs[g] = best;
}
