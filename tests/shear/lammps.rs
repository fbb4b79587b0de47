//! The smoke scene sheared by fivefold and by its LAMMPS export on 2 ranks from the same
//! compacted state; and a foreign LAMMPS dump (types 1, 2 flowing, 3 wall) read back with its
//! roles. Skipped, with the reason printed, without `lmp` and `mpirun` on PATH (CI installs
//! them: `pip install lammps mpich`).

use fivefold::export::{export_lammps, find_lmp, find_mpirun};
use fivefold::observe::{SeriesRow, StageKind, read_series, steady_state};
use fivefold::run::{self, RunState};
use fivefold::scene::Scene;
use std::path::Path;

const SMOKE: &str = include_str!("../../configs/smoke.toml");

/// The smoke scene right after its compaction stage.
fn compacted() -> RunState {
    let scene = Scene::parse(SMOKE, "smoke.toml").unwrap();
    let mut s = run::start(&scene, "smoke.toml", SMOKE).unwrap().0;
    while s.stage_kind() == StageKind::Compaction {
        assert!(s.advance().unwrap(), "the run ended while compacting");
    }
    s
}

fn write_export(state: &RunState, dir: &Path) {
    export_lammps(state).unwrap().write_to(dir).unwrap();
}

fn run_lammps(dir: &Path, ranks: u32) {
    let (lmp, mpirun) = (find_lmp().unwrap(), find_mpirun().unwrap());
    let out = std::process::Command::new(mpirun)
        .args(["-np", &ranks.to_string()])
        .arg(lmp)
        .args([
            "-in",
            "in.fivefold",
            "-log",
            "log.lammps",
            "-screen",
            "none",
        ])
        .current_dir(dir)
        .output()
        .unwrap();
    let log = std::fs::read_to_string(dir.join("log.lammps")).unwrap_or_default();
    assert!(
        out.status.success(),
        "LAMMPS failed in {}: {}\n{}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr),
        &log[log.len().saturating_sub(3000)..]
    );
}

fn tools() -> bool {
    match (find_lmp(), find_mpirun()) {
        (Some(_), Some(_)) => true,
        _ => {
            println!("skipped: no `lmp` and `mpirun` on PATH (pip install lammps mpich)");
            false
        }
    }
}

/// Mean and block standard error of `f` over the shear rows with strain ≥ `from`, in blocks of
/// `block` strain.
fn block_mean(rows: &[SeriesRow], from: f64, block: f64, f: fn(&SeriesRow) -> f64) -> (f64, f64) {
    let mut blocks: Vec<(f64, usize)> = Vec::new();
    for r in rows
        .iter()
        .filter(|r| r.stage == StageKind::Shear && r.strain >= from)
    {
        let b = ((r.strain - from) / block) as usize;
        if blocks.len() <= b {
            blocks.resize(b + 1, (0.0, 0));
        }
        blocks[b].0 += f(r);
        blocks[b].1 += 1;
    }
    let means: Vec<f64> = blocks
        .iter()
        .filter(|b| b.1 > 0)
        .map(|b| b.0 / b.1 as f64)
        .collect();
    (
        fivefold::analysis::stats::mean(&means),
        fivefold::analysis::stats::sem(&means),
    )
}

