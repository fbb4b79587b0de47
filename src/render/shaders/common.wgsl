// Shared declarations (prepended to sphere.wgsl and capsule.wgsl).

struct Globals {
    view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    // xy: target size in pixels
    viewport: vec4<f32>,
    // xyz: eye position (world)
    eye: vec4<f32>,
    // xyz: camera up vector (world)
    cam_up: vec4<f32>,
    // xyz: unit vector towards the light (world), w: ambient fraction
    light: vec4<f32>,
    // x: unused, y: specular strength, z: unused, w: edge coverage below which a fragment is dropped (0 with MSAA,
    // where alpha-to-coverage takes the partial ones; 0.5 with one sample)
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

// Set per pipeline: the target is sRGB (colours are converted to linear). A constant rather than
// a uniform so that the conversion's pow() is compiled out where it is not needed: a software
// rasterizer may evaluate both sides of a uniform branch.
override SRGB_TARGET: bool = false;

// x^64 (the specular exponent, `SHININESS` on the Rust side) by six squarings: a software
// rasterizer spends far more on pow() (exp2 and log2) than on the rest of the shading.
fn pow64(x: f32) -> f32 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let x16 = x8 * x8;
    let x32 = x16 * x16;
    return x32 * x32;
}

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - vec3<f32>(0.055);
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

// Lambert + ambient + a little Blinn-Phong specular. `base` is the (sRGB-encoded) colour,
// the result is what should be written to the target.
fn shade(base: vec3<f32>, n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let l = g.light.xyz;
    let amb = g.light.w;
    let diff = max(dot(n, l), 0.0);
    let hv = normalize(l + v);
    let spec = g.params.y * pow64(max(dot(n, hv), 0.0));
    let c = clamp(base * (amb + (1.0 - amb) * diff) + vec3<f32>(spec), vec3<f32>(0.0), vec3<f32>(1.0));
    if (SRGB_TARGET) {
        return srgb_to_linear(c);
    }
    return c;
}

fn depth_of(p: vec3<f32>) -> f32 {
    let clip = g.view_proj * vec4<f32>(p, 1.0);
    return clamp(clip.z / clip.w, 0.0, 1.0);
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

// Pixel coordinates (origin top-left, y down) of a clip-space position.
fn clip_to_pixel(clip: vec4<f32>) -> vec2<f32> {
    let ndc = clip.xy / clip.w;
    return vec2<f32>(0.5 * ndc.x + 0.5, 0.5 - 0.5 * ndc.y) * g.viewport.xy;
}

// Unit direction of the eye ray through pixel position `px`.
fn pixel_ray(px: vec2<f32>) -> vec3<f32> {
    let ndc = vec2<f32>(px.x / g.viewport.x * 2.0 - 1.0, 1.0 - px.y / g.viewport.y * 2.0);
    let p = g.inv_view_proj * vec4<f32>(ndc, 0.5, 1.0);
    return normalize(p.xyz / p.w - g.eye.xyz);
}
