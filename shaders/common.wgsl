// Shared by every pass: the frame's uniforms and the atmosphere (seed 4.5.2: extinction and
// in-scattering of Rayleigh and Mie scattering). Positions reaching the GPU are relative to
// the camera, so f32 stays precise anywhere in the world.

struct Frame {
    // Camera-relative world (z up) to clip space, reversed depth.
    view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    // The sun's view of each shadow cascade, camera-relative world to its clip space.
    light_view_proj: array<mat4x4<f32>, 2>,
    // xyz: unit vector towards the sun; w: sun intensity.
    sun: vec4<f32>,
    // x: camera altitude above the ground datum, m; y: where cascade 1 takes over, m;
    // z: 1 when the surface wants the shader's own sRGB encoding; w: exposure.
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;

const PI: f32 = 3.14159265;
// Rayleigh scattering at sea level, 1/m (red, green, blue), and its scale height.
const BETA_R: vec3<f32> = vec3<f32>(5.8e-6, 13.5e-6, 33.1e-6);
const H_R: f32 = 8000.0;
// Mie scattering, 1/m (extinction is 1.1x), scale height and anisotropy.
const BETA_M: f32 = 21e-6;
const H_M: f32 = 1200.0;
const G_M: f32 = 0.76;
const EARTH_R: f32 = 6360e3;
const ATMOSPHERE_R: f32 = 6420e3;

fn phase_rayleigh(mu: f32) -> f32 {
    return 3.0 / (16.0 * PI) * (1.0 + mu * mu);
}

fn phase_mie(mu: f32) -> f32 {
    let g2 = G_M * G_M;
    return 3.0 / (8.0 * PI) * ((1.0 - g2) * (1.0 + mu * mu))
        / ((2.0 + g2) * pow(1.0 + g2 - 2.0 * G_M * mu, 1.5));
}

// Distance from `origin` (m from the planet's centre) along unit `dir` to the sphere of
// radius `r`, or -1 when the ray misses it.
fn ray_sphere(origin: vec3<f32>, dir: vec3<f32>, r: f32) -> f32 {
    let b = dot(origin, dir);
    let c = dot(origin, origin) - r * r;
    let d = b * b - c;
    if (d < 0.0) {
        return -1.0;
    }
    return -b + sqrt(d);
}

// The scene seen through `dist` metres of air along unit `dir`: the seed's extinction
// (Beer-Lambert) and in-scattering of sunlight, with the density at the camera.
fn aerial(color: vec3<f32>, dist: f32, dir: vec3<f32>) -> vec3<f32> {
    let h = max(frame.params.x, 0.0);
    let rho_r = exp(-h / H_R);
    let rho_m = exp(-h / H_M);
    let beta_r = BETA_R * rho_r;
    let beta_m = BETA_M * rho_m;
    let extinction = exp(-(beta_r + vec3<f32>(1.1 * beta_m)) * dist);
    let mu = dot(dir, frame.sun.xyz);
    let scatter = beta_r * phase_rayleigh(mu) + vec3<f32>(beta_m * phase_mie(mu));
    let inscatter = frame.sun.w * scatter / (beta_r + vec3<f32>(1.1 * beta_m))
        * (vec3<f32>(1.0) - extinction);
    return color * extinction + inscatter;
}

// Elevation to the table's v: the square root spends half the rows within 14 degrees of
// the horizon, where the colour changes fastest.
fn elevation_to_v(e: f32) -> f32 {
    let x = clamp(e / (0.5 * PI), -1.0, 1.0);
    return 0.5 - 0.5 * sign(x) * sqrt(abs(x));
}

// Exposure and a filmic curve, then sRGB when the surface does not encode it.
fn finish(hdr: vec3<f32>) -> vec4<f32> {
    var c = vec3<f32>(1.0) - exp(-hdr * frame.params.w);
    if (frame.params.z > 0.5) {
        c = pow(c, vec3<f32>(1.0 / 2.2));
    }
    return vec4<f32>(c, 1.0);
}
