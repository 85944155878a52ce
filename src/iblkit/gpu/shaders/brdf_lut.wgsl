// Split-sum BRDF LUT: texel (x, y) holds (A, B) for N.V = (x + 0.5) / size (>= 1e-3) and
// roughness (y + 0.5) / size, with F_spec = F0 A + B. V = (sv, 0, nv), N = +Z; the integrals
// are the GGX-importance-sampled expectations of G_vis (1 - Fc) and G_vis Fc,
// G_vis = G (V.H) / ((N.H) (N.V)), Fc = (1 - V.H)^5, zero where L = reflect(-V, H) is below
// the horizon.
//!include common

struct Params { size: u32, n_theta: u32, n_phi: u32, flags: u32 }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(2) var dst: texture_storage_2d<rg32float, write>;

const HEIGHT_CORRELATED: u32 = 1u;
const MULTISCATTER: u32 = 2u;

fn geometry(nv: f32, nl: f32, alpha: f32) -> f32 {
    if (params.flags & HEIGHT_CORRELATED) != 0u {
        let a2 = alpha * alpha;
        let lv = nl * sqrt(nv * nv * (1.0 - a2) + a2);
        let ll = nv * sqrt(nl * nl * (1.0 - a2) + a2);
        return 2.0 * nl * nv / (lv + ll);
    }
    let k = 0.5 * alpha;
    return nv / (nv * (1.0 - k) + k) * nl / (nl * (1.0 - k) + k);
}

// (G_vis (1 - Fc), G_vis Fc) for the half vector at polar (cos c, sin s) and azimuth cos_phi.
fn integrand(nv: f32, sv: f32, c: f32, s: f32, cos_phi: f32, alpha: f32) -> vec2<f32> {
    let vh = sv * s * cos_phi + nv * c;
    let nl = 2.0 * vh * c - nv;
    if nl <= 0.0 || vh <= 0.0 { return vec2<f32>(0.0); }
    let gv = geometry(nv, nl, alpha) * vh / (c * nv);
    let fc = pow(1.0 - vh, 5.0);
    return vec2<f32>(gv * (1.0 - fc), gv * fc);
}

fn texel_coords(gid: vec3<u32>) -> vec2<f32> {
    let n = f32(params.size);
    return vec2<f32>(max((f32(gid.x) + 0.5) / n, 1e-3), (f32(gid.y) + 0.5) / n);
}

fn store(gid: vec3<u32>, ab: vec2<f32>) {
    var out = ab;
    // Filament's layout: (integral of G_vis Fc, integral of G_vis) = (B, A + B)
    if (params.flags & MULTISCATTER) != 0u { out = vec2<f32>(ab.y, ab.x + ab.y); }
    textureStore(dst, vec2<i32>(gid.xy), vec4<f32>(out, 0.0, 0.0));
}

// Gauss-Legendre nodes (x, w) on [-1, 1]: n_theta for the polar variable, then n_phi.
@group(0) @binding(1) var<storage, read> nodes: array<vec2<f32>>;

// Deterministic product Gauss-Legendre quadrature. The azimuth range where L stays above the
// horizon is exact: with t = tan(theta_h), L.z > 0 <=> cos(phi) > -nv (1 - t^2) / (2 sv t),
// so all of phi is valid for t <= t1 = nv / (1 + sv) and none for t >= 1 / t1. Segment 1
// (t <= t1, full azimuth) integrates over z = 1 - xi, xi the GGX CDF of theta_h, where the
// weight is uniform; segment 2 (t1 < t < 1/t1, azimuth cut) over y = log t, where the GGX
// weight a^2 t^2 / (pi (a^2 + t^2)^2) is a smooth bell and grazing views stay resolved.
@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.size || gid.y >= params.size { return; }
    let xy = texel_coords(gid);
    let nv = xy.x;
    let alpha = xy.y * xy.y;
    let a2 = alpha * alpha;
    let sv = sqrt((1.0 - nv) * (1.0 + nv));
    let t1 = nv / (1.0 + sv);
    let nt = params.n_theta;
    let np = params.n_phi;
    var acc = vec2<f32>(0.0);
    // segment 1: z in [z1, 1], phi in [0, pi] (doubled by symmetry), density 1 / (2 pi)
    let z1 = a2 / (a2 + t1 * t1);
    for (var i = 0u; i < nt; i++) {
        let q = nodes[i];
        let z = 0.5 * (1.0 - z1) * q.x + 0.5 * (1.0 + z1);
        let den = a2 + (1.0 - a2) * z;
        let c = sqrt(z / den);
        let s = sqrt(a2 * (1.0 - z) / den);
        var ring = vec2<f32>(0.0);
        for (var j = 0u; j < np; j++) {
            let p = nodes[nt + j];
            ring += p.y * integrand(nv, sv, c, s, cos(0.5 * PI * (p.x + 1.0)), alpha);
        }
        // dz weight * (pi / 2 from the phi map) * 2 (symmetry) / (2 pi)
        acc += (0.5 * (1.0 - z1) * q.y * 0.5) * ring;
    }
    // segment 2: y in [max(log t1, log alpha - 8), -log t1], phi in [0, phi_max(y)]
    let y_lo = max(log(t1), log(alpha) - 8.0);
    let y_hi = -log(t1);
    if y_hi > y_lo {
        for (var i = 0u; i < nt; i++) {
            let q = nodes[i];
            let y = 0.5 * (y_hi - y_lo) * q.x + 0.5 * (y_hi + y_lo);
            let t = exp(y);
            let c = inverseSqrt(1.0 + t * t);
            let s = t * c;
            let bell = a2 * t * t / (PI * (a2 + t * t) * (a2 + t * t));
            let phi_max = acos(clamp(-nv * (1.0 - t * t) / (2.0 * sv * t), -1.0, 1.0));
            var ring = vec2<f32>(0.0);
            for (var j = 0u; j < np; j++) {
                let p = nodes[nt + j];
                ring += p.y * integrand(nv, sv, c, s, cos(0.5 * phi_max * (p.x + 1.0)), alpha);
            }
            acc += (0.5 * (y_hi - y_lo) * q.y * bell * phi_max) * ring;
        }
    }
    store(gid, acc);
}

// The seed's estimator: params.n_theta Hammersley GGX samples, divided by the total count.
@compute @workgroup_size(8, 8, 1)
fn hammersley_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.size || gid.y >= params.size { return; }
    let xy = texel_coords(gid);
    let nv = xy.x;
    let alpha = xy.y * xy.y;
    let sv = sqrt((1.0 - nv) * (1.0 + nv));
    let n = params.n_theta;
    var acc = vec2<f32>(0.0);
    for (var i = 0u; i < n; i++) {
        let h = ggx_sample_half_tangent(hammersley(i, n), alpha);
        let len = length(h.xy);
        var cos_phi = 1.0;
        if len > 0.0 { cos_phi = h.x / len; }
        acc += integrand(nv, sv, h.z, len, cos_phi, alpha);
    }
    store(gid, acc / f32(n));
}
