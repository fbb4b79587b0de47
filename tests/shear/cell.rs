//! Plane shear of the smoke scene: pressure, profile, containment, friction, servo stability, resume.

use fivefold::run::{self, OutputPlan, RunState, StageKind};
use fivefold::scene::Scene;

const SMOKE: &str = include_str!("../../configs/smoke.toml");

fn state(text: &str) -> RunState {
    let scene = Scene::parse(text, "smoke.toml").unwrap();
    run::start(&scene, "smoke.toml", text).unwrap().0
}

fn quiet_plan(dir: &std::path::Path, series_every: u64) -> OutputPlan {
    OutputPlan {
        dir: dir.to_path_buf(),
        series_every,
        dump_every: 0,
        vtk_every: 0,
        checkpoint_every: 0,
        checkpoint_wall: None,
        snapshot_every: 0,
        snapshot_shear_only: true,
        energy_every: 0,
    }
}

/// Mean v_y of grains in `bins` layers between the plates.
fn velocity_profile(s: &RunState, bins: usize) -> Vec<f64> {
    let w = &s.world;
    let (zb, zt) = (w.plates[0].origin.z, w.plates[1].origin.z);
    let mut sum = vec![0.0; bins];
    let mut n = vec![0usize; bins];
    for i in 0..w.n_free {
        let b =
            (((w.pos[i].z - zb) / (zt - zb)) * bins as f64).clamp(0.0, bins as f64 - 1.0) as usize;
        sum[b] += w.vel[i].y;
        n[b] += 1;
    }
    sum.iter()
        .zip(&n)
        .map(|(s, &k)| s / k.max(1) as f64)
        .collect()
}

