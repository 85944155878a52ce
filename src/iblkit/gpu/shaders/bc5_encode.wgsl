// BC5 encoder: one invocation per 4x4 block; channel R then G, each an independent BC4 block.
//
// Per channel both BC4 modes are searched: 8 values (e0 > e1) with endpoints within `radius`
// of the block's max / min, and 6 values plus 0 and 255 (e0 <= e1) with endpoints within
// `radius` of the min / max of the texels that are not 0 or 255. Every candidate's indices
// are chosen against its exact palette, decoded as the decoders do it (integer division,
// truncating: imagecodecs and texture2ddecoder agree on that); the least squared error wins
// (ties: the first found, so the bytes are the same on every run and driver).

struct Params { bw: u32, bh: u32, width: u32, height: u32, radius: u32, _p0: u32, _p1: u32,
                _p2: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;  // packed RGBA8, R in the low byte
@group(0) @binding(2) var<storage, read_write> out: array<vec4<u32>>;

var<private> v: array<i32, 16>;

fn palette(e0: i32, e1: i32, i: i32) -> i32 {
    if i == 0 { return e0; }
    if i == 1 { return e1; }
    if e0 > e1 { return (e0 * (8 - i) + e1 * (i - 1)) / 7; }
    if i == 6 { return 0; }
    if i == 7 { return 255; }
    return (e0 * (6 - i) + e1 * (i - 1)) / 5;
}

// Squared error of the channel for endpoints e0, e1 (indices: nearest palette entry).
fn cost(e0: i32, e1: i32) -> i32 {
    var pal: array<i32, 8>;
    for (var i = 0; i < 8; i++) { pal[i] = palette(e0, e1, i); }
    var err = 0;
    for (var t = 0u; t < 16u; t++) {
        var best = 1 << 20;
        for (var i = 0; i < 8; i++) {
            let d = pal[i] - v[t];
            best = min(best, d * d);
        }
        err += best;
    }
    return err;
}

// The 64-bit BC4 block (low, high) for endpoints e0, e1.
fn pack(e0: i32, e1: i32) -> vec2<u32> {
    var pal: array<i32, 8>;
    for (var i = 0; i < 8; i++) { pal[i] = palette(e0, e1, i); }
    var lo = u32(e0) | (u32(e1) << 8u);
    var hi = 0u;
    for (var t = 0u; t < 16u; t++) {
        var best = 1 << 20;
        var bi = 0u;
        for (var i = 0; i < 8; i++) {
            let d = pal[i] - v[t];
            if d * d < best { best = d * d; bi = u32(i); }
        }
        let pos = 16u + 3u * t;  // 48 index bits from bit 16
        if pos < 32u { lo |= bi << pos; }
        if pos + 3u > 32u && pos < 32u { hi |= bi >> (32u - pos); }
        if pos >= 32u { hi |= bi << (pos - 32u); }
    }
    return vec2<u32>(lo, hi);
}

fn encode_channel() -> vec2<u32> {
    var mn = 255;
    var mx = 0;
    var mn6 = 255;  // min / max over the texels that are not 0 or 255
    var mx6 = 0;
    for (var t = 0u; t < 16u; t++) {
        mn = min(mn, v[t]);
        mx = max(mx, v[t]);
        if v[t] != 0 && v[t] != 255 { mn6 = min(mn6, v[t]); mx6 = max(mx6, v[t]); }
    }
    if mn == mx { return pack(mn, mn); }
    if mn6 > mx6 { mn6 = mx6; }
    let r = i32(params.radius);
    var best = 1 << 30;
    var b0 = mx;
    var b1 = mn;
    for (var a = mx - r; a <= mx + r; a++) {
        for (var b = mn - r; b <= mn + r; b++) {
            let e0 = clamp(a, 0, 255);
            let e1 = clamp(b, 0, 255);
            if e0 > e1 && e0 == a && e1 == b {
                let c = cost(e0, e1);
                if c < best { best = c; b0 = e0; b1 = e1; }
            }
        }
    }
    for (var a = mn6 - r; a <= mn6 + r; a++) {
        for (var b = mx6 - r; b <= mx6 + r; b++) {
            let e0 = clamp(a, 0, 255);
            let e1 = clamp(b, 0, 255);
            if e0 <= e1 && e0 == a && e1 == b {
                let c = cost(e0, e1);
                if c < best { best = c; b0 = e0; b1 = e1; }
            }
        }
    }
    return pack(b0, b1);
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.bw || gid.y >= params.bh { return; }
    var res: vec4<u32>;
    for (var c = 0u; c < 2u; c++) {
        for (var t = 0u; t < 16u; t++) {
            let x = min(gid.x * 4u + (t & 3u), params.width - 1u);
            let y = min(gid.y * 4u + (t >> 2u), params.height - 1u);
            v[t] = i32((src[y * params.width + x] >> (8u * c)) & 0xFFu);
        }
        let blk = encode_channel();
        res[2u * c] = blk.x;
        res[2u * c + 1u] = blk.y;
    }
    out[gid.y * params.bw + gid.x] = res;
}
