// The preview scene shared by preview.wgsl (split-sum) and reference.wgsl (Monte Carlo):
// a pinhole camera at (0, 0, cam_z) looking down -Z (+Y up) and a grid of spheres in the
// plane z = 0: `columns` roughness steps r = col / (columns - 1), row 0 dielectric (F0 =
// dielectric_f0, grey albedo), row 1 metal (F0 = metal_f0, no diffuse). Environment lookups
// go through to_env (a rotation about +Y by the yaw). See docs/runtime.md.
//!include common

struct Scene {
    width: u32,
    height: u32,
    columns: u32,
    spp: u32,            // reference: samples in this dispatch
    cam_z: f32,
    tan_half_y: f32,     // tan of half the vertical field of view
    radius: f32,
    spacing: f32,        // between sphere centres along x
    row_gap: f32,        // between the two rows' centres along y
    yaw_sin: f32,
    yaw_cos: f32,
    mip_count: f32,      // prefiltered levels M (split-sum lod = r (M - 1))
    albedo: f32,         // dielectric diffuse albedo (grey)
    dielectric_f0: f32,
    seed: u32,
    first_sample: u32,   // reference: index of this dispatch's first sample
    metal_f0: vec4<f32>,
    slots: vec4<u32>,    // registry indices: skybox, irradiance, prefiltered (cubes), LUT (2-D)
}

@group(0) @binding(0) var<uniform> scene: Scene;

struct Hit {
    id: i32,             // sphere index (row * columns + col), -1 for a miss
    normal: vec3<f32>,
}

struct Material {
    roughness: f32,
    f0: vec3<f32>,
    albedo: vec3<f32>,
}

fn camera_dir(px: vec2<u32>) -> vec3<f32> {
    let aspect = f32(scene.width) / f32(scene.height);
    let sx = (2.0 * (f32(px.x) + 0.5) / f32(scene.width) - 1.0) * aspect * scene.tan_half_y;
    let sy = (1.0 - 2.0 * (f32(px.y) + 0.5) / f32(scene.height)) * scene.tan_half_y;
    return normalize(vec3<f32>(sx, sy, -1.0));
}

fn sphere_center(id: u32) -> vec3<f32> {
    let col = id % scene.columns;
    let row = id / scene.columns;
    let x = (f32(col) - 0.5 * f32(scene.columns - 1u)) * scene.spacing;
    let y = (0.5 - f32(row)) * scene.row_gap;
    return vec3<f32>(x, y, 0.0);
}

// Nearest sphere along origin + t dir (dir normalised), t > 0.
fn trace(origin: vec3<f32>, dir: vec3<f32>) -> Hit {
    var best = 1e30;
    var hit = Hit(-1, vec3<f32>(0.0));
    let r2 = scene.radius * scene.radius;
    for (var id = 0u; id < 2u * scene.columns; id++) {
        let c = sphere_center(id);
        let oc = origin - c;
        let b = dot(oc, dir);
        let disc = b * b - (dot(oc, oc) - r2);
        if disc < 0.0 { continue; }
        let t = -b - sqrt(disc);
        if t > 0.0 && t < best {
            best = t;
            hit = Hit(i32(id), (origin + t * dir - c) / scene.radius);
        }
    }
    if hit.id >= 0 { hit.normal = normalize(hit.normal); }
    return hit;
}

fn material(id: u32) -> Material {
    let col = id % scene.columns;
    let r = f32(col) / f32(max(scene.columns - 1u, 1u));
    if id / scene.columns == 0u {
        return Material(r, vec3<f32>(scene.dielectric_f0), vec3<f32>(scene.albedo));
    }
    return Material(r, scene.metal_f0.rgb, vec3<f32>(0.0));
}

// World direction -> environment direction (rotation about +Y by the yaw) and back.
fn to_env(d: vec3<f32>) -> vec3<f32> {
    let s = scene.yaw_sin;
    let c = scene.yaw_cos;
    return vec3<f32>(c * d.x + s * d.z, d.y, -s * d.x + c * d.z);
}

fn from_env(d: vec3<f32>) -> vec3<f32> {
    let s = scene.yaw_sin;
    let c = scene.yaw_cos;
    return vec3<f32>(c * d.x - s * d.z, d.y, s * d.x + c * d.z);
}
