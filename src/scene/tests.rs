//! The scene's tests: parsing, every refusal with its whole message, building.

use super::*;

/// A change to the default scene.
type Change = fn(&mut Scene);
/// A change that captures what it puts in.
type BuildChange = dyn Fn(&mut Scene);

#[test]
fn default_scene_parses_and_builds() {
    let s = Scene::parse(DEFAULT_SCENE, "default.toml").unwrap();
    let b = s.build("default.toml").unwrap();
    assert!(b.world.n_free >= 2000 && b.world.n_free <= 4000);
    assert_eq!(b.world.plates.len(), 2);
    assert!(b.world.tangential && b.world.rotation);
}

#[test]
fn unknown_key_is_rejected_with_its_name() {
    let text = DEFAULT_SCENE.replace("[material]", "[material]\nyoungs_modulos = 3.0");
    let err = Scene::parse(&text, "x.toml").unwrap_err().to_string();
    assert!(
        err.starts_with("x.toml:") && err.contains("youngs_modulos"),
        "{err}"
    );
}

#[test]
fn out_of_range_values_name_the_key() {
    for (from, to, key) in [
        (
            "poisson_ratio = 0.15",
            "poisson_ratio = 0.7",
            "material.poisson_ratio",
        ),
        ("friction = 0.5", "friction = -0.1", "material.friction"),
        (
            "restitution = 0.9",
            "restitution = 1.5",
            "material.restitution",
        ),
    ] {
        let text = DEFAULT_SCENE.replacen(from, to, 1);
        assert_ne!(text, DEFAULT_SCENE, "{from}");
        let err = Scene::parse(&text, "x.toml").unwrap_err().to_string();
        assert!(err.contains(key), "{err}");
    }
}

