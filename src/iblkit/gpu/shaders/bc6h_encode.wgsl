// BC6H UF16 encoder: one invocation per 4x4 block of one layer of one mip.
//
// Texels are read with textureLoad at exactly the block's own 16 texels, clamped to the level
// (edge replication). Fitting happens in "half space" (the half-float bit pattern as a number,
// which BC6H interpolates linearly), with per-texel, per-channel weights w = (d ln(1+x)/dh)^2,
// so the weighted squared error is the first-order RMSLE of ln(1 + x). See docs/bc6h.md.
//
// Search: the 32 partitions are ranked by the residual of a line fit per subset (from
// per-texel moments, no index search); job 0 fits one region (modes 11-14), job k > 0 the
// k-th best partition (modes 1-10), skipped once the one-region error is below EXIT_ERR. Per
// job the fit is quantised for every mode and the MODES_KEPT modes whose endpoint rounding
// costs least are fully evaluated: indices chosen against the exact decoded palette, the
// exact weighted error decides. The anchor orientation is fixed per job before quantisation
// and never fed back into the fit, so the fit's axis keeps its sign.
//
// Wide blocks (values spanning more than WIDE_SPAN in half space, e.g. a sun edge) break the
// first-order weights: they get floored weights, the exact log + tonemap error of the decoded
// palette, at least params.wide_parts partitions and a +-1 endpoint-code search. At 32 (the
// default and best settings) a wide block tries every partition in number order, without the
// ranking or its stop: ranked by first-order residuals, which floored weights make unreliable
// there, the partitions kept flipped with one half-float ULP of input (or another driver's
// rounding) and with them the result, up to 1.9x the error.

// The search knobs are uniforms, not override constants: with constant trip counts lavapipe's
// compiler unrolled the job and mode-slot loops (every fit, quantisation and index search
// copied per job and slot), which took seconds of LLVM time per variant on a CPU, and one
// pipeline now serves every quality.
override TONEMAP_WEIGHT: f32 = 1.0; // share of the tonemapped-8-bit error in the metric
// A block is "wide" when its half-space values span more than WIDE_SPAN (6 octaves, a factor
// 64): there first-order weights misjudge far moves, so its fit weights are floored at
// WIDE_FLOOR (relative to its largest) and its candidates compared by the exact error.
const WIDE_SPAN: f32 = 6144.0;
const WIDE_FLOOR: f32 = 0.1;

struct Params {
    bw: u32, bh: u32, out_base: u32, layer_base: u32,
    mip: u32,          // level of src read (src is bound with its whole mip chain)
    one_modes: u32,    // bit k: mode 11 + k
    two_modes: u32,    // bit k: mode 1 + k
    parts_kept: u32,   // partitions given the full two-region mode search
    fit_iters: u32,    // LS iterations for the candidates
    modes_kept: u32,   // modes fully evaluated per job (cheapest to quantise first)
    refine: u32,       // rounds of refitting a job's winner to its own indices
    exit_err: f32,     // no two-region search below this one-region error
    wide_parts: u32,   // parts_kept is at least this for a wide block
    wide_perturb: u32, // passes of +-1 endpoint-code search on a wide block's best
}

//!include bc_weights

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var src: texture_2d_array<f32>;
// (mode-1) * 82 + stream bit -> endpoint * 48 + channel * 16 + value bit (0xFFFF: mode bits)
@group(0) @binding(2) var<storage, read> layout_table: array<u32>;
@group(0) @binding(3) var<storage, read_write> out: array<vec4<u32>>;

const PART_MASK = array<u32, 32>(
    0xCCCCu, 0x8888u, 0xEEEEu, 0xECC8u, 0xC880u, 0xFEECu, 0xFEC8u, 0xEC80u,
    0xC800u, 0xFFECu, 0xFE80u, 0xE800u, 0xFFE8u, 0xFF00u, 0xFFF0u, 0xF000u,
    0xF710u, 0x008Eu, 0x7100u, 0x08CEu, 0x008Cu, 0x7310u, 0x3100u, 0x8CCEu,
    0x088Cu, 0x3110u, 0x6666u, 0x366Cu, 0x17E8u, 0x0FF0u, 0x718Eu, 0x399Cu);
