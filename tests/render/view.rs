use super::common::snapshot_300;
use fivefold::render::view::{
    ColorBy, STRONG_HIGH, STRONG_LOW, ViewOptions, auto_range, build_view, camera_ray,
    grain_values, parse_slab, pick,
};
use fivefold::snapshot::Contact;
use glam::DVec3;

#[test]
fn lffs_colouring_follows_the_tessellation() {
    let s = snapshot_300();
    let opts = ViewOptions::default();
    let v = build_view(s, &opts);
    assert!(v.warning.is_none(), "{:?}", v.warning);
    assert_eq!(v.values.len(), s.n_free);
    let f = fivefold::analysis::grain::grain_fields(s, &Default::default()).unwrap();
    for i in 0..s.n_free {
        let (a, b) = (v.values[i], f.lffs[i]);
        assert!(
            a == b || (a.is_nan() && b.is_nan()),
            "grain {i}: {a} vs {b}"
        );
        assert_eq!(v.spheres[i].value.to_bits(), (a as f32).to_bits());
    }
    // Moving one grain changes the LFFS (and so the colour) of grains around it.
    let mut moved = s.clone();
    moved.pos[10] += DVec3::new(0.3, 0.2, 0.1) * s.radius[10];
    let w = build_view(&moved, &opts);
    let changed = (0..s.n_free)
        .filter(|&i| v.spheres[i].value.to_bits() != w.spheres[i].value.to_bits())
        .count();
    assert!(changed >= 2, "{changed} grains changed colour");
    // The automatic range is the 2–98 % span of the values.
    let (lo, hi) = v.range;
    assert!(lo < hi && lo >= 0.0 && hi <= 1.0, "{lo}..{hi}");
    assert_eq!(auto_range(&v.values), v.range);
}

#[test]
fn fields_without_tessellation_and_walls() {
    let s = snapshot_300();
    let spin = grain_values(s, ColorBy::Spin).unwrap();
    assert!((spin[3] - s.omega[3].length()).abs() < 1e-12);
    let vy = grain_values(s, ColorBy::VelocityY).unwrap();
    assert_eq!(vy[5], s.vel[5].y);
    let sp = grain_values(s, ColorBy::Species).unwrap();
    let large = sp.iter().filter(|&&x| x == 1.0).count();
    assert!(
        large > s.n_free / 3 && large < 2 * s.n_free / 3,
        "{large} large grains"
    );
    let with = build_view(s, &ViewOptions::default());
    assert_eq!(with.spheres.len(), s.len());
    assert!(with.spheres[s.n_free..].iter().all(|p| p.value.is_nan()));
    let without = build_view(
        s,
        &ViewOptions {
            show_walls: false,
            color_by: ColorBy::Spin,
            ..ViewOptions::default()
        },
    );
    assert_eq!(without.spheres.len(), s.n_free);
}

#[test]
fn strong_links_are_the_contacts_above_the_mean() {
    let mut s = snapshot_300().clone();
    let forces = [1.0, 2.0, 3.0, 10.0, 0.5, 7.5];
    s.contacts = forces
        .iter()
        .enumerate()
        .map(|(k, &f)| {
            let (i, j) = (2 * k as u32, 2 * k as u32 + 1);
            let branch = s.pos[j as usize] - s.pos[i as usize];
            Contact {
                i,
                j,
                normal: branch.normalize(),
                branch,
                overlap: 1e-5,
                normal_force: f,
                force: -f * branch.normalize(),
                elastic_energy: 1e-6,
            }
        })
        .collect();
    let mean = forces.iter().sum::<f64>() / forces.len() as f64;
    let above = forces.iter().filter(|&&f| f > mean).count();
    let strong_only = build_view(
        &s,
        &ViewOptions {
            show_strong: true,
            color_by: ColorBy::Spin,
            ..ViewOptions::default()
        },
    );
    assert_eq!(strong_only.strong, above);
    assert_eq!(strong_only.weak, forces.len() - above);
    assert_eq!(strong_only.links.len(), above);
    assert!((strong_only.mean_force - mean).abs() < 1e-12);
    // Thicker with force, coloured between orange and red.
    let r: Vec<f32> = strong_only.links.iter().map(|l| l.radius).collect();
    // Links keep contact order: 10 N, then 7.5 N.
    assert!(r[0] > r[1], "{r:?}");
    for l in &strong_only.links {
        assert!(l.color[0] >= STRONG_HIGH[0].min(STRONG_LOW[0]) && l.color[2] < 0.2);
    }
    let both = build_view(
        &s,
        &ViewOptions {
            show_strong: true,
            show_weak: true,
            color_by: ColorBy::Spin,
            ..ViewOptions::default()
        },
    );
    assert_eq!(both.links.len(), forces.len());
    let thin = both.links.iter().filter(|l| l.color[2] > 0.9).count();
    assert_eq!(thin, forces.len() - above);
    // A higher threshold moves contacts to the weak side.
    let high = build_view(
        &s,
        &ViewOptions {
            force_threshold: 2.0,
            ..ViewOptions::default()
        },
    );
    assert_eq!(
        high.strong,
        forces.iter().filter(|&&f| f > 2.0 * mean).count()
    );
}

#[test]
fn picking_finds_the_grain_under_the_ray() {
    let s = snapshot_300();
    let opts = ViewOptions::default();
    let k = 123;
    let c = s.pos[k].as_vec3();
    // A ray from outside the cell straight at grain k's centre, from the −x side... any
    // grain in front would be hit first, so shoot from just outside grain k instead.
    let dir = glam::Vec3::new(-1.0, 0.2, 0.1).normalize();
    let origin = c - dir * (1.2 * s.radius[k] as f32);
    assert_eq!(pick(s, &opts, origin, dir), Some(k));
    // Through the camera: the centre pixel of a camera aimed at grain k from inside it.
    let v = build_view(s, &opts);
    let mut cam = v.default_camera();
    cam.target = c.to_array();
    cam.distance = 0.5 * s.radius[k] as f32;
    let (o, d) = camera_ray(&cam, 16.0 / 9.0, 0.0, 0.0);
    assert_eq!(pick(s, &opts, o, d), Some(k));
    // Pointing away from everything hits nothing.
    assert_eq!(
        pick(s, &opts, glam::Vec3::new(0.05, 0.05, 10.0), glam::Vec3::Z),
        None
    );
}

#[test]
fn slab_parsing() {
    let sl = parse_slab("x:0.05:0.02").unwrap();
    assert_eq!((sl.axis, sl.center, sl.thickness), (0, 0.05, 0.02));
    assert_eq!(parse_slab("Z:0.1:1").unwrap().axis, 2);
    for bad in ["x:0.05", "w:1:1", "x:a:1", "y:1:-1", "x:1:0"] {
        assert!(parse_slab(bad).is_err(), "{bad}");
    }
    // each refusal says what is wrong with the value
    let e = |t: &str| parse_slab(t).unwrap_err();
    assert_eq!(e("x:a:1"), "slab `x:a:1`: center `a` is not a number");
    assert_eq!(e("y:nan:1"), "slab `y:nan:1`: center `nan` is not finite");
    assert_eq!(
        e("y:0.1:1e300"),
        "slab `y:0.1:1e300`: thickness `1e300` is beyond the range of a picture's values (±3.4e38)"
    );
}