/// Every refusal `validate` can give, with its whole message (the scene is the default one).
fn refusals() -> Vec<(&'static str, Change)> {
    vec![
        (
            "x.toml: `material.density`: must be > 0 kg/m³, got 0",
            |s| s.material.density = 0.0,
        ),
        (
            "x.toml: `material.youngs_modulus`: must be > 0 Pa, got NaN",
            |s| s.material.youngs_modulus = f64::NAN,
        ),
        (
            "x.toml: `material.poisson_ratio`: must lie in (−1, 0.5), got -1",
            |s| s.material.poisson_ratio = -1.0,
        ),
        (
            "x.toml: `material.poisson_ratio`: must lie in (−1, 0.5), got 0.5",
            |s| s.material.poisson_ratio = 0.5,
        ),
        (
            "x.toml: `material.restitution`: must lie in (0, 1], got 0",
            |s| s.material.restitution = 0.0,
        ),
        (
            "x.toml: `material.tangential_restitution`: must lie in (0, 1], got 1.5",
            |s| s.material.tangential_restitution = Some(1.5),
        ),
        ("x.toml: `material.friction`: must be ≥ 0, got inf", |s| {
            s.material.friction = f64::INFINITY
        }),
        (
            "x.toml: `material.rolling_friction`: rolling resistance is not modelled yet (the seed has none); only 0 is accepted",
            |s| s.material.rolling_friction = 0.1,
        ),
        (
            "x.toml: `domain.size`: every edge must be > 0 m, got [0.1, -0.1, 0.27]",
            |s| s.domain.size[1] = -0.1,
        ),
        ("x.toml: `domain`: origin and gravity must be finite", |s| {
            s.domain.origin[0] = f64::NAN
        }),
        ("x.toml: `domain`: origin and gravity must be finite", |s| {
            s.domain.gravity[2] = f64::INFINITY
        }),
        (
            "x.toml: `domain.skin`: must lie in (0, 1] (share of the smallest diameter), got 1.5",
            |s| s.domain.skin = 1.5,
        ),
        (
            "x.toml: `grains`: give either [grains.generate] or at least one [[grains.list]] entry",
            |s| s.grains.generate = None,
        ),
        ("x.toml: `grains.generate.count`: must be ≥ 1", |s| {
            s.grains.generate.as_mut().unwrap().count = 0
        }),
        (
            "x.toml: `grains.generate.count`: 1000000000000 grains hold 1.063e8 times the domain's volume, so they cannot fit; enlarge domain.size or lower the count",
            |s| s.grains.generate.as_mut().unwrap().count = 1_000_000_000_000,
        ),
        (
            "x.toml: `grains.generate.diameter`: must be > 0 m, got -0.007",
            |s| s.grains.generate.as_mut().unwrap().diameter = -0.007,
        ),
        (
            "x.toml: `grains.generate.size_ratio`: must be ≥ 1 (large/small), got 0.9",
            |s| s.grains.generate.as_mut().unwrap().size_ratio = 0.9,
        ),
        (
            "x.toml: `grains.generate.small_fraction`: must lie in [0, 1], got 1.1",
            |s| s.grains.generate.as_mut().unwrap().small_fraction = 1.1,
        ),
        (
            "x.toml: `grains.generate.speed`: must be ≥ 0, got -1",
            |s| s.grains.generate.as_mut().unwrap().speed = -1.0,
        ),
        (
            "x.toml: `grains.list[0].radius`: must be > 0 m, got 0",
            |s| {
                s.grains.list.push(GrainSpec {
                    position: [0.05, 0.05, 0.1],
                    radius: 0.0,
                    velocity: [0.0; 3],
                    omega: [0.0; 3],
                })
            },
        ),
        (
            "x.toml: `grains.list[0]`: position, velocity and omega must be finite",
            |s| {
                s.grains.list.push(GrainSpec {
                    position: [0.05, 0.05, 0.1],
                    radius: 0.003,
                    velocity: [0.0, f64::NAN, 0.0],
                    omega: [0.0; 3],
                })
            },
        ),
        (
            "x.toml: `walls.kind`: rough plates need x and y periodic and z bounded (domain.periodic = [true, true, false])",
            |s| s.domain.periodic = [true, true, true],
        ),
        (
            "x.toml: `walls`: a fully periodic box has no place for walls; remove [walls]",
            |s| {
                s.shear = None;
                s.time.duration = Some(1.0);
                s.domain.periodic = [true, true, true];
                s.walls.as_mut().unwrap().kind = WallKind::Flat;
            },
        ),
        (
            "x.toml: `domain.origin`: the box's edge at x = 1e20 m is so far from 0 that positions there are rounded to 2.2e4 m, more than a millionth of the smallest diameter (7.000e-3 m); move the origin nearer 0",
            |s| s.domain.origin[0] = 1e20,
        ),
        (
            "x.toml: `domain.size`: the box's edge at y = 1e8 m is so far from 0 that positions there are rounded to 2.2e-8 m, more than a millionth of the smallest diameter (7.000e-3 m); make the box smaller",
            |s| s.domain.size[1] = 1e8,
        ),
        (
            "x.toml: `walls.spacing`: must lie in (0.2, 1] of the small diameter so no grain passes, got 0.2",
            |s| s.walls.as_mut().unwrap().spacing = 0.2,
        ),
        (
            "x.toml: `shear`: plane shear needs rough walls ([walls] kind = \"rough\")",
            |s| s.walls.as_mut().unwrap().kind = WallKind::Flat,
        ),
        ("x.toml: `shear.pressure`: must be > 0, got 0", |s| {
            s.shear.as_mut().unwrap().pressure = 0.0
        }),
        ("x.toml: `shear.servo_gain`: must be > 0, got -1", |s| {
            s.shear.as_mut().unwrap().servo_gain = -1.0
        }),
        ("x.toml: `shear.servo_max_speed`: must be > 0, got 0", |s| {
            s.shear.as_mut().unwrap().servo_max_speed = 0.0
        }),
        (
            "x.toml: `shear.compaction_max_speed`: must be > 0, got 0",
            |s| s.shear.as_mut().unwrap().compaction_max_speed = 0.0,
        ),
        (
            "x.toml: `shear.compaction_tolerance`: must be > 0, got 0",
            |s| s.shear.as_mut().unwrap().compaction_tolerance = 0.0,
        ),
        (
            "x.toml: `shear.compaction_window`: must be > 0, got 0",
            |s| s.shear.as_mut().unwrap().compaction_window = 0.0,
        ),
        (
            "x.toml: `shear.compaction_max_time`: must be > 0, got 0",
            |s| s.shear.as_mut().unwrap().compaction_max_time = 0.0,
        ),
        ("x.toml: `shear.velocity`: must be ≥ 0 m/s, got -1", |s| {
            s.shear.as_mut().unwrap().velocity = -1.0
        }),
        ("x.toml: `shear.strain`: must be ≥ 0, got NaN", |s| {
            s.shear.as_mut().unwrap().strain = f64::NAN
        }),
        (
            "x.toml: `time.duration`: a scene without [shear] must say how long to run",
            |s| s.shear = None,
        ),
        ("x.toml: `time.duration`: must be ≥ 0 s, got -2.5", |s| {
            s.time.duration = Some(-2.5)
        }),
        (
            "x.toml: `time.rayleigh_fraction`: must lie in (0, 1], got 0",
            |s| s.time.rayleigh_fraction = Some(0.0),
        ),
        (
            "x.toml: `time.expected_speed`: must be > 0 m/s, got 0",
            |s| s.time.expected_speed = Some(0.0),
        ),
        (
            "x.toml: `checks.max_overlap_ratio`: must lie in (0, 1], got 2",
            |s| s.checks.max_overlap_ratio = 2.0,
        ),
        (
            "x.toml: `checks.max_energy_factor`: must be > 0, got 0",
            |s| s.checks.max_energy_factor = 0.0,
        ),
    ]
}

