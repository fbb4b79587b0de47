//! Static packings made by the engine: random close packing at μ = 0, looser packings with
//! friction, and LFFS rising with φ (the anchors of `fivefold packings`).

use fivefold::analysis::AnalysisOptions;
use fivefold::analysis::anchors::{self, StaticPacking};
use fivefold::run::{self, OutputPlan};
use fivefold::scene::Scene;

const TEMPLATE: &str = include_str!("../../configs/static-packing.toml");

fn packing(mu: f64) -> StaticPacking {
    let keys = [
        ("material.friction", toml::Value::Float(mu)),
        ("grains.generate.count", toml::Value::Integer(1200)),
        (
            "domain.size",
            toml::Value::Array(vec![0.07.into(), 0.07.into(), 0.2.into()]),
        ),
    ];
    let (scene, text) = Scene::with_keys(TEMPLATE, "static-packing.toml", &keys).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (mut state, _) = run::start(&scene, "static-packing.toml", &text).unwrap();
    let plan = OutputPlan {
        checkpoint_wall: None,
        ..OutputPlan::from_scene(&scene, dir.path().to_path_buf())
    };
    let steps = run::compact_only(&mut state, &plan, &mut ()).unwrap();
    assert_eq!(state.compaction_steps, Some(steps));
    assert_ne!(state.stage_kind(), run::StageKind::Compaction);
    anchors::measure(&state.snapshot(), mu, steps, &AnalysisOptions::default()).unwrap()
}

#[test]
fn frictionless_compaction_reaches_random_close_packing_and_lffs_rises_with_phi() {
    let close = packing(0.0);
    let loose = packing(1.0);
    println!("{close:?}\n{loose:?}");
    // Random close packing of (near-)monodisperse spheres: φ ≈ 0.64 (Scott & Kilgour 1969).
    assert!(
        close.phi_bulk > 0.62 && close.phi_bulk < 0.67,
        "μ = 0: φ = {}",
        close.phi_bulk
    );
    assert!(loose.phi_bulk < close.phi_bulk - 0.02, "{loose:?}");
    // Denser random packings are more icosahedral: more pentagonal faces.
    assert!(
        close.lffs_mean > loose.lffs_mean + 0.02,
        "{close:?} {loose:?}"
    );
    // The small-feature filters merge split vertices: filtered cells have more pentagons.
    assert!(close.lffs_mean > close.lffs_unfiltered_mean);
    // Isostatic limits: Z ≈ 6 without friction, towards 4 with high friction.
    assert!(
        close.coordination > 5.5 && loose.coordination < 5.0,
        "{close:?} {loose:?}"
    );
}

#[test]
fn a_scene_key_that_is_not_a_table_is_refused_by_name() {
    let err = Scene::with_keys(
        TEMPLATE,
        "static-packing.toml",
        &[("name.inner", toml::Value::Integer(1))],
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("static-packing.toml") && err.contains("name.inner"),
        "{err}"
    );
}
