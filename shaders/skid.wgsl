// Skid marks: dark strips over the road (the vertices camera-relative, each with its
// opacity: how hard the tyre slid, and how far the mark has faded), blended over it.

struct Skid {
    view_proj: mat4x4<f32>,
    // Rubber's colour (in the target's colour space) and its most opacity.
    colour: vec4<f32>,
}

@group(0) @binding(0) var<uniform> skid: Skid;

struct Out {
    @builtin(position) clip: vec4<f32>,
    @location(0) alpha: f32,
}

@vertex
fn vs(@location(0) position: vec3<f32>, @location(1) alpha: f32) -> Out {
    var out: Out;
    out.clip = skid.view_proj * vec4<f32>(position, 1.0);
    out.alpha = alpha;
    return out;
}

@fragment
fn fs(in: Out) -> @location(0) vec4<f32> {
    return vec4<f32>(skid.colour.rgb, skid.colour.a * in.alpha);
}