#[test]
fn every_refusal_keeps_its_message() {
    let base = Scene::parse(DEFAULT_SCENE, "x.toml").unwrap();
    for (want, change) in refusals() {
        let mut s = base.clone();
        change(&mut s);
        let got = s.validate("x.toml").unwrap_err().to_string();
        assert_eq!(got, want);
    }
}

/// An origin far enough from 0 to round positions coarser than a millionth of a grain is
/// refused; one a kilometre away, or a small box near 0, is kept.
#[test]
fn only_a_far_origin_is_refused() {
    let base = Scene::parse(DEFAULT_SCENE, "x.toml").unwrap();
    for (origin, ok) in [(1e3, true), (-1e3, true), (1e8, false), (-1e8, false)] {
        let mut s = base.clone();
        s.domain.origin[1] = origin;
        assert_eq!(s.validate("x.toml").is_ok(), ok, "{origin}");
    }
}

/// Refusals that need the built geometry, with their whole messages.
#[test]
fn build_refusals_keep_their_messages() {
    let base = Scene::parse(DEFAULT_SCENE, "x.toml").unwrap();
    let listed = |position: [f64; 3]| GrainSpec {
        position,
        radius: 0.003,
        velocity: [0.0; 3],
        omega: [0.0; 3],
    };
    let cases: Vec<(&str, Box<BuildChange>)> = vec![
        (
            "x.toml: `domain.size`: periodic edge x = 0.02 m is shorter than twice the interaction range 1.015e-2 m; enlarge the box",
            // few grains, so that they fit the smaller box and this check is the one that refuses
            Box::new(|s| {
                s.domain.size[0] = 0.02;
                s.grains.generate.as_mut().unwrap().count = 100;
            }),
        ),
        (
            "x.toml: `domain.size`: the gap between the rough plates is smaller than two grain diameters",
            Box::new(|s| {
                s.domain.size[2] = 0.025;
                s.grains.generate.as_mut().unwrap().count = 100;
            }),
        ),
        (
            "x.toml: `grains.generate.region_lo`: insertion region is empty: lo [0, 0, 0.0091] hi [0.1, 0.1, 0]",
            Box::new(|s| s.grains.generate.as_mut().unwrap().region_hi = Some([0.1, 0.1, 0.0])),
        ),
        (
            "x.toml: `grains.list[1]`: overlaps grains.list[0] by more than half the radii sum (centre distance 9.99999999999994e-4 m)",
            Box::new(move |s| {
                s.grains.list = vec![listed([0.05, 0.05, 0.1]), listed([0.05, 0.051, 0.1])]
            }),
        ),
        (
            "x.toml: `grains.list[0]`: overlaps the flat wall at z = 0 m by more than half its radius (centre 1e-3 m from it, radius 0.003 m)",
            Box::new(move |s| {
                s.shear = None;
                s.time.duration = Some(1.0);
                s.walls.as_mut().unwrap().kind = WallKind::Flat;
                s.grains.list = vec![listed([0.05, 0.05, 0.001])];
            }),
        ),
        (
            "x.toml: `grains`: grain 0 at [0.05, 0.05, 0.269] lies outside the box (or beyond a wall) along z",
            Box::new(move |s| s.grains.list = vec![listed([0.05, 0.05, 0.269])]),
        ),
        (
            "x.toml: grains: only 745 of 5000 grains fitted in the region without overlap (solid fraction reached 0.117); enlarge the region or ask for fewer grains",
            Box::new(|s| {
                let g = s.grains.generate.as_mut().unwrap();
                g.count = 5_000;
                g.attempts = 10;
            }),
        ),
        (
            "x.toml: `shear.compaction_window`: the stage would take inf steps of dt = 0.000e0 s (0.000e0 × the Rayleigh time), more than 1.126e15, and could not end; a very fast drive or grain speed makes the automatic step this short",
            Box::new(|s| s.shear.as_mut().unwrap().velocity = 1e300),
        ),
        (
            "x.toml: `shear.velocity`: the stage would take inf steps of dt = 1.139e-5 s (1.946e-1 × the Rayleigh time), more than 1.126e15, and could not end; a strain above 0 needs a shear velocity above 0",
            Box::new(|s| {
                let shear = s.shear.as_mut().unwrap();
                shear.velocity = 0.0;
                shear.start = ShearStart::WithCompaction;
            }),
        ),
        // sequentially, a shear at velocity 0 ends at once, and a large compaction cap only caps
        (
            "built",
            Box::new(|s| {
                let shear = s.shear.as_mut().unwrap();
                shear.velocity = 0.0;
                shear.compaction_max_time = 1e12;
            }),
        ),
        // beyond isize::MAX bytes, refused on any machine (a smaller count is refused where the
        // system will not promise the memory)
        (
            "x.toml: `grains.generate.count`: 20000000000000000 grains need at least 1.024e19 bytes to build (512 a grain), more than this machine will allocate; lower the count, or run the case on a larger machine",
            Box::new(|s| {
                s.domain.size = [1e4, 1e4, 1e4];
                s.grains.generate.as_mut().unwrap().count = 20_000_000_000_000_000;
            }),
        ),
        (
            "x.toml: `domain.gravity`: a grain falling across the box reaches 7.348e4 m/s, and two of the smallest grains meeting at that speed would overlap by 15376 % of their radius, beyond checks.max_overlap_ratio (25 %): the material is too soft for this gravity; lower it, or set time.expected_speed to the impact speed you expect",
            Box::new(|s| s.domain.gravity = [0.0, 0.0, -1e10]),
        ),
        // the user's impact speed is taken at its word
        (
            "built",
            Box::new(|s| {
                s.domain.gravity = [0.0, 0.0, -1e10];
                s.time.expected_speed = Some(1.0);
            }),
        ),
        (
            "x.toml: `time.dt`: time step 1e0 s is 17087.33 × the Rayleigh time 5.852288323842071e-5 s of the smallest grain; the stable limit is 5.06965141970917e-5 s (min of 1 × T_R and a quarter of the Hertz contact time 2.027860567883668e-4 s) — use dt ≤ 5.06965141970917e-5 s or omit dt for the automatic step",
            Box::new(|s| s.time.dt = Some(1.0)),
        ),
    ];
    let mut errs = String::new();
    for (want, change) in &cases {
        let mut s = base.clone();
        change(&mut s);
        s.validate("x.toml").unwrap();
        let got = match s.build("x.toml") {
            Ok(_) => "built".to_string(),
            Err(e) => e.to_string(),
        };
        if got != *want {
            errs += &format!("{got:?}\n");
        }
    }
    assert!(errs.is_empty(), "{errs}");
}

