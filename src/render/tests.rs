//! Rendering tests. They run on whatever adapter exists (lavapipe on a machine without GPU)
//! and fail — with the message of `RenderError::NoAdapter` — if there is none.

use std::sync::{Mutex, MutexGuard, OnceLock};

use super::*;

const W: u32 = 200;
const H: u32 = 150;
const BG: [f32; 4] = [26.0 / 255.0, 51.0 / 255.0, 77.0 / 255.0, 1.0];
const BG_U8: [u8; 4] = [26, 51, 77, 255];

fn renderer() -> MutexGuard<'static, Renderer> {
    static R: OnceLock<Result<Mutex<Renderer>, String>> = OnceLock::new();
    match R.get_or_init(|| {
        Renderer::new_headless()
            .map(Mutex::new)
            .map_err(|e| e.to_string())
    }) {
        Ok(m) => m.lock().unwrap_or_else(|p| p.into_inner()),
        Err(e) => panic!("cannot create the headless renderer: {e}"),
    }
}

/// Looking along −x from (1, 0, 0): +y is screen right, +z screen up.
fn camera() -> Camera {
    Camera {
        target: [0.0; 3],
        distance: 1.0,
        yaw: 0.0,
        pitch: 0.0,
        fov_y: 40f32.to_radians(),
    }
}

fn frame<'a>(spheres: &'a [Sphere], links: &'a [Link]) -> Frame<'a> {
    Frame {
        spheres,
        links,
        box_lo: [-0.5; 3],
        box_hi: [0.5; 3],
        camera: camera(),
        colormap: ColorMap::Viridis,
        range: (0.0, 1.0),
        slab: None,
        colorbar: None,
        background: BG,
        draw_box: false,
    }
}

fn sphere(center: [f32; 3], radius: f32, value: f32) -> Sphere {
    Sphere {
        center,
        radius,
        value,
    }
}

fn render(r: &mut Renderer, f: &Frame, culling: bool) -> image::RgbaImage {
    r.set_occlusion_culling(culling);
    r.render_rgba(f, W, H)
        .unwrap_or_else(|e| panic!("render failed: {e}"))
}

fn px(img: &image::RgbaImage, x: u32, y: u32) -> [u8; 4] {
    img.get_pixel(x, y).0
}

/// Expected colour of a surface facing the eye with base colour `c`.
fn facing(c: [u8; 3]) -> [f32; 3] {
    let (f, spec) = facing_shading();
    c.map(|v| (v as f32 / 255.0 * f + spec).min(1.0) * 255.0)
}

fn assert_close(got: [u8; 4], want: [f32; 3], tol: f32, what: &str) {
    for k in 0..3 {
        assert!(
            (got[k] as f32 - want[k]).abs() <= tol,
            "{what}: got {got:?}, want ≈ {want:?} (±{tol})"
        );
    }
}

/// Which of the colours `a`, `b` the pixel's chromaticity is closer to (shading-independent).
fn closer_to_a(p: [u8; 4], a: [u8; 3], b: [u8; 3]) -> bool {
    let norm = |c: [f32; 3]| {
        let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().max(1e-6);
        c.map(|v| v / n)
    };
    let p = norm([p[0] as f32, p[1] as f32, p[2] as f32]);
    let a = norm(a.map(|v| v as f32));
    let b = norm(b.map(|v| v as f32));
    let d = |x: [f32; 3]| (0..3).map(|k| (x[k] - p[k]).powi(2)).sum::<f32>();
    d(a) < d(b)
}

#[test]
fn no_adapter_message_is_clear() {
    let msg = RenderError::NoAdapter("none".into()).to_string();
    assert!(msg.contains("mesa-vulkan-drivers"), "{msg}");
}