#[test]
fn smoke_cell_compacts_and_shears_at_constant_pressure() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = state(SMOKE);
    let n0 = s.world.n_free;
    let plan = OutputPlan {
        energy_every: 50,
        snapshot_every: 2500,
        ..quiet_plan(dir.path(), 50)
    };
    let mut profiles: Vec<Vec<f64>> = vec![];
    // Drive in slices so containment is checked all along.
    loop {
        run::drive(&mut s, &plan, Some(500)).unwrap();
        let w = &s.world;
        assert_eq!(w.n_free, n0);
        let (zb, zt) = (w.plates[0].origin.z, w.plates[1].origin.z);
        for i in 0..w.n_free {
            assert!(
                w.pos[i].z > zb && w.pos[i].z < zt,
                "step {}: grain {i} left the gap (z = {}, plates {zb}..{zt})",
                w.step,
                w.pos[i].z
            );
        }
        if s.stage_kind() == StageKind::Shear && s.strain() > 1.0 {
            profiles.push(velocity_profile(&s, 8));
        }
        if s.finished {
            break;
        }
    }
    assert!(
        s.compaction_steps.is_some(),
        "compaction must end on the pressure criterion"
    );
    let ss = run::steady_state(&s.series, 0.25).expect("steady state detected");
    let p = 5.0e3;
    let steady: Vec<_> = s
        .series
        .iter()
        .filter(|r| r.stage == StageKind::Shear && r.strain >= ss.strain.max(1.0))
        .collect();
    let p_mean = steady.iter().map(|r| r.p_wall).sum::<f64>() / steady.len() as f64;
    let mu_mean = steady.iter().map(|r| r.mu_eff).sum::<f64>() / steady.len() as f64;
    println!(
        "steady from strain {:.2}: ⟨P_w⟩ = {p_mean:.1} Pa ({:+.2} %), μ_eff = {mu_mean:.3} ± {:.3}, {} samples",
        ss.strain,
        100.0 * (p_mean / p - 1.0),
        ss.mu_std,
        steady.len()
    );
    assert!((p_mean - p).abs() < 0.02 * p, "⟨P_w⟩ = {p_mean}");
    // Frictional spheres (μ = 0.5) in quasi-static shear: DEM and experiments give μ_eff ≈ 0.3–0.4
    // (μ(I) rheology: μ_s ≈ 0.38 for glass beads, Jop et al. 2006; Chialvo et al. 2012 find
    // ≈ 0.36 for μ_p = 0.5 spheres at low inertial number).
    assert!(mu_mean > 0.25 && mu_mean < 0.45, "μ_eff = {mu_mean}");
    // Time-averaged velocity profile: monotone from the fixed plate to the moving one.
    let nb = profiles[0].len();
    let avg: Vec<f64> = (0..nb)
        .map(|b| profiles.iter().map(|p| p[b]).sum::<f64>() / profiles.len() as f64)
        .collect();
    println!(
        "v_y(z) / v_y0: {:?}",
        avg.iter()
            .map(|v| (v / 0.5 * 100.0).round() / 100.0)
            .collect::<Vec<_>>()
    );
    for k in 1..nb {
        assert!(
            avg[k] > avg[k - 1] - 0.02 * 0.5,
            "profile not monotone at bin {k}: {avg:?}"
        );
    }
    // The layers touching the rough plates slip against them (a monolayer of glued spheres is
    // not a no-slip wall), and a small cell often localises its shear band next to one plate;
    // the profile must still rise across most of the gap.
    let v0 = 0.5;
    assert!(
        avg[0] < 0.5 * v0 && avg[nb - 1] > 0.5 * v0 && avg[nb - 1] - avg[0] > 0.4 * v0,
        "profile must span 0 → v_y0: {avg:?}"
    );
    // The energy balance over steady shear, from measured terms (SPEC §7): within 1 %.
    let rows = fivefold::energy::read_energy(&dir.path().join("energy.csv")).unwrap();
    let (a, b) = fivefold::energy::stretch(&rows, StageKind::Shear, ss.strain.max(1.0))
        .expect("an energy stretch over steady shear");
    let bal = fivefold::energy::balance(&rows[a], &rows[b]).unwrap();
    println!(
        "energy balance over strain {:.2}–{:.2}: {bal:#?}",
        bal.strain.0, bal.strain.1
    );
    assert!(bal.work > 0.0 && bal.residual.abs() < 0.01, "{bal:?}");
    assert!(bal.normal_damping > 0.0 && bal.sliding > 0.0 && bal.tangential_damping > 0.0);
    assert!(bal.weak > 0.0 && bal.strong > 0.0, "{bal:?}");
    // In steady shear the plates' work goes into dissipation, not into storage.
    assert!(
        (bal.d_kinetic + bal.d_elastic).abs() < 0.1 * bal.work,
        "{bal:?}"
    );
    // The analysis of the run folder takes claim 4b from the measurement.
    let inputs =
        fivefold::analysis::inputs::load_inputs(&[dir.path().to_path_buf()], None).unwrap();
    let out = dir.path().join("analysis");
    let opts = fivefold::analysis::AnalysisOptions {
        figures: false,
        ..Default::default()
    };
    let report = fivefold::analysis::analyze_inputs(&inputs, &out, &opts).unwrap();
    let m = report.dissipation.as_ref().expect("claim 4b measured");
    assert!(m.balance.residual.abs() < 0.01, "{m:?}");
    let c = report.claim("4b").unwrap();
    assert!(c.measured.contains("measured share"), "{}", c.measured);
    println!("claim 4b: {} — {}; {}", c.verdict, c.why, c.measured);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Energy balance") && md.contains("residual"));
    assert!(out.join("energy_balance.csv").exists());
}

#[test]
fn the_energy_series_survives_a_resume_as_a_new_ledger() {
    let dir = tempfile::tempdir().unwrap();
    let plan = OutputPlan {
        energy_every: 100,
        ..quiet_plan(dir.path(), 50)
    };
    let mut s = state(SMOKE);
    run::drive(&mut s, &plan, Some(1000)).unwrap();
    let mut resumed = run::resume(&run::checkpoint_path(dir.path())).unwrap();
    run::drive(&mut resumed, &plan, Some(1000)).unwrap();
    let rows = fivefold::energy::read_energy(&dir.path().join("energy.csv")).unwrap();
    let steps: Vec<u64> = rows.iter().map(|r| r.step).collect();
    assert_eq!(steps, (0..=20).map(|k| 100 * k).collect::<Vec<_>>());
    // Rows up to the checkpoint keep the first ledger; the resumed run counts from its step.
    assert!(rows[..10].iter().all(|r| r.since_step == 0));
    assert!(rows[10..].iter().all(|r| r.since_step == 1000));
    assert_eq!(rows[10].plate_work, 0.0);
    assert!(fivefold::energy::balance(&rows[5], &rows[15]).is_none());
}

fn bits(v: &[glam::DVec3]) -> Vec<u64> {
    v.iter()
        .flat_map(|x| x.to_array().map(f64::to_bits))
        .collect()
}