/// Gravity's free fall across the box is an expected impact speed: the automatic step
/// shortens as the fall speeds up (Hertz t_c ∝ v^−1/5), and gravity along a periodic axis,
/// where a fall has no bound, changes nothing.
#[test]
fn gravity_shortens_the_automatic_step() {
    let base = Scene::parse(DEFAULT_SCENE, "x.toml").unwrap();
    let dt = |g: [f64; 3]| {
        let mut s = base.clone();
        s.domain.gravity = g;
        s.build("x.toml").unwrap().time_step.dt
    };
    let none = dt([0.0; 3]);
    let earth = dt([0.0, 0.0, -9.81]);
    let strong = dt([0.0, 0.0, -500.0]);
    assert!(strong < earth && earth < none, "{strong} {earth} {none}");
    // v = √(2 g L_z) = 16.4 m/s against the drive's 1 m/s
    let v = (2.0f64 * 500.0 * 0.27).sqrt();
    assert!(
        (strong / none - v.powf(-0.2)).abs() < 1e-9,
        "{}",
        strong / none
    );
    assert_eq!(dt([-9.81, 0.0, 0.0]), none);
}

#[test]
fn shear_start_with_compaction_builds_one_stage_and_an_unknown_start_is_refused() {
    let text = DEFAULT_SCENE.replace("strain = 2.0", "strain = 2.0\nstart = \"with_compaction\"");
    assert_ne!(text, DEFAULT_SCENE);
    let s = Scene::parse(&text, "x.toml").unwrap();
    assert_eq!(s.shear.as_ref().unwrap().start, ShearStart::WithCompaction);
    let b = s.build("x.toml").unwrap();
    assert!(matches!(
        b.stages[..],
        [Stage::ShearCompaction { strain, compacted: false, strain_so_far, .. }]
            if strain == 2.0 && strain_so_far == 0.0
    ));
    assert_eq!(b.stages[0].kind(), StageKind::Compaction);
    // The default stays two stages, and is not written out.
    let d = Scene::parse(DEFAULT_SCENE, "default.toml").unwrap();
    assert_eq!(d.shear.as_ref().unwrap().start, ShearStart::AfterCompaction);
    assert!(!toml::to_string(&d).unwrap().contains("start"));
    let bad = DEFAULT_SCENE.replace("strain = 2.0", "strain = 2.0\nstart = \"later\"");
    let err = Scene::parse(&bad, "x.toml").unwrap_err().to_string();
    assert!(err.starts_with("x.toml:") && err.contains("later"), "{err}");
}