#[test]
fn single_sphere_centre_colour_and_background_corners() {
    let mut r = renderer();
    let s = [sphere([0.0, 0.0, 0.0], 0.1, 0.3)];
    let img = render(&mut r, &frame(&s, &[]), true);
    let base = ColorMap::Viridis.sample(0.3);
    assert_close(px(&img, W / 2, H / 2), facing(base), 4.0, "sphere centre");
    for (x, y) in [(0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1)] {
        assert_eq!(px(&img, x, y), BG_U8, "corner ({x}, {y})");
    }
    // The silhouette has the right size: radius 0.1 at distance 1 → ≈ tan⁻¹(0.1) of the fov.
    let f = 0.5 * H as f32 / (20f32.to_radians()).tan();
    let rpx = (0.1f32 / (1.0f32 - 0.01).sqrt()) * f;
    let inside = (W as f32 / 2.0 + rpx - 2.0) as u32;
    let outside = (W as f32 / 2.0 + rpx + 2.0) as u32;
    assert_ne!(px(&img, inside, H / 2), BG_U8, "just inside the silhouette");
    assert_eq!(
        px(&img, outside, H / 2),
        BG_U8,
        "just outside the silhouette"
    );
}

#[test]
fn nearer_sphere_hides_farther_in_any_draw_order() {
    let mut r = renderer();
    let near = sphere([0.3, 0.0, 0.0], 0.1, 0.0);
    let far = sphere([-0.3, 0.0, 0.0], 0.1, 1.0);
    let (cn, cf) = (ColorMap::Viridis.sample(0.0), ColorMap::Viridis.sample(1.0));
    for culling in [false, true] {
        // The far sphere alone is visible (so the test below can fail).
        let img = render(&mut r, &frame(&[far], &[]), culling);
        assert_close(px(&img, W / 2, H / 2), facing(cf), 4.0, "far sphere alone");
        for order in [[near, far], [far, near]] {
            let img = render(&mut r, &frame(&order, &[]), culling);
            assert_close(
                px(&img, W / 2, H / 2),
                facing(cn),
                4.0,
                &format!("culling {culling}"),
            );
        }
    }
}

#[test]
fn intersecting_spheres_have_the_correct_intersection_curve() {
    let mut r = renderer();
    // Equal radii side by side (A left = −y, B right = +y): the intersection is the plane y = 0,
    // i.e. the middle column. A is slightly nearer; with quad depth instead of exact per-pixel
    // depth one of the draw orders would show the same sphere on both sides.
    let a = sphere([0.0, -0.05, 0.0], 0.1, 0.0);
    let b = sphere([0.0, 0.05, 0.0], 0.1, 1.0);
    let (ca, cb) = (ColorMap::Viridis.sample(0.0), ColorMap::Viridis.sample(1.0));
    for culling in [false, true] {
        for order in [[a, b], [b, a]] {
            let img = render(&mut r, &frame(&order, &[]), culling);
            for dx in [3, 8, 15] {
                let left = px(&img, W / 2 - dx, H / 2);
                let right = px(&img, W / 2 + dx - 1, H / 2);
                assert!(
                    closer_to_a(left, ca, cb),
                    "left of middle {left:?} should be A ({culling})"
                );
                assert!(
                    !closer_to_a(right, ca, cb),
                    "right of middle {right:?} should be B ({culling})"
                );
            }
        }
    }
    // Different radii: the curve moves. Big A (r = 0.15) at y = −0.1, small B (r = 0.1) at
    // y = 0.1: the intersection lies in the plane |y − ya|² − ra² = |y − yb|² − rb², i.e.
    // y* = (ra² − rb²) / (2 · 0.2) = 0.03125.
    let a = sphere([0.0, -0.1, 0.0], 0.15, 0.0);
    let b = sphere([0.0, 0.1, 0.0], 0.1, 1.0);
    let f = 0.5 * H as f32 / (20f32.to_radians()).tan();
    // On the silhouette-facing side the intersection circle is at depth x ≈ sqrt(...) > 0,
    // so its projection lies at y* · f / (1 − x).
    let ystar = 0.03125f32;
    let xs = (0.15f32 * 0.15 - (ystar + 0.1).powi(2)).sqrt();
    let col = W as f32 / 2.0 + ystar * f / (1.0 - xs);
    for order in [[a, b], [b, a]] {
        let img = render(&mut r, &frame(&order, &[]), false);
        let left = px(&img, (col - 3.0) as u32, H / 2);
        let right = px(&img, (col + 3.0) as u32, H / 2);
        assert!(
            closer_to_a(left, ca, cb),
            "left of the curve {left:?} should be A"
        );
        assert!(
            !closer_to_a(right, ca, cb),
            "right of the curve {right:?} should be B"
        );
    }
}

