//! `shear.start = "with_compaction"`: the plate shears from step 0 while the servo compacts.

use fivefold::observe::StageKind;
use fivefold::run::{self, OutputPlan};
use fivefold::scene::Scene;

const SMOKE: &str = include_str!("../../configs/smoke.toml");

#[test]
fn the_plate_shears_from_the_first_step_and_the_strain_counts_the_shrinking_gap() {
    let text = SMOKE.replace("strain = 5.0", "strain = 1.5\nstart = \"with_compaction\"");
    assert_ne!(text, SMOKE);
    let scene = Scene::parse(&text, "smoke.toml").unwrap();
    let mut s = run::start(&scene, "smoke.toml", &text).unwrap().0;
    let dir = tempfile::tempdir().unwrap();
    let plan = OutputPlan {
        dir: dir.path().to_path_buf(),
        series_every: 50,
        dump_every: 0,
        vtk_every: 0,
        checkpoint_every: 0,
        snapshot_every: 1000,
        snapshot_shear_only: false,
        energy_every: 0,
        checkpoint_wall: None,
    };
    run::drive(&mut s, &plan, Some(200)).unwrap();
    // Its checkpoint, taken mid-compaction while shearing, passes the checks on reading.
    let back = run::resume(&run::checkpoint_path(dir.path())).unwrap();
    assert_eq!(back.world.step, s.world.step);
    // Shearing already, still compacting.
    assert_eq!(s.stage_kind(), StageKind::Compaction);
    let top = s.servo_plate.unwrap();
    assert_eq!(s.world.plates[top].velocity.y, 0.5);
    let g = s.strain();
    assert!(g > 0.0, "{g}");
    // While the gap is taller than it will end, the strain grows slower than v t / H_end.
    run::drive(&mut s, &plan, None).unwrap();
    assert!(s.finished);
    let c = s
        .compaction_steps
        .expect("the compaction test is met while shearing");
    assert!(c > 200);
    // And the final one, compacted and sheared to the end.
    let end = run::resume(&run::checkpoint_path(dir.path())).unwrap();
    assert_eq!(end.world.step, s.world.step);
    let last = s.series.last().unwrap();
    assert!(
        (s.strain() - 1.5).abs() < 1e-3,
        "final strain {}",
        s.strain()
    );
    assert_eq!(last.stage, StageKind::Shear);
    // Rows before the compaction test was met are stage 0 and already strained.
    let early: Vec<_> = s
        .series
        .iter()
        .filter(|r| r.stage == StageKind::Compaction && r.step > 0)
        .collect();
    assert!(!early.is_empty() && early.iter().all(|r| r.strain > 0.0));
    // Strain is monotone.
    assert!(s.series.windows(2).all(|w| w[1].strain >= w[0].strain));
    // The generated state is a snapshot too.
    let snap: fivefold::snapshot::Snapshot =
        fivefold::io::checkpoint::load(&dir.path().join("snap.0000000000.bin")).unwrap();
    assert_eq!(snap.step, 0);
}

#[test]
fn an_unknown_start_is_refused_with_its_key() {
    let text = SMOKE.replace("strain = 5.0", "strain = 1.0\nstart = \"sometime\"");
    let err = format!("{}", Scene::parse(&text, "smoke.toml").unwrap_err());
    assert!(err.contains("start") || err.contains("sometime"), "{err}");
}