/// Generated grains keep clear of a listed grain: none of them overlaps it at the start (the
/// run had stopped at step 10 with a 35 % overlap).
#[test]
fn generated_grains_keep_clear_of_listed_ones() {
    let mut s = Scene::parse(DEFAULT_SCENE, "x.toml").unwrap();
    s.grains.list.push(GrainSpec {
        position: [0.04, 0.04, 0.05],
        radius: 0.0035,
        velocity: [0.0; 3],
        omega: [0.0; 3],
    });
    let built = s.build("x.toml").unwrap();
    let w = &built.world;
    // the world keeps its grains in its own order: find the listed one by its centre
    let listed = (0..w.n_free)
        .filter(|&k| w.pos[k].to_array() == [0.04, 0.04, 0.05])
        .collect::<Vec<_>>();
    assert_eq!(listed.len(), 1);
    let (p, r) = (w.pos[listed[0]], w.radius[listed[0]]);
    assert_eq!(r, 0.0035);
    let mut closest = f64::INFINITY;
    for k in (0..w.n_free).filter(|&k| k != listed[0]) {
        let gap = w.domain.delta(p, w.pos[k]).length() - r - w.radius[k];
        closest = closest.min(gap);
    }
    assert!(closest >= 0.0, "closest gap {closest}");
    // the packing is full: the listed grain sits among the others
    assert!(closest < 0.01, "closest gap {closest}");
}
