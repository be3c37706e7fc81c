// The participant's view (an experiment's condition): the scene drawn into a texture is
// shown with the detection task's stimulus in it, then blurred, its contrast lowered and
// its visual field restricted, all by degrees of visual angle for the screen the experiment
// states. The picture it reads is `latency_frames` old (the renderer keeps a ring).

struct Impair {
    // Picture width and height (px), screen width (cm), eye to screen (cm).
    size: vec4<f32>,
    // Clear field radius (deg, 0: all), fade beyond it (deg), blur sigma (px), contrast kept.
    field: vec4<f32>,
    // Stimulus centre (px from the top left), radius (px), shown (1) or not (0).
    stimulus: vec4<f32>,
    // 1 when the picture holds linear colour (an sRGB texture), 0 when display-encoded.
    extra: vec4<f32>,
};

@group(0) @binding(0) var<uniform> u: Impair;
@group(0) @binding(1) var picture: texture_2d<f32>;
@group(0) @binding(2) var linear_sampler: sampler;

struct ImpairOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs(@builtin(vertex_index) i: u32) -> ImpairOut {
    let p = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: ImpairOut;
    out.clip = vec4<f32>(p, 0.0, 1.0);
    out.uv = vec2<f32>(p.x * 0.5 + 0.5, 0.5 - p.y * 0.5);
    return out;
}

// The scene at `uv` with the stimulus in it (a red disc: it is blurred and hidden by the
// field like anything else on the screen).
fn scene(uv: vec2<f32>) -> vec3<f32> {
    let c = textureSampleLevel(picture, linear_sampler, uv, 0.0).rgb;
    let px = uv * u.size.xy;
    let inside = u.stimulus.w > 0.5 && distance(px, u.stimulus.xy) < u.stimulus.z;
    return select(c, vec3<f32>(1.0, 0.0, 0.0), inside);
}

@fragment
fn fs(in: ImpairOut) -> @location(0) vec4<f32> {
    let texel = 1.0 / u.size.xy;
    let sigma = u.field.z;
    var c = vec3<f32>(0.0);
    if (sigma > 0.05) {
        // A 5 x 5 Gaussian, its taps spread to reach two sigmas either way.
        var weights = 0.0;
        let spacing = max(sigma, 0.5);
        for (var j = -2; j <= 2; j++) {
            for (var i = -2; i <= 2; i++) {
                let o = vec2<f32>(f32(i), f32(j)) * spacing;
                let w = exp(-dot(o, o) / (2.0 * sigma * sigma));
                c += scene(in.uv + o * texel) * w;
                weights += w;
            }
        }
        c /= weights;
    } else {
        c = scene(in.uv);
    }
    // Contrast towards mid-grey, in display terms.
    let contrast = u.field.w;
    if (contrast < 1.0) {
        var shown = c;
        if (u.extra.x > 0.5) {
            shown = pow(max(c, vec3<f32>(0.0)), vec3<f32>(1.0 / 2.2));
        }
        shown = mix(vec3<f32>(0.5), shown, contrast);
        c = select(shown, pow(max(shown, vec3<f32>(0.0)), vec3<f32>(2.2)), u.extra.x > 0.5);
    }
    // The visual field: clear to `field` degrees from the centre, black `fade` degrees on.
    let field = u.field.x;
    if (field > 0.0) {
        let r_cm = distance(in.uv * u.size.xy, u.size.xy * 0.5) / u.size.x * u.size.z;
        let deg = degrees(atan(r_cm / max(u.size.w, 1.0)));
        c *= 1.0 - smoothstep(field, field + u.field.y, deg);
    }
    return vec4<f32>(c, 1.0);
}