#[test]
fn slab_hides_what_is_outside() {
    let mut r = renderer();
    let inside = sphere([0.0, 0.0, 0.0], 0.1, 1.0);
    let outside = sphere([0.3, 0.0, 0.0], 0.1, 0.0); // nearer, would hide `inside`
    let link_out = Link {
        a: [0.3, -0.3, 0.0],
        b: [0.3, 0.3, 0.0],
        radius: 0.02,
        color: [1.0, 0.0, 0.0, 1.0],
    };
    let spheres = [inside, outside];
    let links = [link_out];
    let mut f = frame(&spheres, &links);
    let img = render(&mut r, &f, true);
    let c_out = ColorMap::Viridis.sample(0.0);
    assert_close(
        px(&img, W / 2, H / 2),
        facing(c_out),
        4.0,
        "without slab the near sphere shows",
    );
    f.slab = Some(Slab {
        axis: 0,
        center: 0.0,
        thickness: 0.2,
    });
    for culling in [false, true] {
        let img = render(&mut r, &f, culling);
        assert_close(
            px(&img, W / 2, H / 2),
            facing(ColorMap::Viridis.sample(1.0)),
            4.0,
            "with slab the inside sphere shows",
        );
        // Nothing of the link (outside the slab) is drawn: the row at the link's height is
        // background away from the sphere.
        assert_eq!(px(&img, 5, H / 2), BG_U8);
        assert_eq!(r.last_stats().spheres, 1);
        assert_eq!(r.last_stats().links, 0);
    }
    f.slab = Some(Slab {
        axis: 2,
        center: 0.4,
        thickness: 0.1,
    });
    let img = render(&mut r, &f, true);
    assert_eq!(px(&img, W / 2, H / 2), BG_U8, "slab excluding everything");
}

#[test]
fn link_between_spheres_is_drawn_in_its_colour() {
    let mut r = renderer();
    let spheres = [
        sphere([0.0, -0.2, 0.0], 0.08, 0.5),
        sphere([0.0, 0.2, 0.0], 0.08, 0.5),
    ];
    let links = [Link {
        a: spheres[0].center,
        b: spheres[1].center,
        radius: 0.03,
        color: [1.0, 0.0, 0.0, 1.0],
    }];
    for culling in [false, true] {
        let img = render(&mut r, &frame(&spheres, &[]), culling);
        assert_eq!(
            px(&img, W / 2, H / 2),
            BG_U8,
            "gap between the spheres without link"
        );
        let img = render(&mut r, &frame(&spheres, &links), culling);
        let p = px(&img, W / 2, H / 2);
        // (a thin cylinder: the pixel centre is half a pixel off its axis, so allow more shading error)
        assert_close(p, facing([255, 0, 0]), 14.0, "link centre");
        // Off the link's axis by more than its radius: background again.
        let f = 0.5 * H as f32 / (20f32.to_radians()).tan();
        let off = (0.03 * f + 3.0) as u32;
        assert_eq!(px(&img, W / 2, H / 2 - off), BG_U8, "above the link");
        assert_ne!(
            px(&img, W / 2, H / 2 - off + 6),
            BG_U8,
            "on the link, off-centre"
        );
    }
    // End-on view of a link (along the view axis) still shows as a disc.
    let end_on = [Link {
        a: [0.1, 0.0, 0.0],
        b: [-0.1, 0.0, 0.0],
        radius: 0.03,
        color: [0.0, 1.0, 0.0, 1.0],
    }];
    let img = render(&mut r, &frame(&[], &end_on), true);
    let p = px(&img, W / 2, H / 2);
    assert!(p[1] > 150 && p[0] < 40 && p[2] < 40, "end-on link {p:?}");
}