#[test]
fn the_energy_ledger_changes_no_bit_and_no_thread_count_changes_it() {
    let run = |energy_every: u64, threads: usize| {
        let dir = tempfile::tempdir().unwrap();
        let mut s = state(SMOKE);
        let plan = OutputPlan {
            energy_every,
            ..quiet_plan(dir.path(), 50)
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run::drive(&mut s, &plan, Some(1500)).unwrap());
        let energy = std::fs::read(dir.path().join("energy.csv")).ok();
        (s, energy)
    };
    let (off, none) = run(0, 2);
    let (on, energy) = run(100, 2);
    let (on1, energy1) = run(100, 1);
    assert!(none.is_none());
    for s in [&on, &on1] {
        assert_eq!(bits(&s.world.pos), bits(&off.world.pos));
        assert_eq!(bits(&s.world.vel), bits(&off.world.vel));
        assert_eq!(bits(&s.world.omega), bits(&off.world.omega));
    }
    let energy = energy.expect("energy.csv written");
    assert_eq!(
        Some(&energy),
        energy1.as_ref(),
        "the ledger depends on the threads"
    );
    // 1500 steps, a row every 100 from step 0.
    assert_eq!(String::from_utf8(energy).unwrap().lines().count(), 1 + 16);
}

/// The plate's vertical speed over the shear stage, split in windows: its r.m.s. must not grow.
/// Also the mean P_w from shear strain `settled` to `strain`.
fn servo_envelope(pressure: f64, strain: f64, settled: f64) -> (Vec<f64>, f64) {
    let text = SMOKE
        .replace("pressure = 5.0e3", &format!("pressure = {pressure:e}"))
        .replace("strain = 5.0", &format!("strain = {strain:?}"))
        .replace("compaction_max_speed = 0.5", "compaction_max_speed = 0.2")
        // The seed's stiffness keeps the contacts Hertzian (small overlaps) at 50 kPa too.
        .replace("youngs_modulus = 1.0e7", "youngs_modulus = 1.0e8")
        // The default scenes' gain scaled for this cell (η·M/c ≈ 0.3 at 5 kPa).
        .replace("servo_gain = 5.0e-5", "servo_gain = 2.0e-5")
        .replace("timeseries_every = 50", "timeseries_every = 10");
    let dir = tempfile::tempdir().unwrap();
    let mut s = state(&text);
    run::drive(&mut s, &quiet_plan(dir.path(), 10), None).unwrap();
    let shear: Vec<f64> = s
        .series
        .iter()
        .filter(|r| r.stage == StageKind::Shear)
        .map(|r| r.plate_vz)
        .collect();
    let w = shear.len() / 4;
    let rms: Vec<f64> = (0..4)
        .map(|k| (shear[k * w..(k + 1) * w].iter().map(|v| v * v).sum::<f64>() / w as f64).sqrt())
        .collect();
    let p_mean = s
        .series
        .iter()
        .filter(|r| r.stage == StageKind::Shear && r.strain > settled)
        .map(|r| r.p_wall)
        .sum::<f64>()
        / s.series
            .iter()
            .filter(|r| r.stage == StageKind::Shear && r.strain > settled)
            .count() as f64;
    (rms, p_mean)
}

#[test]
fn servo_has_no_growing_oscillation_at_default_tenfold_and_tenth_pressure() {
    // At P/10 the wall stress of this small cell swings by ±50 % over 0.25 of strain, so its
    // mean needs a longer window to be a measurement rather than a draw.
    for (p, strain, settled) in [(5.0e3, 1.5, 0.5), (5.0e4, 1.5, 0.5), (5.0e2, 3.0, 1.0)] {
        let (rms, p_mean) = servo_envelope(p, strain, settled);
        println!(
            "P = {p:e} Pa: plate v_z r.m.s. per quarter of the shear {rms:?} m/s, ⟨P_w⟩ = {p_mean:.4e} Pa"
        );
        assert!(
            rms[3] <= 2.0 * rms[0].max(rms[1]) + 1e-6,
            "P = {p}: plate oscillation grows: {rms:?}"
        );
        assert!(
            rms.iter().all(|&r| r < 0.5 * 0.1),
            "P = {p}: plate saturates the servo speed: {rms:?}"
        );
        // A constant η answers a pressure error of ΔP with η·ΔP, so at low P the dilatancy after
        // shear onset takes longer to catch up: the mean is only loosely bounded here.
        assert!((p_mean - p).abs() < 0.3 * p, "P = {p}: ⟨P_w⟩ = {p_mean}");
    }
}

