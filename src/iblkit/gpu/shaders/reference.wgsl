// Monte Carlo ground truth of the preview scene lit by the original equirect (nearest texel,
// environment only, no occlusion between spheres). BRDF: Lambert diffuse (albedo / pi) plus
// GGX specular D G F / (4 N.L N.V) with Schlick F and the LUT's geometry term, alpha = r^2:
// GEOMETRY 0 ("smith-schlick"): G = G1(N.V) G1(N.L), G1(x) = x / (x (1 - k) + k), k = alpha/2;
// GEOMETRY 1 ("height-correlated"): G = 2 N.L N.V / (N.L sqrt(a2 + (1 - a2) N.V^2)
//                                                   + N.V sqrt(a2 + (1 - a2) N.L^2)).
// Each sample index draws one direction from each strategy: the environment alias table, the
// GGX visible-normal distribution and (dielectrics) the cosine lobe, and weights them with the
// balance heuristic: every sample contributes f L cos / (p_env + p_vndf + p_cos).
// accum gets the sum over this dispatch's samples; the host divides by the total count.
//!include preview_scene
//!include alias_sample

@group(0) @binding(1) var<storage, read_write> accum: array<vec4<f32>>;
@group(0) @binding(2) var env_map: texture_2d<f32>;
@group(0) @binding(3) var<storage, read> alias_table: AliasTable;

// Smallest GGX alpha: r = 0 is a mirror, a delta no Monte Carlo estimator can hit.
const ALPHA_MIN: f32 = 1e-3;
override GEOMETRY: u32 = 0u;

var<private> rng_state: u32;