#[test]
fn colour_bar_matches_colour_map() {
    let mut r = renderer();
    let s = [sphere([0.0, 0.0, 0.0], 0.1, 0.5)];
    let mut f = frame(&s, &[]);
    f.colormap = ColorMap::Magma;
    f.range = (-2.0, 3.0);
    f.colorbar = Some(ColorBarLabel {
        title: "LFFS".into(),
        unit: "rad/s".into(),
        note: String::new(),
    });
    let (w, h) = (640, 360);
    let img = r.render_rgba(&f, w, h).expect("render");
    let l = colorbar_layout(w, h).expect("layout");
    let xm = (l.x0 + l.x1) / 2;
    let rgb = |p: [u8; 4]| [p[0], p[1], p[2]];
    assert_eq!(rgb(px(&img, xm, l.y0)), ColorMap::Magma.sample(1.0), "top");
    assert_eq!(
        rgb(px(&img, xm, l.y1 - 1)),
        ColorMap::Magma.sample(0.0),
        "bottom"
    );
    let ym = (l.y0 + l.y1) / 2;
    assert_eq!(
        rgb(px(&img, l.x0, ym)),
        ColorMap::Magma.sample(l.t_at_row(ym)),
        "middle"
    );
    // Text is drawn (white on the dark background) above the strip and right of it.
    let white = |x0: u32, x1: u32, y0: u32, y1: u32| {
        (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| px(&img, x, y) == [255; 4])
            .count()
    };
    assert!(
        white(l.x0.saturating_sub(60), w, l.y0 - 25, l.y0 - 2) > 20,
        "title"
    );
    assert!(
        white(l.x1 + 2, w, l.y0 - 8, l.y0 + 8) > 10,
        "top tick label"
    );
    assert!(
        white(l.x1 + 2, w, l.y1 - 8, l.y1 + 8) > 10,
        "bottom tick label"
    );
    // Without a colour bar the strip region is background.
    f.colorbar = None;
    let img = r.render_rgba(&f, w, h).expect("render");
    assert_eq!(px(&img, xm, l.y0), BG_U8);
}

#[test]
fn occlusion_culling_does_not_change_the_picture() {
    let mut r = renderer();
    // Dense jittered lattice with random values and some links.
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let n = 12;
    let d = 0.8 / n as f32;
    let mut spheres = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let p = [i, j, k].map(|q| -0.4 + (q as f32 + 0.5) * d + (rnd() - 0.5) * 0.1 * d);
                spheres.push(sphere(p, d * (0.45 + 0.1 * rnd()), rnd()));
            }
        }
    }
    let links: Vec<Link> = (0..spheres.len() - 1)
        .step_by(3)
        .map(|i| Link {
            a: spheres[i].center,
            b: spheres[i + 1].center,
            radius: 0.004,
            color: [1.0, 0.2, 0.1, 1.0],
        })
        .collect();
    let mut f = frame(&spheres, &links);
    f.camera = Camera::default_for_box([-0.4; 3], [0.4; 3]);
    f.camera.orbit(0.3, 0.2);
    f.draw_box = true;
    let a = render(&mut r, &f, false);
    let all = r.last_stats();
    let b = render(&mut r, &f, true);
    let culled = r.last_stats();
    assert!(
        culled.spheres * 10 < all.spheres * 7,
        "culling should drop hidden spheres: {culled:?} of {all:?}"
    );
    // Culling must not change the picture; only isolated silhouette pixels may differ by
    // rounding (the culled impostors are emitted as different, smaller quads, so interpolated
    // ray origins differ in the last bits and a sample exactly on an edge can flip).
    let diffs: Vec<_> = a
        .enumerate_pixels()
        .zip(b.pixels())
        .filter(|((_, _, p), q)| (0..3).any(|k| (p.0[k] as i32 - q.0[k] as i32).abs() > 2))
        .map(|((x, y, p), q)| (x, y, p.0, q.0))
        .collect();
    assert!(
        diffs.len() <= 5,
        "{} pixels differ with culling: {:?}",
        diffs.len(),
        &diffs[..diffs.len().min(10)]
    );
}