#[test]
fn checkpoint_resume_is_bitwise_identical() {
    let dir = tempfile::tempdir().unwrap();
    let plan = quiet_plan(dir.path(), 50);
    let steps = 3000;
    let mut straight = state(SMOKE);
    run::drive(&mut straight, &plan, Some(steps)).unwrap();

    let dir2 = tempfile::tempdir().unwrap();
    let plan2 = quiet_plan(dir2.path(), 50);
    let mut first = state(SMOKE);
    run::drive(&mut first, &plan2, Some(steps / 2)).unwrap();
    // drive() leaves a checkpoint; continue from the file alone.
    let mut resumed = run::resume(&run::checkpoint_path(dir2.path())).unwrap();
    run::drive(&mut resumed, &plan2, Some(steps / 2)).unwrap();

    let bits = |v: &[glam::DVec3]| {
        v.iter()
            .flat_map(|x| x.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(straight.world.step, resumed.world.step);
    assert_eq!(bits(&straight.world.pos), bits(&resumed.world.pos));
    assert_eq!(bits(&straight.world.vel), bits(&resumed.world.vel));
    assert_eq!(bits(&straight.world.omega), bits(&resumed.world.omega));
    assert_eq!(bits(&straight.world.springs), bits(&resumed.world.springs));
    assert_eq!(straight.series, resumed.series);
    // The time series on disk matches the checkpoint it was written with.
    let csv = std::fs::read_to_string(dir2.path().join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), resumed.series.len() + 1);
}

#[test]
fn every_output_is_written_and_readable() {
    let text = SMOKE.replace("[output]\ntimeseries_every = 50", "[output]\ntimeseries_every = 50\ndump_every = 1000\nsnapshot_every = 1000\nsnapshot_shear_only = false");
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::parse(&text, "smoke.toml").unwrap();
    let mut s = run::start(&scene, "smoke.toml", &text).unwrap().0;
    let plan = OutputPlan::from_scene(&scene, dir.path().to_path_buf());
    run::drive(&mut s, &plan, Some(2000)).unwrap();
    let frames = fivefold::io::dump::read_dump(dir.path().join("dump.0000002000.txt")).unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].positions.len(), s.world.len());
    assert_eq!(frames[0].periodic, [true, true, false]);
    let snap: fivefold::snapshot::Snapshot =
        fivefold::io::checkpoint::load(&dir.path().join("snap.0000002000.bin")).unwrap();
    assert_eq!(snap.step, 2000);
    assert_eq!(snap.n_free, s.world.n_free);
    // No temporary files are left behind.
    assert!(
        std::fs::read_dir(dir.path()).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp"))
    );
}

