// The forward pass: the track and the cars in their glTF metallic-roughness materials
// (base colour, metallic-roughness and normal textures), lit by the sun (GGX specular and
// Lambert diffuse, with the cascaded shadow map, 3x3 filtered) and by the sky (its table,
// also for reflections), seen through the atmosphere. Car paint has a clear coat over it
// (KHR_materials_clearcoat: a second, smooth GGX lobe on the geometric normal), and a
// light gives off its emission while on. The same entry points draw the transparent pass
// (glass) with blending on.

struct Model {
    model: mat4x4<f32>,
    // Multiplies the vertex colour; its alpha is the draw's opacity (below 1: glass).
    tint: vec4<f32>,
    // x: how much of the material's emission it gives off (a light on: 1).
    glow: vec4<f32>,
};

struct MaterialUniforms {
    base_color: vec4<f32>,
    // x: metallic, y: roughness, z: normal scale.
    params: vec4<f32>,
    // x: the clear coat's strength (0: none), y: its roughness.
    coat: vec4<f32>,
    // rgb: emission when on, 1 as bright as white paint in full sun.
    emissive: vec4<f32>,
};

@group(0) @binding(1) var shadow_map: texture_depth_2d_array;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;
@group(0) @binding(3) var sky_table: texture_2d<f32>;
@group(0) @binding(4) var sky_sampler: sampler;
@group(1) @binding(0) var<uniform> model: Model;
@group(2) @binding(0) var<uniform> material: MaterialUniforms;
@group(2) @binding(1) var base_color_map: texture_2d<f32>;
@group(2) @binding(2) var metallic_roughness_map: texture_2d<f32>;
@group(2) @binding(3) var normal_map: texture_2d<f32>;
@group(2) @binding(4) var material_sampler: sampler;

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) rel: vec3<f32>,
    @location(1) normal: vec3<f32>,
    // rgb: multiplies the base colour; a: the roughness.
    @location(2) color: vec4<f32>,
    @location(3) uv: vec2<f32>,
    @location(4) tangent: vec4<f32>,
};

