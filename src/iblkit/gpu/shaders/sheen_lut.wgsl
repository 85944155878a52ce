// Sheen LUT: texel (x, y) holds the directional albedo of the Charlie sheen BRDF,
// E = integral of D(h) V(l, v) (N.L)+ dw_l, for N.V = (x + 0.5) / size (>= 1e-3) and sheen
// roughness (y + 0.5) / size. D(h) = (2 + 1/a) sin(theta_h)^(1/a) / (2 pi), a = roughness^2
// (Estevez & Kulla 2017); V = 1 / (4 (N.L + N.V - N.L N.V)) (Ashikhmin & Premoze 2007, as
// Neubelt & Pettineo 2013 and glTF-IBL-Sampler use it). V = (sv, 0, nv), N = +Z.
//
// Over the half vector h (dw_l = 4 (v.h) dw_h) the measure D cos(theta_h) dw_h is
// dz dphi / (2 pi) with z = sin(theta_h)^k, k = 1/a + 2, so z makes D's weight uniform
// however peaked it is. With b = asin(N.V), L stays above the horizon for every azimuth up to
// theta_h = b / 2 and for none beyond pi/2 - b / 2. Segment 1 (full azimuth) integrates over
// z; segment 2 (azimuth cut at L.z = 0) over tau with z = zmax (1 - (1 - z1) tau^2), which
// turns the square-root closing of the cut at theta_max into a smooth integrand. Product
// Gauss-Legendre in both, azimuth symmetric about phi = 0.
//!include common

struct Params { size: u32, n_theta: u32, n_phi: u32, pad: u32 }

@group(0) @binding(0) var<uniform> params: Params;
// Gauss-Legendre nodes (x, w) on [-1, 1]: n_theta for the polar variable, then n_phi.
@group(0) @binding(1) var<storage, read> nodes: array<vec2<f32>>;
@group(0) @binding(2) var dst: texture_storage_2d<r32float, write>;

// log(1 + x) and exp(x) - 1 without cancellation, by series near 0: WGSL has neither, and
// Vulkan lets log err by 2^-21 absolute near 1 (5 % of log(1 - 1e-5)), so Kahan's
// log(u) x / (u - 1) tricks fail on GPUs.
fn log1p_(x: f32) -> f32 {
    if abs(x) > 0.5 { return log(1.0 + x); }
    // 2 atanh(y), y = x / (2 + x), |y| <= 1/3: terms to y^15 leave < 1e-8
    let y = x / (2.0 + x);
    let y2 = y * y;
    var sum = 0.0;
    for (var n = 15.0; n > 0.0; n -= 2.0) { sum = sum * y2 + 1.0 / n; }
    return 2.0 * y * sum;
}

fn expm1_(x: f32) -> f32 {
    if abs(x) > 0.5 { return exp(x) - 1.0; }
    // Taylor to x^10 / 10! (< 3e-10 at |x| = 0.5), by Horner
    var sum = 1.0;
    for (var n = 10.0; n > 1.0; n -= 1.0) { sum = 1.0 + sum * x / n; }
    return x * sum;
}

// 4 V (N.L) (V.H) / (N.H): the integrand over the measure D cos(theta_h) dw_h.
fn integrand(nv: f32, sv: f32, c: f32, s: f32, cos_phi: f32) -> f32 {
    let vh = sv * s * cos_phi + nv * c;
    let nl = 2.0 * vh * c - nv;
    if nl <= 0.0 { return 0.0; }
    return nl * vh / ((nl + nv - nl * nv) * c);
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.size || gid.y >= params.size { return; }
    let n = f32(params.size);
    let nv = max((f32(gid.x) + 0.5) / n, 1e-3);
    let r = (f32(gid.y) + 0.5) / n;
    let k = 1.0 / (r * r) + 2.0;
    let sv = max(sqrt((1.0 - nv) * (1.0 + nv)), 1e-7);
    // sin and cos of theta_max = pi/2 - b/2, and sin of the cut's start b/2 (= cos theta_max),
    // from sin^2(b/2) = (1 - sv) / 2 = nv^2 / (2 (1 + sv)) (no trigonometry near 0)
    let cmax = nv / sqrt(2.0 * (1.0 + sv));
    let smax = sqrt(0.5 * (1.0 + sv));
    let log_zmax = 0.5 * k * log1p_(-cmax * cmax);
    let log_z1 = k * log(cmax / smax);  // z1 relative to zmax
    let z1 = exp(log_z1);
    let nt = params.n_theta;
    let np = params.n_phi;
    var acc = 0.0;
    // segment 1: z / zmax in [0, z1], phi in [0, pi] (doubled)
    for (var i = 0u; i < nt; i++) {
        let q = nodes[i];
        let s = smax * exp((log_z1 + log(0.5 * (q.x + 1.0))) / k);
        let c = sqrt((1.0 - s) * (1.0 + s));
        var ring = 0.0;
        for (var j = 0u; j < np; j++) {
            let p = nodes[nt + j];
            ring += p.y * integrand(nv, sv, c, s, cos(0.5 * PI * (p.x + 1.0)));
        }
        // dz weight * (pi / 2 from the phi map) * 2 (symmetry)
        acc += 0.5 * z1 * q.y * PI * ring;
    }
    // segment 2: z / zmax = 1 - (1 - z1) tau^2, tau in [0, 1], phi in [0, phi_max]
    for (var i = 0u; i < nt; i++) {
        let q = nodes[i];
        let tau = 0.5 * (q.x + 1.0);
        let lam = -log1p_(-(1.0 - z1) * tau * tau) / k;  // sin theta = smax e^-lam
        let s = smax * exp(-lam);
        // d = theta_max - theta from sin(theta_max - d) = smax e^-lam, as t = tan(d / 2):
        // (2 smax - g) t^2 + 2 cmax t - g = 0, g = -smax expm1(-lam), in its stable form
        let g = -smax * expm1_(-lam);
        let t = g / (cmax + sqrt(cmax * cmax + g * (2.0 * smax - g)));
        let sin_d = 2.0 * t / (1.0 + t * t);
        let cos_d = (1.0 - t * t) / (1.0 + t * t);
        let c = cmax * cos_d + smax * sin_d;
        // the cut cos(phi) = -nv cos(2 theta) / (sv sin(2 theta)) closes at theta_max, where
        // acos loses its digits; 1 - cos(phi_max) = sin(2 d) / (sv sin(2 theta)) keeps them
        let half_gap = sin_d * cos_d / (2.0 * sv * s * c);
        let phi_max = 2.0 * asin(sqrt(clamp(half_gap, 0.0, 1.0)));
        var ring = 0.0;
        for (var j = 0u; j < np; j++) {
            let p = nodes[nt + j];
            ring += p.y * integrand(nv, sv, c, s, cos(0.5 * phi_max * (p.x + 1.0)));
        }
        // tau weight * dz/dtau * (phi_max / 2 from the phi map) * 2 (symmetry)
        acc += 0.5 * q.y * 2.0 * (1.0 - z1) * tau * phi_max * ring;
    }
    // 4 V = 1 / (N.L + N.V - N.L N.V) is folded into integrand(); 1 / (2 pi) from the measure
    let e = exp(log_zmax) * acc / TWO_PI;
    textureStore(dst, vec2<i32>(gid.xy), vec4<f32>(e, 0.0, 0.0, 0.0));
}
