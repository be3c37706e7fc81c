// Tyre smoke and dust: soft discs facing the camera (the vertices camera-relative, each
// with its place in its disc and its colour and opacity), blended over the scene, lit by
// the sun and the sky as a matte surface facing the sun would be.

struct Smoke {
    view_proj: mat4x4<f32>,
    // rgb: how bright the light makes a white puff (in the target's colour space).
    light: vec4<f32>,
}

@group(0) @binding(0) var<uniform> smoke: Smoke;

struct Out {
    @builtin(position) clip: vec4<f32>,
    @location(0) corner: vec2<f32>,
    @location(1) colour: vec4<f32>,
}

@vertex
fn vs(@location(0) position: vec3<f32>, @location(1) corner: vec2<f32>, @location(2) colour: vec4<f32>) -> Out {
    var out: Out;
    out.clip = smoke.view_proj * vec4<f32>(position, 1.0);
    out.corner = corner;
    out.colour = colour;
    return out;
}

@fragment
fn fs(in: Out) -> @location(0) vec4<f32> {
    // Densest at the middle, fading to nothing at the disc's edge.
    let r = length(in.corner);
    let density = 1.0 - smoothstep(0.2, 1.0, r);
    return vec4<f32>(in.colour.rgb * smoke.light.rgb, in.colour.a * density);
}
