// The sky pass: a full-screen triangle; each pixel marches its view ray through a
// single-scattering atmosphere (Rayleigh and Mie, 16 steps, 4 towards the sun per step)
// and adds the sun's disc. Drawn first, behind everything.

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
        let h = length(q) - EARTH_R;
        depth += vec2<f32>(exp(-h / H_R), exp(-h / H_M)) * step;
    }
    return depth;
}

fn sky(dir: vec3<f32>) -> vec3<f32> {
    let origin = vec3<f32>(0.0, 0.0, EARTH_R + max(frame.params.x, 1.0));
    let len = ray_sphere(origin, dir, ATMOSPHERE_R);
    // Below the horizon the ray meets the ground: stop there.
    let ground = ray_sphere(origin, dir, EARTH_R);
    var far = len;
    if (dir.z < 0.0 && ground > 0.0) {
        far = min(len, -dot(origin, dir) - sqrt(max(dot(origin, dir) * dot(origin, dir) - dot(origin, origin) + EARTH_R * EARTH_R, 0.0)));
    }
    let step = far / 16.0;
    var depth = vec2<f32>(0.0);
    var sum_r = vec3<f32>(0.0);
    var sum_m = vec3<f32>(0.0);
    for (var k = 0; k < 16; k++) {
        let p = origin + dir * (f32(k) + 0.5) * step;
        let h = length(p) - EARTH_R;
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
    // The sun's disc (0.53 degrees), seen through the air in front of it.
    if (mu > 0.99996) {
        let tau = BETA_R * depth.x + vec3<f32>(1.1 * BETA_M * depth.y);
        color += frame.sun.w * 20.0 * exp(-tau);
    }
    return color;
}

@fragment
fn fs(in: SkyOut) -> @location(0) vec4<f32> {
    let far = frame.inv_view_proj * vec4<f32>(in.ndc, 0.0001, 1.0);
    let dir = normalize(far.xyz / far.w);
    return finish(sky(dir));
}
