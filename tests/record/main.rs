//! Rerun recording: writes constructed snapshots and series rows to a temporary .rrd, reads the
//! file back with the SDK's own decoder and checks entities, instance counts and timelines.
#![cfg(feature = "rerun")]

use fivefold::dem::material::sphere_mass;
use fivefold::dem::{Domain, Material};
use fivefold::observe::{SeriesRow, StageKind};
use fivefold::record::{Coloring, RecordOptions, Recorder, tmp_path};
use fivefold::snapshot::{Contact, PlateState, Snapshot};
use glam::DVec3;

mod live;
mod receiver;
mod vtk;

use receiver::read_back;

const A: f64 = 0.01;
const N: [usize; 3] = [4, 4, 3];

/// A jittered lattice of grains between two plate layers, with a contact between lattice
/// neighbours (normal forces spread over 0.1..3 N), plate–grain contacts, and plate–plate
/// contacts that the networks must leave out.
fn snapshot(step: u64, seed: u64) -> Snapshot {
    let m = Material::SEED;
    let r = 0.5 * A;
    let mut pos = Vec::new();
    let mut body = Vec::new();
    let idx = |i: usize, j: usize, k: usize| (k * N[1] + j) * N[0] + i;
    let mut h = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut rnd = move || {
        h ^= h << 13;
        h ^= h >> 7;
        h ^= h << 17;
        (h >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for k in 0..N[2] {
        for j in 0..N[1] {
            for i in 0..N[0] {
                let p = DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 1.0) * A;
                pos.push(p + DVec3::new(rnd(), rnd(), rnd()) * 0.05 * A);
                body.push(0u8);
            }
        }
    }
    let n_free = pos.len();
    let top = (N[2] + 1) as f64 * A;
    for (b, z) in [(1u8, 0.0), (2u8, top)] {
        for j in 0..N[1] {
            for i in 0..N[0] {
                pos.push(DVec3::new((i as f64 + 0.5) * A, (j as f64 + 0.5) * A, z));
                body.push(b);
            }
        }
    }
    let nn = pos.len();
    let domain = Domain {
        lo: DVec3::new(0.0, 0.0, -0.6 * A),
        hi: DVec3::new(N[0] as f64 * A, N[1] as f64 * A, top + 0.6 * A),
        periodic: [true, true, false],
    };
    let mut contacts = Vec::new();
    let mut push = |a: usize, b: usize, f: f64| {
        let branch = domain.delta(pos[a], pos[b]);
        contacts.push(Contact {
            i: a as u32,
            j: b as u32,
            normal: branch.normalize_or_zero(),
            branch,
            overlap: 1e-5,
            normal_force: f,
            force: -branch.normalize_or_zero() * f,
            elastic_energy: 1e-6,
        });
    };
    for k in 0..N[2] {
        for j in 0..N[1] {
            for i in 0..N[0] {
                let a = idx(i, j, k);
                if i + 1 < N[0] {
                    push(a, idx(i + 1, j, k), 0.1 + (a % 7) as f64 * 0.4);
                }
                if k + 1 < N[2] {
                    push(a, idx(i, j, k + 1), 0.2 + (a % 5) as f64 * 0.5);
                }
            }
        }
    }
    // Bottom plate under the first layer, and two plate–plate contacts.
    for j in 0..N[1] {
        for i in 0..N[0] {
            push(idx(i, j, 0), n_free + j * N[0] + i, 1.0);
        }
    }
    push(n_free, n_free + 1, 5.0);
    push(n_free + 2, n_free + 3, 5.0);
    let area = domain.area_normal_to(2);
    Snapshot {
        step,
        time: step as f64 * 1e-6,
        dt: 1e-6,
        domain,
        material: m,
        n_free,
        ids: (0..nn as u32).collect(),
        body,
        vel: pos
            .iter()
            .map(|p| DVec3::new(0.0, p.z / top, 0.0))
            .collect(),
        omega: (0..nn).map(|k| DVec3::new(k as f64, 0.0, 1.0)).collect(),
        force: vec![DVec3::ZERO; nn],
        radius: vec![r; nn],
        mass: (0..nn)
            .map(|k| {
                if k < n_free {
                    sphere_mass(r, &m)
                } else {
                    f64::INFINITY
                }
            })
            .collect(),
        contacts,
        plates: vec![
            PlateState {
                name: "bottom".into(),
                z: 0.0,
                velocity: DVec3::ZERO,
                force: DVec3::new(0.0, 0.0, -1e4 * area),
            },
            PlateState {
                name: "top".into(),
                z: top,
                velocity: DVec3::new(0.0, 1.0, 0.0),
                force: DVec3::new(0.0, -0.5e4 * area, 1e4 * area),
            },
        ],
        pos,
    }
}

fn row(step: u64, stage: StageKind) -> SeriesRow {
    SeriesRow {
        step,
        time: step as f64 * 1e-6,
        stage,
        p_wall: 1e4 + step as f64,
        mu_eff: 0.3,
        kinetic: 1e-3,
        coordination: 4.5,
        ..SeriesRow::default()
    }
}

#[test]
fn recording_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/run.rrd");
    let mut rec = Recorder::create(&path).expect("create recorder");
    assert!(tmp_path(&path).exists(), "writes to FILE.tmp first");
    assert!(!path.exists(), "nothing under the final name before finish");

    let steps = [0u64, 100, 200];
    let snaps: Vec<Snapshot> = steps
        .iter()
        .enumerate()
        .map(|(k, &s)| snapshot(s, k as u64 + 1))
        .collect();
    let opts = [
        RecordOptions::default(),
        RecordOptions {
            coloring: Coloring::Vy,
            ..RecordOptions::default()
        },
        RecordOptions {
            lffs: true,
            ..RecordOptions::default()
        },
    ];
    for (s, o) in snaps.iter().zip(&opts) {
        rec.log_snapshot(s, o).expect("log snapshot");
    }
    let rows: Vec<SeriesRow> = (0..6)
        .map(|k| {
            let stage = if k >= 3 {
                StageKind::Shear
            } else {
                StageKind::Compaction
            };
            row(k * 40, stage)
        })
        .collect();
    for r in &rows {
        rec.log_series(r).expect("log series");
    }
    assert_eq!((rec.frames(), rec.rows()), (3, 6));
    let done = rec.finish().expect("finish");
    assert_eq!(done.file.as_deref(), Some(path.as_path()));
    assert!(done.live.is_none() && done.events.is_empty());
    assert!(
        path.exists() && !tmp_path(&path).exists(),
        "renamed on finish"
    );

    let log = read_back(&path);
    let names: Vec<&String> = log.keys().collect();
    eprintln!("entities: {names:?}");
    for e in [
        "/grains",
        "/walls",
        "/network/strong",
        "/network/weak",
        "/box",
        "/series/p_wall",
        "/series/mu_eff",
        "/series/kinetic_energy",
        "/series/coordination",
        "/series/mean_lffs",
        "/log",
    ] {
        assert!(log.contains_key(e), "entity {e} missing; have {names:?}");
    }

    let s0 = &snaps[0];
    let n = s0.n_free;
    let walls = s0.len() - n;
    let grains = &log["/grains"];
    assert_eq!(grains.counts["Points3D:positions"], vec![n; 3]);
    assert_eq!(grains.counts["Points3D:radii"], vec![n; 3]);
    assert_eq!(grains.counts["Points3D:colors"], vec![n; 3]);
    for f in ["spin", "vx", "vy", "vz", "coordination"] {
        assert_eq!(grains.counts[f], vec![n; 3], "field {f}");
    }
    // LFFS only in the frame that asked for it.
    assert_eq!(grains.counts["lffs"], vec![n]);
    assert!(grains.timelines.contains("step") && grains.timelines.contains("sim_time"));
    let mut gs = grains.steps.clone();
    gs.sort_unstable();
    gs.dedup();
    assert_eq!(gs, vec![0, 100, 200]);

    assert_eq!(log["/walls"].counts["Points3D:positions"], vec![walls; 3]);

    // Networks: every contact with a grain, split at the mean normal force; plate–plate
    // contacts left out.
    let nf = n as u32;
    let grain_contacts: Vec<&Contact> = s0
        .contacts
        .iter()
        .filter(|c| c.i < nf || c.j < nf)
        .collect();
    assert_eq!(grain_contacts.len() + 2, s0.contacts.len());
    let mean =
        grain_contacts.iter().map(|c| c.normal_force).sum::<f64>() / grain_contacts.len() as f64;
    let n_strong = grain_contacts
        .iter()
        .filter(|c| c.normal_force > mean)
        .count();
    let strong = &log["/network/strong"].counts["LineStrips3D:strips"];
    let weak = &log["/network/weak"].counts["LineStrips3D:strips"];
    assert_eq!(strong, &vec![n_strong; 3]);
    assert_eq!(weak, &vec![grain_contacts.len() - n_strong; 3]);
    assert!(n_strong > 0 && n_strong < grain_contacts.len());
    for k in 0..3 {
        assert_eq!(strong[k] + weak[k], grain_contacts.len());
    }

    assert_eq!(log["/box"].counts["Boxes3D:half_sizes"], vec![1; 3]);
    for e in [
        "/series/p_wall",
        "/series/mu_eff",
        "/series/kinetic_energy",
        "/series/coordination",
    ] {
        assert_eq!(log[e].counts["Scalars:scalars"], vec![1; rows.len()], "{e}");
        let mut st = log[e].steps.clone();
        st.sort_unstable();
        assert_eq!(st, rows.iter().map(|r| r.step as i64).collect::<Vec<_>>());
    }
    assert_eq!(log["/series/mean_lffs"].counts["Scalars:scalars"], vec![1]);
    // One text entry per stage change: compaction at 0, shear at 120.
    assert_eq!(log["/log"].counts["TextLog:text"].len(), 2);
}

#[test]
fn unfinished_recording_never_takes_the_final_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.rrd");
    {
        let mut rec = Recorder::create(&path).unwrap();
        rec.log_snapshot(&snapshot(10, 3), &RecordOptions::default())
            .unwrap();
        // Dropped without finish: an interrupted run.
    }
    assert!(
        !path.exists(),
        "an unfinished recording must not appear under the final name"
    );
    assert!(tmp_path(&path).exists());
    // What was logged is still readable.
    let log = read_back(&tmp_path(&path));
    assert!(log.contains_key("/grains"));
}