#[test]
fn box_outline_is_drawn() {
    let mut r = renderer();
    let mut f = frame(&[], &[]);
    f.camera = Camera::default_for_box(f.box_lo, f.box_hi);
    let img = render(&mut r, &f, true);
    assert!(
        img.pixels().all(|p| p.0 == BG_U8),
        "nothing without the box"
    );
    f.draw_box = true;
    let img = render(&mut r, &f, true);
    assert!(
        img.pixels().filter(|p| p.0 != BG_U8).count() > 200,
        "box edges"
    );
}

#[test]
fn default_camera_shows_shear_plane() {
    let cam = Camera::default_for_box([0.0; 3], [0.2; 3]);
    let vp = cam.view_proj(16.0 / 9.0);
    let ndc = |p: [f32; 3]| vp.project_point3(glam::Vec3::from(p));
    let c = ndc([0.1, 0.1, 0.1]);
    assert!(ndc([0.1, 0.2, 0.1]).x > c.x + 0.1, "+y is right");
    assert!(ndc([0.1, 0.1, 0.2]).y > c.y + 0.1, "+z is up");
    // Whole box in view.
    for i in 0..8 {
        let p = [i & 1, (i >> 1) & 1, (i >> 2) & 1].map(|b| b as f32 * 0.2);
        let q = ndc(p);
        assert!(
            q.x.abs() < 1.0 && q.y.abs() < 1.0 && q.z > 0.0 && q.z < 1.0,
            "corner {p:?} → {q:?}"
        );
    }
    // Looking from above: top face visible means the eye is above the box centre.
    assert!(cam.eye().z > 0.1);
}

#[test]
fn camera_controls() {
    let mut cam = camera();
    cam.zoom(2.0);
    assert!((cam.distance - 2.0).abs() < 1e-6);
    cam.orbit(0.0, 10.0);
    assert!(cam.pitch < std::f32::consts::FRAC_PI_2);
    let mut cam = camera();
    cam.pan(0.1, 0.0);
    assert!(
        (cam.target[1] - 0.1).abs() < 1e-6,
        "pan right moves along +y: {:?}",
        cam.target
    );
}

#[test]
fn tick_labels_are_compact() {
    assert_eq!(format_tick(0.0), "0");
    assert_eq!(format_tick(0.25), "0.25");
    assert_eq!(format_tick(1.0), "1");
    assert_eq!(format_tick(-0.5), "-0.5");
    assert_eq!(format_tick(1200.0), "1200");
    assert_eq!(format_tick(12345.0), "1.2e4");
    assert_eq!(format_tick(0.00035), "3.5e-4");
    assert_eq!(format_tick(-9.99e-5), "-1e-4");
    assert_eq!(format_tick(4.5678), "4.57");
    assert_eq!(format_tick(123.456), "123");
}

#[test]
fn colour_maps() {
    let lo = ColorMap::Coolwarm.sample(0.0);
    let hi = ColorMap::Coolwarm.sample(1.0);
    assert!(
        lo[2] > lo[0] && hi[0] > hi[2],
        "coolwarm goes blue → red: {lo:?} {hi:?}"
    );
    for m in ColorMap::ALL {
        assert_eq!(ColorMap::from_name(m.name()), Some(m));
        assert_eq!(m.sample(-1.0), m.sample(0.0));
        assert_eq!(m.sample(f64::NAN), m.sample(0.0));
    }
    let f = frame(&[], &[]);
    assert_eq!(f.normalize(2.0), 1.0);
    assert_eq!(f.normalize(0.25), 0.25);
}

#[test]
fn png_is_written_atomically() {
    let mut r = renderer();
    let s = [sphere([0.0, 0.0, 0.0], 0.1, 0.3)];
    let dir = std::env::temp_dir().join(format!("renderdev-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("out.png");
    r.render_png(&frame(&s, &[]), 64, 48, &path).expect("png");
    let img = image::open(&path).expect("read back").to_rgba8();
    assert_eq!(img.dimensions(), (64, 48));
    assert!(!dir.join("out.png.tmp").exists());
    std::fs::remove_dir_all(&dir).ok();
    assert!(matches!(
        r.render_rgba(&frame(&s, &[]), 0, 10),
        Err(RenderError::InvalidSize(0, 10))
    ));
}