#[test]
fn smoke_shear_in_lammps_matches_fivefold() {
    if !tools() {
        return;
    }
    let t0 = std::time::Instant::now();
    let mut ff = compacted();
    let dir = tempfile::tempdir().unwrap();
    // Dumps for the read-back (output only: the trajectory is the same).
    let mut exported = ff.clone();
    exported.scene_text = exported.scene_text.replace(
        "timeseries_every = 50",
        "timeseries_every = 50\ndump_every = 4000",
    );
    // Compacted here, sheared there: through a checkpoint file and the command.
    let cp = tempfile::tempdir().unwrap();
    let scene = Scene::parse(&exported.scene_text, "smoke.toml").unwrap();
    run::write_checkpoint(
        &exported,
        &run::OutputPlan::from_scene(&scene, cp.path().into()),
    )
    .unwrap();
    fivefold::cmd::export::run(&fivefold::cmd::export::ExportArgs {
        target: fivefold::cmd::export::ExportTarget::Lammps {
            input: run::checkpoint_path(cp.path()).display().to_string(),
            out: dir.path().to_path_buf(),
        },
    })
    .unwrap();
    // LAMMPS on 2 ranks beside fivefold's own shear of the same state.
    let lmp_dir = dir.path().to_path_buf();
    let lammps = std::thread::spawn(move || run_lammps(&lmp_dir, 2));
    let mut rows = Vec::new();
    while ff.advance().unwrap() {
        if ff.world.step.is_multiple_of(50) && ff.stage_kind() == StageKind::Shear {
            rows.push(ff.row());
        }
    }
    lammps.join().unwrap();
    // Both ranks held grains: the deck splits the periodic axes, not the tall bounded one.
    let log = std::fs::read_to_string(dir.path().join("log.lammps")).unwrap();
    let least = log
        .lines()
        .filter(|l| l.starts_with("Nlocal:"))
        .filter_map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            w.iter()
                .position(|&x| x == "min")
                .and_then(|k| w[k - 1].parse::<f64>().ok())
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        least > 0.0 && least.is_finite(),
        "a LAMMPS rank held no atom (least Nlocal {least})"
    );
    let lrows = read_series(&dir.path().join("timeseries.csv")).unwrap();
    assert!(
        lrows
            .iter()
            .any(|r| r.stage == StageKind::Shear && r.strain > 4.5),
        "the LAMMPS series does not reach the end of shear"
    );
    let start = [&rows, &lrows]
        .iter()
        .filter_map(|r| steady_state(r, 0.1).map(|s| s.strain))
        .fold(2.0, f64::max)
        .min(3.5);
    let (pf, pfe) = block_mean(&rows, start, 0.25, |r| r.p_wall);
    let (pl, ple) = block_mean(&lrows, start, 0.25, |r| r.p_wall);
    let (mf, mfe) = block_mean(&rows, start, 0.25, |r| r.mu_eff);
    let (ml, mle) = block_mean(&lrows, start, 0.25, |r| r.mu_eff);
    println!(
        "steady from γ = {start:.2}: P_w fivefold {pf:.1} ± {pfe:.1} Pa, LAMMPS {pl:.1} ± {ple:.1} Pa; \
         μ_eff fivefold {mf:.4} ± {mfe:.4}, LAMMPS {ml:.4} ± {mle:.4} ({:.0} s)",
        t0.elapsed().as_secs_f64()
    );
    assert!(
        (pf - pl).abs() <= pfe + ple + 0.03 * pf,
        "⟨P_w⟩ differs: {pf} vs {pl}"
    );
    assert!(
        (mf - ml).abs() <= mfe + mle + 0.03 * mf,
        "μ_eff differs: {mf} vs {ml}"
    );
    // The run folder reads back: its dumps (roles detected, material from scene.toml) and
    // its time series with stage and strain.
    let inputs =
        fivefold::analysis::inputs::load_inputs(&[dir.path().to_path_buf()], None).unwrap();
    assert!(
        inputs.snapshots.len() >= 8,
        "{} dumps",
        inputs.snapshots.len()
    );
    assert_eq!(inputs.roles[0].1.walls, [2, 3]);
    assert!(inputs.roles[0].2.contains("scene.toml"));
    assert_eq!(inputs.snapshots[0].material.youngs_modulus, 1e7);
    assert!(
        inputs
            .snapshots
            .iter()
            .all(|s| s.n_free == 1100 && s.plates.len() == 2)
    );
    assert!(
        inputs
            .series
            .iter()
            .any(|r| r.stage == StageKind::Shear && r.strain > 4.5)
    );
    let t1 = std::time::Instant::now();
    let out = dir.path().join("analysis");
    fivefold::cmd::analyze::run(&[dir.path().to_path_buf()], &out, None).unwrap();
    assert!(out.join("report.md").exists());
    println!(
        "analysis of the LAMMPS run folder: {:.0} s",
        t1.elapsed().as_secs_f64()
    );
}