@vertex
fn vs(
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
    @location(3) uv: vec2<f32>,
    @location(4) tangent: vec4<f32>,
    // The copy's transform (identity for a single one; rotation and even scale only).
    @location(5) i0: vec4<f32>,
    @location(6) i1: vec4<f32>,
    @location(7) i2: vec4<f32>,
    @location(8) i3: vec4<f32>,
) -> VOut {
    let placed = model.model * mat4x4<f32>(i0, i1, i2, i3);
    let world = placed * vec4<f32>(pos, 1.0);
    var out: VOut;
    out.clip = frame.view_proj * world;
    out.rel = world.xyz;
    out.normal = normalize((placed * vec4<f32>(normal, 0.0)).xyz);
    out.color = vec4<f32>(color.rgb * model.tint.rgb, color.a);
    out.uv = uv;
    out.tangent = vec4<f32>(normalize((placed * vec4<f32>(tangent.xyz, 0.0)).xyz), tangent.w);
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

// GGX (Trowbridge-Reitz) distribution, with alpha = roughness squared.
fn ggx(ndh: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let d = ndh * ndh * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

// Smith's height-correlated visibility (the geometry term over 4 n.l n.v).
fn visibility(ndl: f32, ndv: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let gv = ndl * sqrt(ndv * ndv * (1.0 - a2) + a2);
    let gl = ndv * sqrt(ndl * ndl * (1.0 - a2) + a2);
    return 0.5 / max(gv + gl, 1e-5);
}

fn fresnel(f0: vec3<f32>, vdh: f32) -> vec3<f32> {
    return f0 + (vec3<f32>(1.0) - f0) * pow(1.0 - vdh, 5.0);
}

// The sky's radiance towards unit `dir` from the table (the horizon's row below it: the
// table holds the ground seen through the air there).
fn sky_radiance(dir: vec3<f32>) -> vec3<f32> {
    let azimuth = atan2(dir.x, dir.y);
    let elevation = asin(clamp(dir.z, -1.0, 1.0));
    let uv = vec2<f32>(azimuth / (2.0 * PI) + 0.5, elevation_to_v(elevation));
    return textureSampleLevel(sky_table, sky_sampler, uv, 0.0).rgb;
}

@fragment
fn fs(in: VOut) -> @location(0) vec4<f32> {
    let base_tex = textureSample(base_color_map, material_sampler, in.uv);
    let mr_tex = textureSample(metallic_roughness_map, material_sampler, in.uv);
    let normal_tex = textureSample(normal_map, material_sampler, in.uv).xyz * 2.0 - vec3<f32>(1.0);
    let base = material.base_color.rgb * base_tex.rgb * in.color.rgb;
    let metallic = clamp(material.params.x * mr_tex.b, 0.0, 1.0);
    let rough = clamp(material.params.y * mr_tex.g * in.color.a, 0.05, 1.0);
    // The normal map in the surface's frame (tangent, bitangent, normal).
    let geometric = normalize(in.normal);
    let t = normalize(in.tangent.xyz - geometric * dot(geometric, in.tangent.xyz));
    let b = cross(geometric, t) * in.tangent.w;
    let tilt = normal_tex.xy * material.params.z;
    let n = normalize(t * tilt.x + b * tilt.y + geometric * max(normal_tex.z, 1e-3));

    let l = frame.sun.xyz;
    let v = normalize(-in.rel);
    let lit = lit_fraction(in.rel, geometric);
    let ndl = max(dot(n, l), 0.0);
    let ndv = max(dot(n, v), 1e-3);
    let h = normalize(l + v);
    let alpha = rough * rough;
    let f0 = mix(vec3<f32>(0.04), base, metallic);
    let f = fresnel(f0, max(dot(v, h), 0.0));
    let specular = f * ggx(max(dot(n, h), 0.0), alpha) * visibility(ndl, ndv, alpha);
    let diffuse = (vec3<f32>(1.0) - f) * (1.0 - metallic) * base;
    // Sunlight through the air above (a little warmer when the sun is low), scaled so that
    // a white diffuse surface facing it returns `sun`; the sky's light from above, the
    // ground's from below, and the sky mirrored in smooth surfaces.
    let sun = vec3<f32>(1.0, 0.95, 0.88) * frame.sun.w * 0.12;
    let ambient = mix(vec3<f32>(0.12, 0.11, 0.09), vec3<f32>(0.35, 0.45, 0.65), n.z * 0.5 + 0.5) * frame.sun.w * 0.03;
    let r = reflect(-v, n);
    let env_f = f0 + (max(vec3<f32>(1.0 - rough), f0) - f0) * pow(1.0 - ndv, 5.0);
    let env = sky_radiance(r) * env_f * (1.0 - rough) * (1.0 - rough);
    var c = sun * ndl * lit * (diffuse + PI * specular) + ambient * base * (1.0 - metallic) + env;
    // The clear coat: a smooth dielectric layer over the base (on the geometric normal: the
    // lacquer is flat over any flakes), taking its Fresnel share of the light from it.
    let coat = material.coat.x;
    if (coat > 0.0) {
        let cr = clamp(material.coat.y, 0.03, 1.0);
        let ca = cr * cr;
        let cndl = max(dot(geometric, l), 0.0);
        let cndv = max(dot(geometric, v), 1e-3);
        let fv = (0.04 + 0.96 * pow(1.0 - cndv, 5.0)) * coat;
        let fh = fresnel(vec3<f32>(0.04), max(dot(v, h), 0.0)).x * coat;
        let cspec = fh * ggx(max(dot(geometric, h), 0.0), ca) * visibility(cndl, cndv, ca);
        let cenv = sky_radiance(reflect(-v, geometric)) * fv * (1.0 - cr) * (1.0 - cr);
        c = c * (1.0 - fv) + sun * cndl * lit * PI * cspec + cenv;
    }
    c += material.emissive.rgb * model.glow.x * frame.sun.w * 0.12;
    c = aerial(c, length(in.rel), -v);
    var out = finish(c);
    out.a = model.tint.a;
    return out;
}

// The ground beyond the track (scenery's terrain): matte, so only its diffuse part of
// `fs` (sun in shadow and sky light on its base colour, then the air), at a fraction of
// the cost on the many pixels it covers. Its specular and mirrored sky, at a roughness
// near 1, are under a hundredth of it.
@fragment
fn fs_ground(in: VOut) -> @location(0) vec4<f32> {
    let base = material.base_color.rgb
        * textureSample(base_color_map, material_sampler, in.uv).rgb * in.color.rgb;
    let n = normalize(in.normal);
    let lit = lit_fraction(in.rel, n);
    let sun = vec3<f32>(1.0, 0.95, 0.88) * frame.sun.w * 0.12;
    let ambient = mix(vec3<f32>(0.12, 0.11, 0.09), vec3<f32>(0.35, 0.45, 0.65), n.z * 0.5 + 0.5) * frame.sun.w * 0.03;
    var c = (sun * max(dot(n, frame.sun.xyz), 0.0) * lit * 0.96 + ambient) * base;
    c = aerial(c, length(in.rel), -normalize(in.rel));
    return finish(c);
}
