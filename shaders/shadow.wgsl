// The shadow pass: depth only, from the sun, once per cascade (the cascade's matrix comes
// in the per-draw uniform's second slot).

struct Model {
    model: mat4x4<f32>,
    tint: vec4<f32>,
    glow: vec4<f32>,
};

struct Cascade {
    light_view_proj: mat4x4<f32>,
};

@group(0) @binding(0) var<uniform> cascade: Cascade;
@group(1) @binding(0) var<uniform> model: Model;

@vertex
fn vs(
    @location(0) pos: vec3<f32>,
    // The copy's transform (identity for a single one).
    @location(5) i0: vec4<f32>,
    @location(6) i1: vec4<f32>,
    @location(7) i2: vec4<f32>,
    @location(8) i3: vec4<f32>,
) -> @builtin(position) vec4<f32> {
    let copy = mat4x4<f32>(i0, i1, i2, i3);
    return cascade.light_view_proj * model.model * copy * vec4<f32>(pos, 1.0);
}
