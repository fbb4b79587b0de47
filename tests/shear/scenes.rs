//! Scene files: every configuration in configs/ builds, and bad input names file, key and reason.

use fivefold::scene::Scene;

const SMOKE: &str = include_str!("../../configs/smoke.toml");

#[test]
fn every_config_parses_and_builds() {
    for entry in std::fs::read_dir("configs").unwrap() {
        let path = entry.unwrap().path();
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        if scene
            .grains
            .generate
            .as_ref()
            .is_some_and(|g| g.count > 5000)
        {
            continue; // the paper cell builds in the benchmark, not here
        }
        let b = scene
            .build(&path.display().to_string())
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(b.world.n_free > 0);
    }
}

fn error_of(text: &str) -> String {
    match Scene::parse(text, "bad.toml").and_then(|s| s.build("bad.toml").map(|_| ())) {
        Ok(()) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_scenes_are_refused_with_file_key_and_reason() {
    let cases: Vec<(String, &str)> = vec![
        (
            SMOKE.replace("friction = 0.5", "friction = 0.5\nfrictoin = 1"),
            "frictoin",
        ),
        (
            SMOKE.replace("youngs_modulus = 1.0e7", "youngs_modulus = -1.0"),
            "material.youngs_modulus",
        ),
        (
            SMOKE.replace("poisson_ratio = 0.15", "poisson_ratio = 0.5"),
            "material.poisson_ratio",
        ),
        (
            SMOKE.replace("restitution = 0.9", "restitution = 0.0"),
            "material.restitution",
        ),
        (
            SMOKE.replace("friction = 0.5", "friction = -0.2"),
            "material.friction",
        ),
        (SMOKE.replace("count = 1100", "count = 60000"), "grains"),
        (
            SMOKE.replace("size = [0.08, 0.08, 0.17]", "size = [0.08, 0.08, 0.02]"),
            "domain.size",
        ),
        (
            SMOKE.replace("size = [0.08, 0.08, 0.17]", "size = [0.08, 0.08, 0.03]"),
            "grains",
        ),
        (
            SMOKE.replace("size = [0.08, 0.08, 0.17]", "size = [0.01, 0.08, 0.17]"),
            "domain.size",
        ),
        (
            SMOKE.replace("strain = 5.0", "strain = 3.0\n\n[time]\ndt = 1e-3"),
            "time.dt",
        ),
        (SMOKE.replace("count = 1100", "count = \"many\""), "count"),
        (
            SMOKE.replace("pressure = 5.0e3", "pressure = 0.0"),
            "shear.pressure",
        ),
        (
            SMOKE.replace("kind = \"rough\"", "kind = \"velcro\""),
            "velcro",
        ),
    ];
    for (text, key) in cases {
        let e = error_of(&text);
        println!("{e}");
        assert!(e.starts_with("bad.toml"), "error must name the file: {e}");
        assert!(e.contains(key), "error must name `{key}`: {e}");
    }
    // Parse errors carry the line.
    let e = error_of(&SMOKE.replace("density = 1000.0", "density = = 1000.0"));
    assert!(e.contains("line"), "{e}");
}

#[test]
fn a_frictionless_scene_keeps_no_tangential_history_and_no_rotation() {
    let text = SMOKE.replace("friction = 0.5", "friction = 0.0");
    let b = Scene::parse(&text, "f.toml")
        .unwrap()
        .build("f.toml")
        .unwrap();
    assert!(!b.world.tangential && !b.world.rotation);
    assert!(b.world.springs.is_empty());
}

/// A fully periodic granular gas of the seed material: box edge, grain count, small diameter,
/// r.m.s. speed.
fn periodic_gas(edge: f64, count: usize, diameter: f64, speed: f64) -> fivefold::dem::World {
    let text = format!(
        r#"
name = "gas"
[material]
density = 1000.0
youngs_modulus = 1.0e8
poisson_ratio = 0.15
restitution = 0.9
friction = 0.5
[domain]
size = [{edge}, {edge}, {edge}]
periodic = [true, true, true]
[grains.generate]
count = {count}
diameter = {diameter}
diameter_is = "small"
size_ratio = 1.3
seed = 4
speed = {speed}
[time]
duration = 0.001
"#
    );
    Scene::parse(&text, "gas.toml")
        .unwrap()
        .build("gas.toml")
        .unwrap()
        .world
}

#[test]
fn a_periodic_box_has_no_walls() {
    let mut w = periodic_gas(0.1, 300, 0.007, 0.5);
    assert!(w.plates.is_empty() && w.planes.is_empty());
    for _ in 0..50 {
        w.step().unwrap();
    }
}

#[test]
fn tiny_grains_in_a_huge_box_do_not_exhaust_memory() {
    // 1e5 diameters per edge would be a 1e15-cell grid without the cap.
    let mut w = periodic_gas(10.0, 50, 0.0001, 0.01);
    for _ in 0..10 {
        w.step().unwrap();
    }
    assert_eq!(w.n_free, 50);
}