// The second subset's anchor texel of two-region partition p: 15 for p < 16, else 2 or 8, two
// bits each (0: 15, 1: 2, 2: 8) in one word; not a constant array indexed by a variable (see
// bc_weights.wgsl).
fn anchor_of(p: u32) -> u32 {
    let c = select(0u, (0x5a592964u >> (2u * (p & 15u))) & 3u, p >= 16u);
    return select(select(8u, 2u, c == 1u), 15u, c == 0u);
}
// Per mode 1..14: mode bits, endpoint bits, delta bits (r | g << 8 | b << 16), transformed.
const CODE = array<u32, 14>(0u, 1u, 2u, 6u, 10u, 14u, 18u, 22u, 26u, 30u, 3u, 7u, 11u, 15u);
const EPB = array<u32, 14>(10u, 7u, 11u, 11u, 11u, 9u, 8u, 8u, 8u, 6u, 10u, 11u, 12u, 16u);
const DBITS = array<u32, 14>(0x050505u, 0x060606u, 0x040405u, 0x040504u, 0x050404u,
    0x050505u, 0x050506u, 0x050605u, 0x060505u, 0x060606u, 0x0A0A0Au, 0x090909u,
    0x080808u, 0x040404u);
const TRANSFORMED = 0x39FFu;        // bit k: mode k+1 stores deltas
const HALF_MAX_BITS: f32 = 31743.0; // 0x7BFF, the largest finite half

var<private> tx: array<vec3<f32>, 16>;  // texels in half space
var<private> tw: array<vec3<f32>, 16>;  // metric weights
var<private> tl: array<vec3<f32>, 16>;  // ln(1 + x): exact targets of a wide block
var<private> tt: array<vec3<f32>, 16>;  // scaled tonemapped values: the other exact target
var<private> exact: bool;               // wide block: candidates compared by exact log error
var<private> fe: array<vec3<f32>, 4>;   // float endpoints of the candidate (a0, b0, a1, b1)
var<private> cq: array<vec3<i32>, 4>;   // quantised endpoints of the candidate
var<private> cidx: array<u32, 16>;      // indices of the candidate
var<private> best_q: array<vec3<i32>, 4>;
var<private> best_idx: array<u32, 16>;
var<private> best_fe: array<vec3<f32>, 4>;  // oriented float endpoints of the best
var<private> best_err: f32;
var<private> best_mode: u32;            // 0..13 = modes 1..14
var<private> best_part: u32;

fn is_nan_or_inf(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7F800000u) == 0x7F800000u;
}

fn load_texel(i: u32, p: vec2<i32>, layer: i32, size: vec2<i32>) {
    let q = clamp(p, vec2<i32>(0), size - 1);
    let v = textureLoad(src, q, layer, i32(params.mip)).rgb;
    var h: vec3<f32>;
    var w: vec3<f32>;
    for (var c = 0u; c < 3u; c++) {
        var x = v[c];
        // NaN -> 0 and +inf -> 65504, by bits so no fast-math assumption can drop the test
        if is_nan_or_inf(x) { x = select(0.0, 65504.0, bitcast<u32>(x) == 0x7F800000u); }
        x = clamp(x, 0.0, 65504.0);
        h[c] = f32(pack2x16float(vec2<f32>(x, 0.0)) & 0xFFFFu);
        // Error per half step h: dx/dh is x ln2/1024 for normals, 2^-24 for subnormals.
        // RMSLE part: d ln(1+x)/dh. Tonemapped part: d (255 srgb(x/(1+x)))/dh, scaled by
        // 0.013/1.8 (typical RMSLE / 8-bit RMSE) so both count alike at TONEMAP_WEIGHT 1.
        let dxdh = max(x * 6.7690307e-4, 5.9604645e-8);
        let dl = dxdh / (1.0 + x);
        let t = x / (1.0 + x);
        var dsdt = 12.92;
        if t > 0.0031308 { dsdt = 0.43958333 * pow(t, -0.58333333); }
        let dp = 255.0 * dsdt * dxdh / ((1.0 + x) * (1.0 + x)) * 0.0072222;
        w[c] = dl * dl + TONEMAP_WEIGHT * dp * dp;
    }
    tx[i] = h;
    tw[i] = w;
}

// The value of half-space numbers (bit patterns 0..0x7BFF held as f32).
fn unpack_h(h: vec3<f32>) -> vec3<f32> {
    let b = vec3<u32>(h);
    return vec3<f32>(unpack2x16float(b.x).x, unpack2x16float(b.y).x, unpack2x16float(b.z).x);
}

