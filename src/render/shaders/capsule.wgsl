// Ray-cast capsule impostors (links, box edges) on instanced view-facing quads.

struct CapsuleOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) @interpolate(flat) a: vec3<f32>,
    @location(2) @interpolate(flat) b: vec3<f32>,
    @location(3) @interpolate(flat) radius: f32,
    @location(4) @interpolate(flat) color: vec3<f32>,
};

@vertex
fn vs_capsule(
    @builtin(vertex_index) vi: u32,
    @location(0) a_radius: vec4<f32>,
    @location(1) b_pad: vec4<f32>,
    @location(2) color: vec4<f32>,
    @location(3) rect: vec4<u32>,
) -> CapsuleOut {
    var out: CapsuleOut;
    let a = a_radius.xyz;
    let b = b_pad.xyz;
    let r = a_radius.w;
    let m = 0.5 * (a + b);
    let to_m = m - g.eye.xyz;
    let d = length(to_m);
    let v = to_m / d;
    let axis = b - a;
    let along = dot(axis, v);
    let ap = axis - along * v; // axis projected on the plane through m normal to the eye ray
    let lp = length(ap);
    var u = normalize(cross(v, g.cam_up.xyz));
    if (lp > 1e-6 * (length(axis) + r)) {
        u = ap / lp;
    }
    let side = cross(v, u);
    // Every capsule point is at least `nearest` from the eye along v; projected from the eye
    // onto the plane, its lateral offset from m grows at most by d / nearest.
    let nearest = d - 0.5 * abs(along) - r;
    if (nearest <= 1e-4 * d) {
        out.pos = vec4<f32>(2.0, 2.0, 2.0, 1.0); // eye (almost) inside: drop
        out.world = m;
    } else {
        let k = 1.01 * d / nearest;
        let eu = u * ((0.5 * lp + r) * k);
        let es = side * (r * k);
        // Screen projection of the oriented quad; if the part of its bounding box inside the
        // culler's visibility rectangle is smaller than the quad itself, emit that instead.
        var q: array<vec2<f32>, 4>;
        var behind = false;
        var lo = vec2<f32>(3.0e38);
        var hi = vec2<f32>(-3.0e38);
        for (var j = 0u; j < 4u; j = j + 1u) {
            let cj = vec2<f32>(f32(j & 1u) * 2.0 - 1.0, f32((j >> 1u) & 1u) * 2.0 - 1.0);
            let clip = g.view_proj * vec4<f32>(m + eu * cj.x + es * cj.y, 1.0);
            behind = behind || clip.w <= 0.0;
            q[j] = clip_to_pixel(clip);
            lo = min(lo, q[j]);
            hi = max(hi, q[j]);
        }
        let in_rect = vec4<f32>(rect);
        lo = max(lo, max(in_rect.xy, vec2<f32>(0.0)));
        hi = min(hi, min(in_rect.zw, g.viewport.xy));
        let corner = vec2<f32>(f32(vi & 1u), f32((vi >> 1u) & 1u));
        // Quad area (vertices 0, 1, 3, 2 in order).
        let e1 = q[1] - q[0];
        let e2 = q[2] - q[0];
        let quad_area = abs(e1.x * e2.y - e1.y * e2.x);
        let box = max(hi - lo, vec2<f32>(0.0));
        if (behind || box.x * box.y >= quad_area) {
            let w = m + eu * (corner.x * 2.0 - 1.0) + es * (corner.y * 2.0 - 1.0);
            out.world = w;
            out.pos = g.view_proj * vec4<f32>(w, 1.0);
        } else if (any(lo >= hi)) {
            out.pos = vec4<f32>(2.0, 2.0, 2.0, 1.0);
            out.world = m;
        } else {
            let dir = pixel_ray(mix(lo, hi, corner));
            let w = g.eye.xyz + dir * (d / dot(dir, v));
            out.world = w;
            out.pos = g.view_proj * vec4<f32>(w, 1.0);
        }
    }
    out.a = a;
    out.b = b;
    out.radius = r;
    out.color = color.rgb;
    return out;
}

// Ray–capsule (line) intersection after Inigo Quilez: (t of the entry point, 1 if hit else 0).
// t may be negative: the ray origin is on the quad, which may cut through the capsule.
fn capsule_hit(ro: vec3<f32>, rd: vec3<f32>, pa: vec3<f32>, pb: vec3<f32>, ra: f32) -> vec2<f32> {
    let ba = pb - pa;
    let oa = ro - pa;
    let baba = dot(ba, ba);
    let bard = dot(ba, rd);
    let baoa = dot(ba, oa);
    let rdoa = dot(rd, oa);
    let oaoa = dot(oa, oa);
    let qa = baba - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * oaoa - baoa * baoa - ra * ra * baba;
    let h = qb * qb - qa * qc;
    if (h >= 0.0 && qa > 1e-30) {
        let t = (-qb - sqrt(h)) / qa;
        let y = baoa + t * bard;
        if (y > 0.0 && y < baba) {
            return vec2<f32>(t, 1.0);
        }
    }
    // Caps (also handles a degenerate, zero-length axis).
    var best = 0.0;
    var found = 0.0;
    for (var k = 0; k < 2; k = k + 1) {
        var oc = oa;
        if (k == 1) {
            oc = ro - pb;
        }
        let b2 = dot(rd, oc);
        let c2 = dot(oc, oc) - ra * ra;
        let h2 = b2 * b2 - c2;
        if (h2 > 0.0) {
            let t2 = -b2 - sqrt(h2);
            if (found == 0.0 || t2 < best) {
                best = t2;
                found = 1.0;
            }
        }
    }
    return vec2<f32>(best, found);
}

@fragment
fn fs_capsule(in: CapsuleOut) -> FsOut {
    let rd = normalize(in.world - g.eye.xyz);
    // Ray origin on the quad (close to the capsule) for precision.
    let ro = in.world;
    let th = capsule_hit(ro, rd, in.a, in.b, in.radius);
    if (th.y == 0.0) {
        discard;
    }
    let t = th.x;
    let hit = ro + t * rd;
    let ba = in.b - in.a;
    let pa = hit - in.a;
    let k = clamp(dot(pa, ba) / max(dot(ba, ba), 1e-30), 0.0, 1.0);
    let n = normalize(pa - k * ba);
    var out: FsOut;
    out.color = vec4<f32>(shade(in.color, n, -rd), 1.0);
    out.depth = depth_of(hit);
    return out;
}