/// The lane-wise pair loop (the default) and the scalar one give bitwise the same shear run:
/// plates, periodic images, friction, the servo, rebuilds, sliding and opening contacts.
#[test]
fn lane_and_scalar_pair_loops_give_the_same_trajectory() {
    let run = |kernel: fivefold::dem::world::PairKernel| {
        let mut s = state(SMOKE);
        s.world.kernel = kernel;
        for _ in 0..3000 {
            s.world.step().unwrap();
        }
        s.world
    };
    let lanes = run(fivefold::dem::world::PairKernel::Lanes);
    let scalar = run(fivefold::dem::world::PairKernel::Scalar);
    let bits = |v: &[glam::DVec3]| {
        v.iter()
            .flat_map(|x| x.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert!(lanes.nlist.builds > 1, "the run must rebuild its list");
    assert!(lanes.last_contacts > 100);
    assert_eq!(bits(&lanes.pos), bits(&scalar.pos));
    assert_eq!(bits(&lanes.vel), bits(&scalar.vel));
    assert_eq!(bits(&lanes.omega), bits(&scalar.omega));
    assert_eq!(bits(&lanes.springs), bits(&scalar.springs));
    assert_eq!(bits(&lanes.force), bits(&scalar.force));
    // The loops' statistics agree too: the contact count, and the deepest overlap with its
    // pair, as the overlap check reports them once its limit is below every contact's.
    assert_eq!(lanes.last_contacts, scalar.last_contacts);
    let deepest = |mut w: fivefold::dem::World| {
        w.limits.max_overlap_ratio = 1e-12;
        w.limits.check_interval = 1;
        w.step().unwrap_err()
    };
    let (a, b) = (deepest(lanes), deepest(scalar));
    assert!(
        matches!(a, fivefold::dem::stability::BlowUp::Overlap { .. }),
        "{a:?}"
    );
    assert_eq!(a, b);
}

/// The smoke cell driven into its shear stage, where the servo moves the plate and the plate
/// carries the grains.
fn sheared() -> RunState {
    let dir = tempfile::tempdir().unwrap();
    let mut s = state(SMOKE);
    while s.stage_kind() != StageKind::Shear {
        run::drive(&mut s, &quiet_plan(dir.path(), 0), Some(500)).unwrap();
    }
    s
}

#[test]
fn advancing_many_steps_at_once_is_stepping_one_at_a_time() {
    let start = sheared().world;
    let steps = 1500u64;
    let run = |threads: usize, slices: &[u64]| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut w = start.clone();
        pool.install(|| {
            let mut done = 0;
            for &k in slices.iter().cycle() {
                let k = k.min(steps - done);
                if k == 0 {
                    break;
                }
                if k == 1 {
                    w.step().unwrap();
                } else {
                    w.advance(k).unwrap();
                }
                done += k;
            }
        });
        w
    };
    let one = run(2, &[1]);
    assert!(
        one.nlist.builds >= start.nlist.builds + 3,
        "the list was rebuilt {} times: the test must cross rebuilds",
        one.nlist.builds - start.nlist.builds
    );
    for (threads, slices) in [(2, &[1500][..]), (2, &[7, 1, 193, 50]), (1, &[333, 2])] {
        let w = run(threads, slices);
        assert_eq!(w.step, one.step);
        assert_eq!(
            w.nlist.builds, one.nlist.builds,
            "{threads} threads, {slices:?}"
        );
        assert_eq!(
            bits(&w.pos),
            bits(&one.pos),
            "{threads} threads, {slices:?}"
        );
        assert_eq!(bits(&w.vel), bits(&one.vel));
        assert_eq!(bits(&w.omega), bits(&one.omega));
        assert_eq!(bits(&w.springs), bits(&one.springs));
        assert_eq!(bits(&w.force), bits(&one.force));
        let plates = |w: &fivefold::dem::World| {
            let origins: Vec<_> = w.plates.iter().map(|p| p.origin).collect();
            bits(&origins)
        };
        assert_eq!(plates(&w), plates(&one));
        // The pairs' forces, which the steps inside a run at once do not store.
        let pair_forces = |w: &fivefold::dem::World| {
            let f: Vec<_> = (0..w.nlist.pairs.len()).map(|k| w.pair_force(k)).collect();
            bits(&f)
        };
        assert_eq!(pair_forces(&w), pair_forces(&one));
    }
}

#[test]
fn the_driver_runs_quiet_steps_at_once_and_changes_no_bit() {
    // From the start (through the compaction, whose window the plates feed step by step,
    // into the shear), and from within the shear.
    for (start, steps) in [(state(SMOKE), 8000u64), (sheared(), 4000)] {
        let run = |observer: &mut dyn run::RunObserver| {
            let dir = tempfile::tempdir().unwrap();
            let mut s = start.clone();
            let plan = OutputPlan {
                snapshot_every: 700,
                snapshot_shear_only: false,
                ..quiet_plan(dir.path(), 50)
            };
            run::drive_observed(&mut s, &plan, Some(steps), observer).unwrap();
            let snaps = std::fs::read_dir(dir.path())
                .unwrap()
                .filter(|e| {
                    e.as_ref()
                        .unwrap()
                        .file_name()
                        .to_string_lossy()
                        .starts_with("snap.")
                })
                .count();
            (s, snaps)
        };
        let mut calls = 0u64;
        let (batched, snaps_batched) = run(&mut run::OnStep(|_| calls += 1, 1000));
        let (stepwise, snaps_stepwise) = run(&mut run::OnStep(|_| {}, 1));
        assert!(
            calls < steps / 2,
            "{calls} calls of the observer: the driver ran no steps at once"
        );
        assert_eq!(
            batched.stage_kind(),
            StageKind::Shear,
            "the test must end in the shear"
        );
        assert_eq!(batched.world.step, stepwise.world.step);
        assert_eq!(bits(&batched.world.pos), bits(&stepwise.world.pos));
        assert_eq!(bits(&batched.world.vel), bits(&stepwise.world.vel));
        assert_eq!(bits(&batched.world.omega), bits(&stepwise.world.omega));
        assert_eq!(
            format!("{:?}", batched.series),
            format!("{:?}", stepwise.series)
        );
        assert_eq!(snaps_batched, snaps_stepwise);
    }
}
