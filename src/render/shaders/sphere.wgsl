// Ray-cast sphere impostors on instanced camera-facing quads.

struct SphereOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) @interpolate(flat) center: vec3<f32>,
    @location(2) @interpolate(flat) radius: f32,
    @location(3) @interpolate(flat) color: vec3<f32>,
};

@vertex
fn vs_sphere(
    @builtin(vertex_index) vi: u32,
    @location(0) center_radius: vec4<f32>,
    @location(1) color: vec4<f32>,
    @location(2) rect: vec4<u32>,
) -> SphereOut {
    var out: SphereOut;
    let c = center_radius.xyz;
    let r = center_radius.w;
    let to_c = c - g.eye.xyz;
    let d = length(to_c);
    out.center = c;
    out.radius = r;
    out.color = color.rgb;
    let in_rect = vec4<f32>(rect);
    if (d <= r * 1.0001) {
        // Eye inside the sphere: drop it (all vertices outside the clip volume).
        out.pos = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        out.world = c;
        return out;
    }
    let fwd = to_c / d;
    let right = normalize(cross(fwd, g.cam_up.xyz));
    let up = cross(right, fwd);
    // The tangent cone of the sphere cuts the plane through its centre (normal to the eye ray)
    // in a circle of radius r d / sqrt(d² − r²); the quad bounds it (+3 % margin for edge AA).
    let s = 1.03 * r * d / sqrt(d * d - r * r);
    // Screen bounding box of that quad, cut to the rectangle outside which the CPU culler
    // proved the sphere hidden; the emitted quad is this screen rectangle, lifted back onto the
    // plane (so the interpolated world position is exact and perspective-correct).
    var lo = vec2<f32>(3.0e38);
    var hi = vec2<f32>(-3.0e38);
    var behind = false;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let ck = vec2<f32>(f32(k & 1u) * 2.0 - 1.0, f32((k >> 1u) & 1u) * 2.0 - 1.0);
        let clip = g.view_proj * vec4<f32>(c + (right * ck.x + up * ck.y) * s, 1.0);
        if (clip.w <= 0.0) {
            behind = true;
        }
        let q = clip_to_pixel(clip);
        lo = min(lo, q);
        hi = max(hi, q);
    }
    let corner = vec2<f32>(f32(vi & 1u), f32((vi >> 1u) & 1u));
    if (behind) {
        // Quad crosses the eye plane: emit it in world space and let the GPU clip it.
        let p = c + (right * (corner.x * 2.0 - 1.0) + up * (corner.y * 2.0 - 1.0)) * s;
        out.world = p;
        out.pos = g.view_proj * vec4<f32>(p, 1.0);
        return out;
    }
    lo = max(lo, max(in_rect.xy, vec2<f32>(0.0)));
    hi = min(hi, min(in_rect.zw, g.viewport.xy));
    if (any(lo >= hi)) {
        out.pos = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        out.world = c;
        return out;
    }
    let px = mix(lo, hi, corner);
    let dir = pixel_ray(px);
    let t = d / dot(dir, fwd); // ray ∩ plane through c normal to fwd
    let p = g.eye.xyz + dir * t;
    out.world = p;
    out.pos = g.view_proj * vec4<f32>(p, 1.0);
    return out;
}

@fragment
fn fs_sphere(in: SphereOut) -> FsOut {
    let rd = normalize(in.world - g.eye.xyz);
    // Ray origin on the quad (near the sphere) for precision.
    let oc = in.world - in.center;
    let b = dot(oc, rd);
    let qc = oc - b * rd;
    let dist = length(qc);
    // Analytic edge coverage for alpha-to-coverage antialiasing (computed before any discard).
    let edge = in.radius - dist;
    let fw = max(fwidth(edge), 1e-20);
    let cov = clamp(edge / fw + 0.5, 0.0, 1.0);
    if (cov <= g.params.w) {
        discard;
    }
    let h = sqrt(max(in.radius * in.radius - dist * dist, 0.0));
    let t = -b - h;
    let hit = in.world + t * rd;
    let n = normalize(hit - in.center);
    var out: FsOut;
    out.color = vec4<f32>(shade(in.color, n, -rd), cov);
    out.depth = depth_of(hit);
    return out;
}
