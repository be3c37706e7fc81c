// The forward pass: the track and the cars, lit by the sun (with the cascaded shadow map,
// 3x3 filtered) and the sky, seen through the atmosphere. The same entry points draw the
// transparent pass (glass) with blending on.

struct Model {
    model: mat4x4<f32>,
    // Multiplies the vertex colour; its alpha is the draw's opacity (below 1: glass).
    tint: vec4<f32>,
};

@group(0) @binding(1) var shadow_map: texture_depth_2d_array;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;
@group(1) @binding(0) var<uniform> model: Model;

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) rel: vec3<f32>,
    @location(1) normal: vec3<f32>,
    // rgb: base colour; a: roughness.
    @location(2) color: vec4<f32>,
};

@vertex
fn vs(
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
) -> VOut {
    let world = model.model * vec4<f32>(pos, 1.0);
    var out: VOut;
    out.clip = frame.view_proj * world;
    out.rel = world.xyz;
    out.normal = normalize((model.model * vec4<f32>(normal, 0.0)).xyz);
    out.color = vec4<f32>(color.rgb * model.tint.rgb, color.a);
    return out;
}

// Depth bias of the comparison, in the cascade's depth units (its range is 1200 m: 1e-4 is
// 12 cm). Raising it lifts acne and detaches contact shadows.
const SHADOW_BIAS: f32 = 1e-4;

fn lit_fraction(rel: vec3<f32>, n: vec3<f32>) -> f32 {
    let dist = length(rel);
    var layer = 0;
    if (dist > frame.params.y) {
        layer = 1;
    }
    // Pushed off the surface along its normal, more in the coarse cascade.
    let offset = n * (0.05 + 0.25 * f32(layer));
    let p = frame.light_view_proj[layer] * vec4<f32>(rel + offset, 1.0);
    let uv = p.xy * vec2<f32>(0.5, -0.5) + vec2<f32>(0.5);
    if (any(uv < vec2<f32>(0.0)) || any(uv > vec2<f32>(1.0)) || p.z > 1.0 || p.z < 0.0) {
        return 1.0;
    }
    let texel = 1.0 / f32(textureDimensions(shadow_map).x);
    var sum = 0.0;
    for (var y = -1; y <= 1; y++) {
        for (var x = -1; x <= 1; x++) {
            sum += textureSampleCompareLevel(
                shadow_map, shadow_sampler, uv + vec2<f32>(f32(x), f32(y)) * texel, layer, p.z - SHADOW_BIAS);
        }
    }
    return sum / 9.0;
}

@fragment
fn fs(in: VOut) -> @location(0) vec4<f32> {
    let n = normalize(in.normal);
    let l = frame.sun.xyz;
    let v = normalize(-in.rel);
    let lit = lit_fraction(in.rel, n);
    let rough = clamp(in.color.a, 0.05, 1.0);
    let ndl = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    let shine = (1.0 - rough) * pow(max(dot(n, h), 0.0), mix(128.0, 8.0, rough));
    // Sunlight through the air above (a little warmer when the sun is low), and the sky's
    // light from above, the ground's from below.
    let sun = vec3<f32>(1.0, 0.95, 0.88) * frame.sun.w * 0.12;
    let sky = mix(vec3<f32>(0.12, 0.11, 0.09), vec3<f32>(0.35, 0.45, 0.65), n.z * 0.5 + 0.5) * frame.sun.w * 0.03;
    let base = in.color.rgb;
    var c = base * (sky + sun * ndl * lit) + sun * shine * lit * 0.5;
    c = aerial(c, length(in.rel), -v);
    var out = finish(c);
    out.a = model.tint.a;
    return out;
}
