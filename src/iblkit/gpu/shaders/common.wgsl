// Shared conventions for every iblkit kernel (see docs/architecture.md).
// Cube faces 0..5 = +X, -X, +Y, -Y, +Z, -Z with the Vulkan/D3D major-axis orientation;
// +Y is up; equirect u = 0.5 looks along +X, u = 0.75 along +Z, v = 0 is the zenith.

const PI: f32 = 3.14159265358979;
const TWO_PI: f32 = 6.28318530717959;
const INV_PI: f32 = 0.318309886183791;

// Direction (unnormalised) through face `face` at uv in [0,1]^2 (u = column, v = row, row 0 top).
fn cube_face_dir(face: u32, uv: vec2<f32>) -> vec3<f32> {
    let s = 2.0 * uv.x - 1.0;
    let t = 2.0 * uv.y - 1.0;
    switch face {
        case 0u: { return vec3<f32>(1.0, -t, -s); }
        case 1u: { return vec3<f32>(-1.0, -t, s); }
        case 2u: { return vec3<f32>(s, 1.0, t); }
        case 3u: { return vec3<f32>(s, -1.0, -t); }
        case 4u: { return vec3<f32>(s, -t, 1.0); }
        default: { return vec3<f32>(-s, -t, -1.0); }
    }
}

// Inverse of cube_face_dir: x = face, yz = uv in [0,1]^2.
fn cube_dir_to_face_uv(d: vec3<f32>) -> vec3<f32> {
    let a = abs(d);
    var face: u32;
    var sc: f32;
    var tc: f32;
    var ma: f32;
    if a.x >= a.y && a.x >= a.z {
        ma = a.x;
        if d.x > 0.0 { face = 0u; sc = -d.z; tc = -d.y; } else { face = 1u; sc = d.z; tc = -d.y; }
    } else if a.y >= a.z {
        ma = a.y;
        if d.y > 0.0 { face = 2u; sc = d.x; tc = d.z; } else { face = 3u; sc = d.x; tc = -d.z; }
    } else {
        ma = a.z;
        if d.z > 0.0 { face = 4u; sc = d.x; tc = -d.y; } else { face = 5u; sc = -d.x; tc = -d.y; }
    }
    return vec3<f32>(f32(face), 0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0));
}

// Equirect uv of a direction: u = atan2(z, x)/(2 pi) + 0.5, v = 0.5 - asin(y)/pi.
fn dir_to_equirect_uv(d: vec3<f32>) -> vec2<f32> {
    let n = normalize(d);
    let phi = atan2(n.z, n.x);
    let lat = asin(clamp(n.y, -1.0, 1.0));
    return vec2<f32>(phi / TWO_PI + 0.5, 0.5 - lat / PI);
}

fn equirect_uv_to_dir(uv: vec2<f32>) -> vec3<f32> {
    let phi = (uv.x - 0.5) * TWO_PI;
    let lat = (0.5 - uv.y) * PI;
    let c = cos(lat);
    return vec3<f32>(c * cos(phi), sin(lat), c * sin(phi));
}

// Solid angle of the cube texel (x, y) of a face of size n, exact (area-element integral).
fn cube_texel_solid_angle(x: f32, y: f32, n: f32) -> f32 {
    let inv = 1.0 / n;
    let x0 = 2.0 * x * inv - 1.0;
    let y0 = 2.0 * y * inv - 1.0;
    let x1 = x0 + 2.0 * inv;
    let y1 = y0 + 2.0 * inv;
    return area_element(x0, y0) - area_element(x0, y1) - area_element(x1, y0) + area_element(x1, y1);
}

fn area_element(x: f32, y: f32) -> f32 {
    return atan2(x * y, sqrt(x * x + y * y + 1.0));
}

// Radical inverse in base 2 and the Hammersley point i of n.
fn hammersley(i: u32, n: u32) -> vec2<f32> {
    return vec2<f32>(f32(i) / f32(n), f32(reverseBits(i)) * 2.3283064365386963e-10);
}

// Orthonormal frame around n (tangent, bitangent), stable at the poles.
fn tangent_frame(n: vec3<f32>) -> mat3x3<f32> {
    var up = vec3<f32>(0.0, 1.0, 0.0);
    if abs(n.y) >= 0.999 { up = vec3<f32>(1.0, 0.0, 0.0); }
    let t = normalize(cross(up, n));
    let b = cross(n, t);
    return mat3x3<f32>(t, b, n);
}

// GGX half vector in tangent space (z = normal) for alpha = roughness^2.
fn ggx_sample_half_tangent(xi: vec2<f32>, alpha: f32) -> vec3<f32> {
    let a2 = alpha * alpha;
    let phi = TWO_PI * xi.x;
    let cos_t = sqrt(max(0.0, (1.0 - xi.y) / (1.0 + (a2 - 1.0) * xi.y)));
    let sin_t = sqrt(max(0.0, 1.0 - cos_t * cos_t));
    return vec3<f32>(sin_t * cos(phi), sin_t * sin(phi), cos_t);
}

// GGX normal distribution D(h) for alpha = roughness^2 (finite for alpha > 0).
fn d_ggx(n_dot_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let d = (a2 - 1.0) * n_dot_h * n_dot_h + 1.0;
    return a2 / (PI * d * d);
}

// Linear workgroup index for dispatches split by split_workgroups() on the host.
fn linear_workgroup(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + nwg.x * (wid.y + nwg.y * wid.z);
}