#[test]
fn a_foreign_lammps_dump_with_two_flowing_types_and_a_wall_type() {
    if !tools() {
        return;
    }
    // The compacted smoke cell, retyped the way many LAMMPS users lay it out: small grains 1,
    // large grains 2, both plates 3; LAMMPS writes the dump.
    let s = compacted();
    let dir = tempfile::tempdir().unwrap();
    write_export(&s, dir.path());
    let data = std::fs::read_to_string(dir.path().join("data.fivefold")).unwrap();
    let rmin = s.world.radius[..s.world.n_free]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut in_atoms = false;
    let retyped: Vec<String> = data
        .lines()
        .map(|l| {
            if l.starts_with("Atoms") {
                in_atoms = true;
            } else if l.starts_with("Velocities") {
                in_atoms = false;
            }
            let w: Vec<&str> = l.split_whitespace().collect();
            if !in_atoms || w.len() != 7 {
                return l.to_string();
            }
            let ty = match w[1] {
                "1" if w[2].parse::<f64>().unwrap() > 2.0 * rmin * 1.01 => "2",
                "1" => "1",
                _ => "3",
            };
            let mut w = w.clone();
            w[1] = ty;
            w.join(" ")
        })
        .collect();
    std::fs::write(dir.path().join("data.foreign"), retyped.join("\n")).unwrap();
    std::fs::write(
        dir.path().join("in.foreign"),
        "units si\natom_style sphere\nboundary p p m\ncomm_modify vel yes\nread_data data.foreign\n\
         pair_style granular\npair_coeff * * hertz/material 1e7 0.9 0.15 tangential mindlin NULL 1.0 0.5 damping coeff_restitution\n\
         write_dump all custom foreign.dump id type x y z radius vx vy vz\n",
    )
    .unwrap();
    let out = std::process::Command::new(find_lmp().unwrap())
        .args(["-in", "in.foreign", "-log", "none", "-screen", "none"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let dump = dir.path().join("foreign.dump");
    let frames = fivefold::io::dump::read_dump(&dump).unwrap();
    let roles = fivefold::io::roles::decide_roles(&frames, None).unwrap();
    let line = roles.to_string();
    println!("{line}");
    assert_eq!(roles.walls, [3], "{line}");
    assert_eq!(roles.grains, [1, 2], "{line}");
    assert!(line.contains("grains 1,2 (1100 spheres"), "{line}");
    assert_eq!(roles.species.len(), 2, "two species by radius: {line}");
    // Analysis and tessellation cover both flowing species.
    let inputs =
        fivefold::analysis::inputs::load_inputs(std::slice::from_ref(&dump), None).unwrap();
    assert_eq!(inputs.snapshots[0].n_free, 1100);
    assert_eq!(inputs.snapshots[0].plates.len(), 2);
    let out = dir.path().join("tess");
    fivefold::cmd::tessellate::run(&fivefold::cmd::TessellateArgs {
        dump,
        out: out.clone(),
        min_face_area: 0.01,
        min_edge_length: 0.05,
        walls: None,
        vtk: false,
    })
    .unwrap();
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let row: Vec<&str> = summary.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(
        row[1], "1100",
        "grains counted by the tessellation: {summary}"
    );
}

#[test]
fn compaction_in_lammps_ends_where_fivefold_ends() {
    if !tools() {
        return;
    }
    // The loose smoke scene, with a token shear so that the run stops soon after compaction.
    let text = SMOKE.replace("strain = 5.0", "strain = 0.01");
    let scene = Scene::parse(&text, "smoke.toml").unwrap();
    let loose = run::start(&scene, "smoke.toml", &text).unwrap().0;
    let dir = tempfile::tempdir().unwrap();
    write_export(&loose, dir.path());
    run_lammps(dir.path(), 2);
    let log = std::fs::read_to_string(dir.path().join("log.lammps")).unwrap();
    let at = log
        .lines()
        .find_map(|l| l.strip_prefix("fivefold export: compacted at step "))
        .and_then(|l| l.split(',').next())
        .and_then(|n| n.trim().parse::<u64>().ok())
        .expect("the LAMMPS log names the compaction step");
    let mut ff = loose;
    while ff.stage_kind() == StageKind::Compaction {
        assert!(ff.advance().unwrap());
    }
    let window = match ff.stages[0] {
        fivefold::scene::Stage::Compaction { window_steps, .. } => window_steps,
        _ => unreachable!("the smoke scene compacts first"),
    };
    println!(
        "compaction ends at step {} in fivefold, {at} in LAMMPS (windows of {window})",
        ff.world.step
    );
    assert!(
        ff.world.step.abs_diff(at) <= 2 * window,
        "compaction ends at {} in fivefold, {at} in LAMMPS",
        ff.world.step
    );
}