// 255 sRGB(x / (1 + x)) scaled by 0.0072222 (as in the weights of load_texel).
fn tonemapped(x: vec3<f32>) -> vec3<f32> {
    let t = x / (vec3<f32>(1.0) + x);
    let s = select(1.055 * pow(t, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * t,
                   t <= vec3<f32>(0.0031308));
    return 255.0 * 0.0072222 * s;
}

fn in_subset(mask: u32, s: u32, i: u32) -> bool {
    return ((mask >> i) & 1u) == s;
}

// Weighted projection parameter of texel i on the segment a..b (0 at a, 1 at b).
fn project(i: u32, a: vec3<f32>, b: vec3<f32>) -> f32 {
    let d = b - a;
    let w = tw[i];
    let den = dot(w, d * d);
    if den <= 1e-30 { return 0.0; }
    return dot(w, (tx[i] - a) * d) / den;
}

fn level_weight(levels: u32, k: u32) -> f32 {
    return f32(bc_weight(select(3u, 4u, levels == 16u), k)) / 64.0;
}

// Nearest palette level (by projection) of texel i on a..b.
fn nearest_level(i: u32, a: vec3<f32>, b: vec3<f32>, levels: u32) -> u32 {
    let t = project(i, a, b);
    return u32(clamp(round(t * f32(levels - 1u)), 0.0, f32(levels - 1u)));
}

// The weighted normal equations of a subset's two-endpoint least-squares fit: texel i at
// level weight u is w (1 - u) a + w u b ~ w x. Both fits (nearest levels, a candidate's
// indices) accumulate through add_texel and solve through solve_endpoints; the level of each
// texel is chosen by the caller, so neither carries a branch for the other's case.
struct Normal {
    a00: vec3<f32>,
    a01: vec3<f32>,
    a11: vec3<f32>,
    b0: vec3<f32>,
    b1: vec3<f32>,
}

fn add_texel(n: ptr<function, Normal>, i: u32, u: f32) {
    let w = tw[i];
    (*n).a00 += w * (1.0 - u) * (1.0 - u);
    (*n).a01 += w * (1.0 - u) * u;
    (*n).a11 += w * u * u;
    (*n).b0 += w * (1.0 - u) * tx[i];
    (*n).b1 += w * u * tx[i];
}

// The endpoints solving n, per channel; a singular channel (all texels on one level) keeps
// its a and b.
fn solve_endpoints(n: Normal, a: vec3<f32>, b: vec3<f32>) -> array<vec3<f32>, 2> {
    let det = n.a00 * n.a11 - n.a01 * n.a01;
    var ra = a;
    var rb = b;
    for (var c = 0u; c < 3u; c++) {
        if det[c] > 1e-6 * n.a00[c] * n.a11[c] && det[c] > 0.0 {
            ra[c] = clamp((n.a11[c] * n.b0[c] - n.a01[c] * n.b1[c]) / det[c], 0.0, HALF_MAX_BITS);
            rb[c] = clamp((n.a00[c] * n.b1[c] - n.a01[c] * n.b0[c]) / det[c], 0.0, HALF_MAX_BITS);
        }
    }
    return array<vec3<f32>, 2>(ra, rb);
}

// Weighted PCA endpoints of one subset, then `iters` rounds of weighted least squares.
// Returns the fitted pair and writes nothing else; `levels` is 8 or 16.
fn fit_subset(mask: u32, s: u32, levels: u32, iters: u32) -> array<vec3<f32>, 2> {
    var wsum = vec3<f32>(0.0);
    var mean = vec3<f32>(0.0);
    for (var i = 0u; i < 16u; i++) {
        if in_subset(mask, s, i) { wsum += tw[i]; mean += tw[i] * tx[i]; }
    }
    mean /= max(wsum, vec3<f32>(1e-30));
    var cxx = vec3<f32>(0.0);  // xx, yy, zz
    var cxy = vec3<f32>(0.0);  // xy, xz, yz
    for (var i = 0u; i < 16u; i++) {
        if in_subset(mask, s, i) {
            let d = tx[i] - mean;
            let w = (tw[i].x + tw[i].y + tw[i].z) / 3.0;
            cxx += w * d * d;
            cxy += w * vec3<f32>(d.x * d.y, d.x * d.z, d.y * d.z);
        }
    }
    // Power iteration from the dominant diagonal's column keeps the axis sign deterministic.
    var axis = vec3<f32>(cxx.x, cxy.x, cxy.y);
    if cxx.y > cxx.x && cxx.y >= cxx.z { axis = vec3<f32>(cxy.x, cxx.y, cxy.z); }
    if cxx.z > cxx.x && cxx.z > cxx.y { axis = vec3<f32>(cxy.y, cxy.z, cxx.z); }
    for (var k = 0u; k < 4u; k++) {
        let n = max(abs(axis.x), max(abs(axis.y), abs(axis.z)));
        if n <= 1e-30 { break; }
        axis /= n;
        axis = vec3<f32>(dot(vec3<f32>(cxx.x, cxy.x, cxy.y), axis),
                         dot(vec3<f32>(cxy.x, cxx.y, cxy.z), axis),
                         dot(vec3<f32>(cxy.y, cxy.z, cxx.z), axis));
    }
    let len = length(axis);
    if len > 1e-30 { axis /= len; } else { axis = vec3<f32>(0.57735027); }
    var tmin = 1e30;
    var tmax = -1e30;
    for (var i = 0u; i < 16u; i++) {
        if in_subset(mask, s, i) {
            let t = dot(tx[i] - mean, axis);
            tmin = min(tmin, t);
            tmax = max(tmax, t);
        }
    }
    var a = clamp(mean + tmin * axis, vec3<f32>(0.0), vec3<f32>(HALF_MAX_BITS));
    var b = clamp(mean + tmax * axis, vec3<f32>(0.0), vec3<f32>(HALF_MAX_BITS));
    for (var it = 0u; it < iters; it++) {
        var n = Normal();
        for (var i = 0u; i < 16u; i++) {
            if in_subset(mask, s, i) {
                add_texel(&n, i, level_weight(levels, nearest_level(i, a, b, levels)));
            }
        }
        let ab = solve_endpoints(n, a, b);
        a = ab[0];
        b = ab[1];
    }
    return array<vec3<f32>, 2>(a, b);
}

fn unquantize(q: i32, bits: u32) -> i32 {
    if bits >= 15u { return q; }
    if q == 0 { return 0; }
    if q == (1 << bits) - 1 { return 0xFFFF; }
    return ((q << 15u) + 0x4000) >> (bits - 1u);
}

fn unquantize3(q: vec3<i32>, bits: u32) -> vec3<i32> {
    return vec3<i32>(unquantize(q.x, bits), unquantize(q.y, bits), unquantize(q.z, bits));
}

// Half-space value that endpoint q decodes to (its palette entry at weight 0).
fn endpoint_value(q: i32, bits: u32) -> f32 {
    return f32((unquantize(q, bits) * 31) >> 6u);
}

// The endpoint code whose decoded value is nearest to v.
fn quantize(v: f32, bits: u32) -> i32 {
    let top = (1 << bits) - 1;
    var qf = v * (64.0 / 31.0);
    if bits < 15u { qf = qf * exp2(f32(bits) - 16.0) - 0.5; }
    let q0 = clamp(i32(floor(qf)), 0, top);
    let q1 = min(q0 + 1, top);
    if abs(endpoint_value(q1, bits) - v) < abs(endpoint_value(q0, bits) - v) { return q1; }
    return q0;
}

fn quantize3(v: vec3<f32>, bits: u32) -> vec3<i32> {
    return vec3<i32>(quantize(v.x, bits), quantize(v.y, bits), quantize(v.z, bits));
}

fn decode_texel(ua: vec3<i32>, ub: vec3<i32>, w: i32) -> vec3<f32> {
    let mixed = ((64 - w) * ua + w * ub + 32) >> vec3<u32>(6u);
    return vec3<f32>((mixed * 31) >> vec3<u32>(6u));
}

// Squared log error of one bright half step ((ln 2 / 1024)^2): exact errors in those units.
const LOG_STEP2: f32 = 4.5821e-7;

fn texel_error(i: u32, v: vec3<f32>) -> f32 {
    let d = v - tx[i];
    return dot(tw[i], d * d);
}

// Exact error of texel i decoded as a palette entry of exact targets l, t (first-order
// weights misjudge a dark texel moved far up its exponential half scale).
fn exact_error(i: u32, l: vec3<f32>, t: vec3<f32>) -> f32 {
    let dl = l - tl[i];
    let dt = t - tt[i];
    return (dot(dl, dl) + TONEMAP_WEIGHT * dot(dt, dt)) / LOG_STEP2;
}

// Indices for the quantised endpoints cq (mode mi, partition mask), written to cidx; returns
// the exact weighted error, or stops early once it exceeds `limit`.
fn assign_indices(mi: u32, mask: u32, part: u32, limit: f32) -> f32 {
    let bits = EPB[mi];
    let two = mi < 10u;
    let levels = select(16u, 8u, two);
    var ua: array<vec3<i32>, 4>;
    for (var k = 0u; k < 4u; k++) { ua[k] = unquantize3(cq[k], bits); }
    var err = 0.0;
    for (var i = 0u; i < 16u; i++) {
        let s = (mask >> i) & 1u;
        let qa = ua[2u * s];
        let qb = ua[2u * s + 1u];
        let fa = vec3<f32>((qa * 31) >> vec3<u32>(6u));
        let fb = vec3<f32>((qb * 31) >> vec3<u32>(6u));
        var top = levels - 1u;
        if i == 0u || (two && s == 1u && i == anchor_of(part)) { top = levels / 2u - 1u; }
        let t = project(i, fa, fb) * f32(levels - 1u);
        let k0 = u32(clamp(floor(t), 0.0, f32(top)));
        let k1 = min(k0 + 1u, top);
        let ib = select(4u, 3u, two);
        let w0 = i32(bc_weight(ib, k0));
        let w1 = i32(bc_weight(ib, k1));
        let e0 = texel_error(i, decode_texel(qa, qb, w0));
        let e1 = texel_error(i, decode_texel(qa, qb, w1));
        if e1 < e0 { cidx[i] = k1; err += e1; } else { cidx[i] = k0; err += e0; }
        if err >= limit { return err; }
    }
    return err;
}

// assign_indices for a wide block: the same two-neighbour choice, judged by the exact error
// of each palette entry (computed once per entry, not per texel and neighbour).
fn assign_indices_exact(mi: u32, mask: u32, part: u32, limit: f32) -> f32 {
    let bits = EPB[mi];
    let two = mi < 10u;
    let levels = select(16u, 8u, two);
    var ua: array<vec3<i32>, 4>;
    for (var k = 0u; k < 4u; k++) { ua[k] = unquantize3(cq[k], bits); }
    var pal_l: array<vec3<f32>, 16>;  // ln(1 + y) of the palette entries
    var pal_t: array<vec3<f32>, 16>;  // and their scaled tonemapped values
    for (var e = 0u; e < 16u; e++) {
        let s = e / levels;
        let k = e % levels;
        let w = i32(bc_weight(select(4u, 3u, two), k));
        let y = unpack_h(decode_texel(ua[2u * s], ua[2u * s + 1u], w));
        pal_l[e] = log(vec3<f32>(1.0) + y);
        pal_t[e] = tonemapped(y);
    }
    var err = 0.0;
    for (var i = 0u; i < 16u; i++) {
        let s = (mask >> i) & 1u;
        let fa = vec3<f32>((ua[2u * s] * 31) >> vec3<u32>(6u));
        let fb = vec3<f32>((ua[2u * s + 1u] * 31) >> vec3<u32>(6u));
        var top = levels - 1u;
        if i == 0u || (two && s == 1u && i == anchor_of(part)) { top = levels / 2u - 1u; }
        let t = project(i, fa, fb) * f32(levels - 1u);
        let k0 = u32(clamp(floor(t), 0.0, f32(top)));
        let k1 = min(k0 + 1u, top);
        let e0 = exact_error(i, pal_l[s * levels + k0], pal_t[s * levels + k0]);
        let e1 = exact_error(i, pal_l[s * levels + k1], pal_t[s * levels + k1]);
        if e1 < e0 { cidx[i] = k1; err += e1; } else { cidx[i] = k0; err += e0; }
        if err >= limit { return err; }
    }
    return err;
}

fn assign(mi: u32, mask: u32, part: u32, limit: f32) -> f32 {
    if exact { return assign_indices_exact(mi, mask, part, limit); }
    return assign_indices(mi, mask, part, limit);
}

// Orient each subset of fe so its anchor texel sits in the lower half of the palette.
fn orient(part: u32, regions: u32) {
    for (var s = 0u; s < regions; s++) {
        let anchor = select(0u, anchor_of(part), s == 1u);
        if project(anchor, fe[2u * s], fe[2u * s + 1u]) > 0.5 {
            let t = fe[2u * s];
            fe[2u * s] = fe[2u * s + 1u];
            fe[2u * s + 1u] = t;
        }
    }
}

// Quantise the (oriented) float endpoints fe for mode mi into cq, deltas clamped to the
// mode's range.
fn quantize_endpoints(mi: u32) {
    let bits = EPB[mi];
    let regions = select(1u, 2u, mi < 10u);
    for (var k = 0u; k < 4u; k++) { cq[k] = quantize3(fe[k], bits); }
    if regions == 1u { cq[2] = cq[0]; cq[3] = cq[1]; }
    if ((TRANSFORMED >> mi) & 1u) == 1u {
        let db = DBITS[mi];
        let dmax = vec3<i32>(vec3<u32>(1u) << (vec3<u32>(db & 0xFFu, (db >> 8u) & 0xFFu,
                                                         (db >> 16u) & 0xFFu) - 1u));
        for (var k = 1u; k < 2u * regions; k++) {
            cq[k] = cq[0] + clamp(cq[k] - cq[0], -dmax, dmax - 1);
        }
    }
}

// Estimated extra error of quantising fe to cq in mode mi: each endpoint's offset, spread
// over its subset's weight (mean of ((1-t) da + t db)^2 over t in [0, 1]).
fn quantize_cost(mi: u32, ws0: vec3<f32>, ws1: vec3<f32>) -> f32 {
    let bits = EPB[mi];
    var e = 0.0;
    for (var s = 0u; s < 2u; s++) {
        let da = vec3<f32>((unquantize3(cq[2u * s], bits) * 31) >> vec3<u32>(6u)) - fe[2u * s];
        let db = vec3<f32>((unquantize3(cq[2u * s + 1u], bits) * 31) >> vec3<u32>(6u))
            - fe[2u * s + 1u];
        e += dot(select(ws1, ws0, s == 0u), da * da + db * db + da * db);
    }
    return e / 3.0;
}

fn keep_if_best(err: f32, mi: u32, part: u32) {
    if err < best_err {
        best_err = err; best_mode = mi; best_part = part; best_q = cq; best_idx = cidx;
        best_fe = fe;
    }
}

// Refit each subset to the indices the last quantised candidate chose (fe is oriented as
// cidx expects).
fn refit_to_indices(mask: u32, regions: u32, levels: u32) {
    for (var s = 0u; s < regions; s++) {
        var n = Normal();
        for (var i = 0u; i < 16u; i++) {
            if in_subset(mask, s, i) {
                add_texel(&n, i, level_weight(levels, cidx[i]));
            }
        }
        let ab = solve_endpoints(n, fe[2u * s], fe[2u * s + 1u]);
        fe[2u * s] = ab[0];
        fe[2u * s + 1u] = ab[1];
    }
}

// Whether cq is storable in mode mi: codes in range, deltas within the mode's signed range.
fn codes_fit(mi: u32, regions: u32) -> bool {
    let top = (1 << EPB[mi]) - 1;
    for (var k = 0u; k < 2u * regions; k++) {
        if any(cq[k] < vec3<i32>(0)) || any(cq[k] > vec3<i32>(top)) { return false; }
    }
    if ((TRANSFORMED >> mi) & 1u) == 1u {
        let db = DBITS[mi];
        let dmax = vec3<i32>(vec3<u32>(1u) << (vec3<u32>(db & 0xFFu, (db >> 8u) & 0xFFu,
                                                         (db >> 16u) & 0xFFu) - 1u));
        for (var k = 1u; k < 2u * regions; k++) {
            let d = cq[k] - cq[0];
            if any(d < -dmax) || any(d > dmax - 1) { return false; }
        }
    }
    return true;
}

// Greedy search of the best candidate's endpoint codes: each code +-1, kept if the exact
// error drops (rounding each channel to its nearest code is not the best joint choice).
fn perturb_best(passes: u32) {
    let mi = best_mode;
    let two = mi < 10u;
    let regions = select(1u, 2u, two);
    let mask = select(0u, PART_MASK[best_part], two);
    for (var round = 0u; round < passes; round++) {
        var improved = false;
        for (var k = 0u; k < 2u * regions; k++) {
            for (var c = 0u; c < 3u; c++) {
                for (var step = -1; step <= 1; step += 2) {
                    cq = best_q;
                    cq[k][c] += step;
                    if regions == 1u { cq[2] = cq[0]; cq[3] = cq[1]; }
                    if !codes_fit(mi, regions) { continue; }
                    let err = assign_indices_exact(mi, mask, best_part, best_err);
                    if err < best_err {
                        best_err = err; best_q = cq; best_idx = cidx; improved = true;
                    }
                }
            }
        }
        if !improved { break; }
    }
}

fn set_bits(blk: ptr<function, vec4<u32>>, pos: u32, value: u32, n: u32) {
    let word = pos >> 5u;
    let shift = pos & 31u;
    (*blk)[word] |= value << shift;
    if shift + n > 32u { (*blk)[word + 1u] |= value >> (32u - shift); }
}

fn pack_best() -> vec4<u32> {
    let mi = best_mode;
    let two = mi < 10u;
    let mask = select(0u, PART_MASK[best_part], two);
    cq = best_q;
    cidx = best_idx;
    // the values stored in the header: base, then deltas or raw endpoints
    var field: array<vec3<u32>, 4>;
    let transformed = ((TRANSFORMED >> mi) & 1u) == 1u;
    for (var k = 0u; k < 4u; k++) {
        var v = cq[k];
        if transformed && k > 0u { v = cq[k] - cq[0]; }
        field[k] = bitcast<vec3<u32>>(v) & vec3<u32>(0xFFFFu);
    }
    var blk = vec4<u32>(0u);
    let code_bits = select(5u, 2u, mi < 2u);
    set_bits(&blk, 0u, CODE[mi], code_bits);
    let header_end = select(65u, 77u, two);
    for (var p = code_bits; p < header_end; p++) {
        let entry = layout_table[mi * 82u + p];
        let e = entry / 48u;
        let c = (entry / 16u) % 3u;
        let bit = entry % 16u;
        set_bits(&blk, p, (field[e][c] >> bit) & 1u, 1u);
    }
    var pos = header_end;
    if two {
        set_bits(&blk, 77u, best_part, 5u);
        pos = 82u;
    }
    let ib = select(4u, 3u, two);
    for (var i = 0u; i < 16u; i++) {
        var n = ib;
        if i == 0u || (two && i == anchor_of(best_part)) { n = ib - 1u; }
        set_bits(&blk, pos, cidx[i], n);
        pos += n;
    }
    return blk;
}

// Weighted squared distance of a subset's texels from their principal axis: trace of the
// scatter matrix minus its largest eigenvalue (power iteration). s = (sum w d, sum w),
// dd = sum w d*d, dx = sum w (dx dy, dx dz, dy dz).
fn line_residual(s: vec4<f32>, dd: vec3<f32>, dx: vec3<f32>) -> f32 {
    if s.w <= 1e-30 { return 0.0; }
    let m = s.xyz / s.w;
    let cxx = dd - s.xyz * m;
    let cxy = dx - s.xxy * m.yzz;
    let r0 = vec3<f32>(cxx.x, cxy.x, cxy.y);
    let r1 = vec3<f32>(cxy.x, cxx.y, cxy.z);
    let r2 = vec3<f32>(cxy.y, cxy.z, cxx.z);
    var v = r0;
    if cxx.y > cxx.x && cxx.y >= cxx.z { v = r1; }
    if cxx.z > cxx.x && cxx.z > cxx.y { v = r2; }
    for (var k = 0u; k < 3u; k++) {
        v = vec3<f32>(dot(r0, v), dot(r1, v), dot(r2, v));
        v /= max(abs(v.x), max(abs(v.y), max(abs(v.z), 1e-30)));
    }
    let cv = vec3<f32>(dot(r0, v), dot(r1, v), dot(r2, v));
    let vv = dot(v, v);
    let lambda = select(0.0, dot(v, cv) / vv, vv > 1e-30);
    return max(cxx.x + cxx.y + cxx.z - lambda, 0.0);
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.bw || gid.y >= params.bh { return; }
    let layer = gid.z + params.layer_base;
    let size = vec2<i32>(textureDimensions(src, params.mip).xy);
    let origin = vec2<i32>(gid.xy) * 4;
    for (var i = 0u; i < 16u; i++) {
        load_texel(i, origin + vec2<i32>(i32(i & 3u), i32(i >> 2u)), i32(layer), size);
    }
    // normalise the weights so the block's largest is 1 (keeps f32 sums well scaled)
    var wmax = 0.0;
    for (var i = 0u; i < 16u; i++) { wmax = max(wmax, max(tw[i].x, max(tw[i].y, tw[i].z))); }
    for (var i = 0u; i < 16u; i++) { tw[i] = max(tw[i] / wmax, vec3<f32>(1e-7)); }
    // A wide block (a sun edge: decades in one block) is fitted with floored weights and its
    // candidates compared by the exact log error; errors are then in LOG_STEP2 units.
    var hmin = 3.0e38;
    var hmax = 0.0;
    for (var i = 0u; i < 16u; i++) {
        hmin = min(hmin, min(tx[i].x, min(tx[i].y, tx[i].z)));
        hmax = max(hmax, max(tx[i].x, max(tx[i].y, tx[i].z)));
    }
    exact = hmax - hmin > WIDE_SPAN;
    var err_scale = wmax;
    if exact {
        err_scale = LOG_STEP2;
        for (var i = 0u; i < 16u; i++) {
            tw[i] = max(tw[i], vec3<f32>(WIDE_FLOOR));
            let x = unpack_h(tx[i]);
            tl[i] = log(vec3<f32>(1.0) + x);
            tt[i] = tonemapped(x);
        }
    }

    best_err = 3.0e38;
    best_mode = 10u;
    best_part = 0u;
    // rank the two-region partitions by the residual of a line fit to each subset, from
    // per-texel moments (deviations from texel 0 keep the f32 sums well conditioned)
    var perr: array<f32, 32>;
    let two_region = params.two_modes != 0u && params.parts_kept > 0u;
    if two_region {
        var mw: array<f32, 16>;
        var md: array<vec3<f32>, 16>;
        var mdd: array<vec3<f32>, 16>;
        var mdx: array<vec3<f32>, 16>;
        var tot = vec4<f32>(0.0);
        var tdd = vec3<f32>(0.0);
        var tdx = vec3<f32>(0.0);
        for (var i = 0u; i < 16u; i++) {
            let w = (tw[i].x + tw[i].y + tw[i].z) / 3.0;
            let d = tx[i] - tx[0];
            mw[i] = w;
            md[i] = w * d;
            mdd[i] = md[i] * d;
            mdx[i] = md[i].xxy * d.yzz;
            tot += vec4<f32>(md[i], w);
            tdd += mdd[i];
            tdx += mdx[i];
        }
        for (var p = 0u; p < 32u; p++) {
            let m = PART_MASK[p];
            var s1 = vec4<f32>(0.0);
            var dd1 = vec3<f32>(0.0);
            var dx1 = vec3<f32>(0.0);
            for (var i = 0u; i < 16u; i++) {
                let f = f32((m >> i) & 1u);
                s1 += f * vec4<f32>(md[i], mw[i]);
                dd1 += f * mdd[i];
                dx1 += f * mdx[i];
            }
            perr[p] = line_residual(s1, dd1, dx1) + line_residual(tot - s1, tdd - dd1, tdx - dx1);
        }
    }
    // job 0: one region (modes 11-14); job r > 0: the r-th best partition (modes 1-10)
    var parts_kept = params.parts_kept;
    if exact { parts_kept = max(parts_kept, params.wide_parts); }
    let jobs = 1u + select(0u, min(parts_kept, 32u), two_region);
    for (var job = 0u; job < jobs; job++) {
        var mask = 0u;
        var part = 0u;
        var modes = params.one_modes << 10u;
        if job > 0u {
            if best_err * err_scale <= params.exit_err { break; }
            modes = params.two_modes;
            part = job - 1u;
            if parts_kept < 32u {
                // take the lowest remaining error and retire it (ties: lower index)
                var pe = 3.4e38;
                for (var q = 0u; q < 32u; q++) { if perr[q] < pe { pe = perr[q]; part = q; } }
                perr[part] = 3.4e38;
                // (a wide block's errors are exact, in LOG_STEP2 units)
                if pe * select(1.0, 0.25 * wmax / LOG_STEP2, exact) >= best_err { break; }
            }
            mask = PART_MASK[part];
        }
        let regions = select(2u, 1u, job == 0u);
        let levels = select(8u, 16u, job == 0u);
        var fit: array<vec3<f32>, 4>;
        for (var s = 0u; s < regions; s++) {
            let ab = fit_subset(mask, s, levels, params.fit_iters);
            fit[2u * s] = ab[0];
            fit[2u * s + 1u] = ab[1];
        }
        if regions == 1u { fit[2] = fit[0]; fit[3] = fit[1]; }
        fe = fit;
        orient(part, regions);
        fit = fe;
        // rank this job's modes by the estimated cost of quantising the fit
        var ws0 = vec3<f32>(0.0);
        var ws1 = vec3<f32>(0.0);
        for (var i = 0u; i < 16u; i++) {
            let f = f32((mask >> i) & 1u);
            ws0 += (1.0 - f) * tw[i];
            ws1 += f * tw[i];
        }
        var mcost: array<f32, 14>;
        for (var mi = 0u; mi < 14u; mi++) {
            mcost[mi] = 3.4e38;
            if ((modes >> mi) & 1u) == 1u {
                quantize_endpoints(mi);
                mcost[mi] = quantize_cost(mi, ws0, ws1);
            }
        }
        // the modes_kept cheapest modes, then `refine` refits of the job's winner to its indices
        let before = best_err;
        for (var slot = 0u; slot < params.modes_kept + params.refine; slot++) {
            var mi = best_mode;
            if slot < params.modes_kept {
                var mc = 3.4e38;
                for (var m = 0u; m < 14u; m++) { if mcost[m] < mc { mc = mcost[m]; mi = m; } }
                if mc >= 3.4e38 { continue; }
                mcost[mi] = 3.4e38;
                fe = fit;
            } else {
                if best_err >= before { break; }
                fe = best_fe;
                cidx = best_idx;
                refit_to_indices(mask, regions, levels);
                orient(part, regions);
            }
            quantize_endpoints(mi);
            keep_if_best(assign(mi, mask, part, best_err), mi, part);
        }
    }
    if exact { perturb_best(params.wide_perturb); }
    let layer_blocks = params.bw * params.bh;
    out[params.out_base + gid.z * layer_blocks + gid.y * params.bw + gid.x] = pack_best();
}