fn pcg(v: u32) -> u32 {
    let state = v * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

fn rand() -> f32 {
    rng_state = pcg(rng_state);
    return f32(rng_state >> 8u) * 5.9604644775390625e-8;
}

fn env_radiance(d: vec3<f32>) -> vec3<f32> {
    let dims = textureDimensions(env_map);
    let uv = dir_to_equirect_uv(to_env(d));
    let px = min(vec2<u32>(max(uv, vec2<f32>(0.0)) * vec2<f32>(dims)), dims - 1u);
    return textureLoad(env_map, px, 0).rgb;
}

// GGX D with its denominator 1 + (a2 - 1) cos^2 written as sin^2 + a2 cos^2: at alpha near 0
// and N.H rounding to 1 the usual form cancels to 0 (an infinite D, then NaN).
fn d_ggx_sin(cos_h: f32, sin_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let d = sin_h * sin_h + a2 * cos_h * cos_h;
    return a2 / (PI * d * d);
}

fn g1_schlick(x: f32, k: f32) -> f32 {
    return x / (x * (1.0 - k) + k);
}

// Exact Smith G1 of GGX, the masking the visible-normal sampler draws with.
fn g1_smith(x: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    return 2.0 * x / (x + sqrt(a2 + (1.0 - a2) * x * x));
}

// Heitz 2018: a GGX visible normal for the tangent-space view direction v (z = normal).
fn sample_vndf(v: vec3<f32>, alpha: f32, u1: f32, u2: f32) -> vec3<f32> {
    let vh = normalize(vec3<f32>(alpha * v.x, alpha * v.y, v.z));
    let lensq = vh.x * vh.x + vh.y * vh.y;
    var t1 = vec3<f32>(1.0, 0.0, 0.0);
    if lensq > 0.0 { t1 = vec3<f32>(-vh.y, vh.x, 0.0) / sqrt(lensq); }
    let t2v = cross(vh, t1);
    let rr = sqrt(u1);
    let phi = TWO_PI * u2;
    let p1 = rr * cos(phi);
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * sqrt(max(0.0, 1.0 - p1 * p1)) + s * rr * sin(phi);
    let nh = p1 * t1 + p2 * t2v + sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
    return normalize(vec3<f32>(alpha * nh.x, alpha * nh.y, max(0.0, nh.z)));
}

struct Shading {
    n: vec3<f32>,
    v: vec3<f32>,
    n_dot_v: f32,
    alpha: f32,
    f0: vec3<f32>,
    albedo: vec3<f32>,
    diffuse: bool,
}

// f L cos / (sum of the strategies' densities) for one direction l (world space).
fn contribution(sh: Shading, l: vec3<f32>) -> vec3<f32> {
    let n_dot_l = dot(sh.n, l);
    if n_dot_l <= 0.0 { return vec3<f32>(0.0); }
    let h = normalize(sh.v + l);
    let n_dot_h = clamp(dot(sh.n, h), 0.0, 1.0);
    let v_dot_h = clamp(dot(sh.v, h), 0.0, 1.0);  // pow(1 - v.h, 5) is NaN below 0
    let d = d_ggx_sin(n_dot_h, length(cross(sh.n, h)), sh.alpha);
    var g: f32;
    if GEOMETRY == 0u {
        let k = 0.5 * sh.alpha;
        g = g1_schlick(sh.n_dot_v, k) * g1_schlick(n_dot_l, k);
    } else {
        let a2 = sh.alpha * sh.alpha;
        g = 2.0 * n_dot_l * sh.n_dot_v / (n_dot_l * sqrt(a2 + (1.0 - a2) * sh.n_dot_v * sh.n_dot_v)
                                          + sh.n_dot_v * sqrt(a2 + (1.0 - a2) * n_dot_l * n_dot_l));
    }
    let f = sh.f0 + (vec3<f32>(1.0) - sh.f0) * pow(1.0 - v_dot_h, 5.0);
    let brdf = sh.albedo * INV_PI + f * (d * g / (4.0 * n_dot_l * sh.n_dot_v));
    var pdf = alias_pdf(to_env(l)) + d * g1_smith(sh.n_dot_v, sh.alpha) / (4.0 * sh.n_dot_v);
    if sh.diffuse { pdf += n_dot_l * INV_PI; }
    if pdf <= 0.0 { return vec3<f32>(0.0); }
    return brdf * env_radiance(l) * (n_dot_l / pdf);
}

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= scene.width || gid.y >= scene.height { return; }
    let pixel = gid.y * scene.width + gid.x;
    let dir = camera_dir(gid.xy);
    let hit = trace(vec3<f32>(0.0, 0.0, scene.cam_z), dir);
    if hit.id < 0 {
        accum[pixel] = vec4<f32>(0.0);
        return;
    }
    let m = material(u32(hit.id));
    let n = hit.normal;
    let v = -dir;
    let sh = Shading(n, v, max(dot(n, v), 1e-4), max(m.roughness * m.roughness, ALPHA_MIN),
                     m.f0, m.albedo, any(m.albedo > vec3<f32>(0.0)));
    let frame = tangent_frame(n);  // columns: tangent, bitangent, normal
    let v_t = v * frame;           // world -> tangent (the frame is orthonormal)
    var sum = vec3<f32>(0.0);
    for (var i = 0u; i < scene.spp; i++) {
        rng_state = pcg(pixel ^ pcg(scene.first_sample + i + pcg(scene.seed)));
        let s = alias_sample(vec4<f32>(rand(), rand(), rand(), rand()));
        sum += contribution(sh, from_env(s.dir));
        let h_t = sample_vndf(v_t, sh.alpha, rand(), rand());
        sum += contribution(sh, frame * reflect(-v_t, h_t));
        if sh.diffuse {
            let u1 = rand();
            let rr = sqrt(u1);
            let phi = TWO_PI * rand();
            let l_t = vec3<f32>(rr * cos(phi), rr * sin(phi), sqrt(max(0.0, 1.0 - u1)));
            sum += contribution(sh, frame * l_t);
        }
    }
    let prev = select(accum[pixel].rgb, vec3<f32>(0.0), scene.first_sample == 0u);
    accum[pixel] = vec4<f32>(prev + sum, f32(hit.id + 1));
}
