// The sky pass. `lut` marches view rays through a single-scattering atmosphere (Rayleigh
// and Mie, 16 steps, 4 towards the sun per step) into a small table by direction (azimuth
// across, elevation down, denser near the horizon), once while the sun stands still; `fs`
// draws the sky behind everything from the table and adds the sun's disc.

struct SkyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) ndc: vec2<f32>,
};

@vertex
fn vs(@builtin(vertex_index) i: u32) -> SkyOut {
    let p = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: SkyOut;
    out.clip = vec4<f32>(p, 0.0, 1.0);
    out.ndc = p;
    return out;
}

fn optical_depth_to_sun(p: vec3<f32>) -> vec2<f32> {
    let len = ray_sphere(p, frame.sun.xyz, ATMOSPHERE_R);
    let step = len / 4.0;
    var depth = vec2<f32>(0.0);
    for (var k = 0; k < 4; k++) {
        let q = p + frame.sun.xyz * (f32(k) + 0.5) * step;
        let h = max(length(q) - EARTH_R, 0.0);
        depth += vec2<f32>(exp(-h / H_R), exp(-h / H_M)) * step;
    }
    return depth;
}

fn sky(dir: vec3<f32>) -> vec3<f32> {
    let height = max(frame.params.x, 1.0);
    let origin = vec3<f32>(0.0, 0.0, EARTH_R + height);
    var far = ray_sphere(origin, dir, ATMOSPHERE_R);
    // Below the horizon the ray meets the ground: stop there. (Near the camera the ground
    // is flat to well within a metre; the sphere's own formula loses everything to f32
    // cancellation at 6 360 km.)
    var ground = false;
    if (dir.z < -1e-3) {
        far = min(far, height / -dir.z);
        ground = true;
    }
    let step = far / 16.0;
    var depth = vec2<f32>(0.0);
    var sum_r = vec3<f32>(0.0);
    var sum_m = vec3<f32>(0.0);
    for (var k = 0; k < 16; k++) {
        let p = origin + dir * (f32(k) + 0.5) * step;
        let h = max(length(p) - EARTH_R, 0.0);
        let density = vec2<f32>(exp(-h / H_R), exp(-h / H_M)) * step;
        depth += density;
        let light = optical_depth_to_sun(p);
        let tau = BETA_R * (depth.x + light.x) + vec3<f32>(1.1 * BETA_M * (depth.y + light.y));
        let attenuation = exp(-tau);
        sum_r += density.x * attenuation;
        sum_m += density.y * attenuation;
    }
    let mu = dot(dir, frame.sun.xyz);
    var color = frame.sun.w * (sum_r * BETA_R * phase_rayleigh(mu) + sum_m * BETA_M * phase_mie(mu));
    // Where the ray meets the ground (beyond the track's own meshes): grassland in the sun,
    // seen through the air in front of it.
    if (ground) {
        let tau = BETA_R * depth.x + vec3<f32>(1.1 * BETA_M * depth.y);
        let albedo = vec3<f32>(0.16, 0.3, 0.09);
        color += albedo * frame.sun.w * (0.12 * max(frame.sun.z, 0.0) + 0.02) * exp(-tau);
    }
    return color;
}

@group(0) @binding(1) var sky_table: texture_2d<f32>;
@group(0) @binding(2) var sky_sampler: sampler;

fn v_to_elevation(v: f32) -> f32 {
    let y = (0.5 - v) * 2.0;
    return sign(y) * y * y * 0.5 * PI;
}

// One texel of the table: the sky's radiance (HDR, before exposure) for its direction.
@fragment
fn lut(in: SkyOut) -> @location(0) vec4<f32> {
    let uv = vec2<f32>(in.ndc.x * 0.5 + 0.5, 0.5 - in.ndc.y * 0.5);
    let azimuth = (uv.x - 0.5) * 2.0 * PI;
    let elevation = v_to_elevation(uv.y);
    let dir = vec3<f32>(cos(elevation) * sin(azimuth), cos(elevation) * cos(azimuth), sin(elevation));
    return vec4<f32>(sky(dir), 1.0);
}

@fragment
fn fs(in: SkyOut) -> @location(0) vec4<f32> {
    let far = frame.inv_view_proj * vec4<f32>(in.ndc, 0.0001, 1.0);
    let dir = normalize(far.xyz / far.w);
    let azimuth = atan2(dir.x, dir.y);
    let elevation = asin(clamp(dir.z, -1.0, 1.0));
    let uv = vec2<f32>(azimuth / (2.0 * PI) + 0.5, elevation_to_v(elevation));
    var color = textureSampleLevel(sky_table, sky_sampler, uv, 0.0).rgb;
    // The sun's disc (0.53 degrees), too small for the table.
    let mu = dot(dir, frame.sun.xyz);
    if (mu > 0.99996) {
        color += frame.sun.w * 20.0 * vec3<f32>(1.0, 0.9, 0.75) * smoothstep(0.99996, 0.99999, mu);
    }
    return finish(color);
}
