//! Constructed cases with known answers.

use super::claims::{self, Thresholds, Verdict};
use super::dump::{hertz_contacts, snapshot_from_dump};
use super::gradient::NeighbourKind;
use super::grain::{FieldOptions, grain_fields};
use super::network::networks;
use super::profile;
use super::structure::{coordination_distribution, pair_distribution};
use super::{AnalysisOptions, analyze};
use crate::dem::material::{effective_youngs, sphere_mass};
use crate::dem::{Domain, Material};
use crate::io::dump::DumpFrame;
use crate::snapshot::{Contact, PlateState, Snapshot};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const A: f64 = 0.007;

/// A cubic lattice of nx × ny × nz grains of spacing A (jittered by `jitter` A), radius
/// 0.51 A, periodic in x, y; with a rough plate layer below and above when `plates`.
/// Velocities follow `vel(z)` (plates too), spins are zero.
fn packing(
    n: [usize; 3],
    jitter: f64,
    plates: bool,
    seed: u64,
    vel: impl Fn(DVec3) -> DVec3,
) -> Snapshot {
    let m = Material::SEED;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let r = 0.51 * A;
    let top = (n[2] + 1) as f64 * A;
    let mut pos = Vec::new();
    let mut body = Vec::new();
    let jit = |rng: &mut ChaCha8Rng| {
        DVec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ) * jitter
            * A
    };
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let p = DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 1.0) * A;
                pos.push(p + jit(&mut rng));
                body.push(0u8);
            }
        }
    }
    let n_free = pos.len();
    if plates {
        for (b, z) in [(1u8, 0.0), (2u8, top)] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    pos.push(DVec3::new((i as f64 + 0.5) * A, (j as f64 + 0.5) * A, z));
                    body.push(b);
                }
            }
        }
    }
    let nn = pos.len();
    let domain = Domain {
        lo: DVec3::new(0.0, 0.0, -0.6 * A),
        hi: DVec3::new(n[0] as f64 * A, n[1] as f64 * A, top + 0.6 * A),
        periodic: [true, true, false],
    };
    let pos: Vec<DVec3> = pos.iter().map(|p| domain.wrap(*p)).collect();
    let mut s = Snapshot {
        step: 0,
        time: 0.0,
        dt: 1e-6,
        domain,
        material: m,
        n_free,
        ids: (0..nn as u32).collect(),
        body,
        vel: pos.iter().map(|p| vel(*p)).collect(),
        pos,
        omega: vec![DVec3::ZERO; nn],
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
        contacts: vec![],
        plates: vec![],
    };
    if plates {
        let area = s.domain.area_normal_to(2);
        s.plates = vec![
            PlateState {
                name: "bottom".into(),
                z: 0.0,
                velocity: vel(DVec3::ZERO),
                force: DVec3::new(0.0, 0.3 * 1e4 * area, -1e4 * area),
            },
            PlateState {
                name: "top".into(),
                z: top,
                velocity: vel(DVec3::new(0.0, 0.0, top)),
                force: DVec3::new(0.0, -0.3 * 1e4 * area, 1e4 * area),
            },
        ];
    }
    s.contacts = hertz_contacts(&s);
    s
}

fn opts_contacts() -> FieldOptions {
    FieldOptions {
        neighbours: NeighbourKind::Contacts,
        ..FieldOptions::default()
    }
}

#[test]
fn rigid_translation_has_no_fluctuation_and_no_gradient() {
    let v0 = DVec3::new(0.3, -0.2, 0.05);
    let mut s = packing([4, 4, 5], 0.05, true, 1, |_| v0);
    let w0 = DVec3::new(1.0, 2.0, -3.0);
    for w in s.omega.iter_mut().take(s.n_free) {
        *w = w0;
    }
    for kind in [NeighbourKind::Voronoi, NeighbourKind::Contacts] {
        let g = grain_fields(
            &s,
            &FieldOptions {
                neighbours: kind,
                ..FieldOptions::default()
            },
        )
        .unwrap();
        assert_eq!(g.len(), 80);
        let scale = 0.5 * s.mass[0] * v0.length_squared();
        let mut fitted = 0;
        for k in 0..g.len() {
            assert!(g.dek[k].abs() < 1e-12 * scale, "dek {}", g.dek[k]);
            // Contact neighbours of a jittered lattice may be too few or coplanar: NaN.
            if g.shear_rate[k].is_finite() {
                fitted += 1;
                assert!(
                    g.shear_rate[k].abs() < 1e-9,
                    "{kind:?} rate {}",
                    g.shear_rate[k]
                );
            }
        }
        let need = if kind == NeighbourKind::Voronoi {
            80
        } else {
            20
        };
        assert!(fitted >= need, "{kind:?}: {fitted}");
    }
}

#[test]
fn rigid_rotation_has_no_velocity_gradient() {
    // A free cluster (no periodic wrap) spinning about an oblique axis through its centre.
    let omega = DVec3::new(0.4, -1.0, 2.0);
    let c = DVec3::new(2.0, 2.0, 3.0) * A;
    let mut s = packing([4, 4, 5], 0.1, false, 2, |p| omega.cross(p - c));
    s.domain.periodic = [false, false, false];
    s.domain.lo = DVec3::splat(-A);
    s.domain.hi = DVec3::splat(8.0 * A);
    s.contacts = hertz_contacts(&s);
    let g = grain_fields(&s, &FieldOptions::default()).unwrap();
    let mut fitted = 0;
    for k in 0..g.len() {
        if g.shear_rate[k].is_finite() {
            fitted += 1;
            assert!(
                g.shear_rate[k] < 1e-9 * omega.length(),
                "{}",
                g.shear_rate[k]
            );
        }
    }
    assert!(fitted > 70, "{fitted}");
}

#[test]
fn linear_shear_gives_the_imposed_rate_and_uniform_layers_no_fluctuation() {
    let rate = 12.5;
    // Unjittered layers: each z bin holds one layer of equal v_y.
    let s = packing([4, 4, 6], 0.0, true, 3, |p| {
        DVec3::new(0.0, rate * p.z, 0.0)
    });
    let g = grain_fields(&s, &opts_contacts()).unwrap();
    for k in 0..g.len() {
        assert!(
            (g.shear_rate[k] - rate).abs() < 1e-9 * rate,
            "{}",
            g.shear_rate[k]
        );
        assert!(g.dek[k].abs() < 1e-20, "{}", g.dek[k]);
    }
    // Jittered: the least-squares fit of an exactly linear field is exact with any neighbours.
    let s = packing([5, 5, 6], 0.12, true, 4, |p| {
        DVec3::new(0.0, rate * p.z, 0.0)
    });
    let g = grain_fields(&s, &FieldOptions::default()).unwrap();
    let ok = (0..g.len())
        .filter(|&k| (g.shear_rate[k] - rate).abs() < 1e-8 * rate)
        .count();
    assert_eq!(ok, g.len());
    // Profile of v_y is linear in z.
    let p = profile::profiles(&[&g], 1.0, &[profile::VY]);
    let vy = p.means("v_y");
    for (z, v) in p.z.iter().zip(&vy) {
        if v.is_finite() && *z > 1.0 {
            let d = g.slab.unwrap().d_mean;
            assert!((v - rate * z * d).abs() < 0.7 * rate * d, "z {z} v {v}");
        }
    }
}

#[test]
fn pressed_pair_stores_the_hertz_energy_half_each() {
    let m = Material::SEED;
    let (r, delta) = (0.0035, 2e-5);
    let frame = DumpFrame {
        timestep: 7,
        lo: [0.0; 3],
        hi: [0.1, 0.1, 0.1],
        periodic: [true, true, false],
        ids: vec![1, 2],
        types: vec![1, 1],
        positions: vec![[0.05, 0.05, 0.05], [0.05 + 2.0 * r - delta, 0.05, 0.05]],
        radii: vec![r, r],
        ..Default::default()
    };
    let s = snapshot_from_dump(&frame, &m, &crate::io::roles::TypeRoles::fivefold());
    assert_eq!(s.n_free, 2);
    assert!(s.plates.is_empty());
    assert_eq!(s.contacts.len(), 1);
    let c = &s.contacts[0];
    // Independent of the code under test: k_n = 4/3 √R_eff E_eff, U = 2/5 k_n δ^{5/2}.
    let kn = 4.0 / 3.0 * (r / 2.0).sqrt() * effective_youngs(&m, &m);
    let u = 0.4 * kn * delta.powf(2.5);
    assert!((c.overlap - delta).abs() < 1e-12);
    assert!((c.elastic_energy - u).abs() < 1e-9 * u);
    assert!((c.normal_force - kn * delta.powf(1.5)).abs() < 1e-9 * c.normal_force);
    // Force on i (the left grain) points away from j.
    assert!(c.force.x < 0.0);
    let e = super::grain::grain_elastic_energy(&s);
    assert!((e[0] - 0.5 * u).abs() < 1e-9 * u && (e[1] - 0.5 * u).abs() < 1e-9 * u);
}

#[test]
fn dump_plate_types_become_plates() {
    let m = Material::SEED;
    let frame = DumpFrame {
        timestep: 1,
        lo: [0.0; 3],
        hi: [0.1, 0.1, 0.1],
        periodic: [true, true, false],
        ids: vec![1, 2, 3, 4],
        types: vec![3, 1, 2, 1],
        positions: vec![
            [0.01, 0.01, 0.09],
            [0.05, 0.05, 0.05],
            [0.01, 0.01, 0.0],
            [0.02, 0.05, 0.05],
        ],
        radii: vec![0.003; 4],
        velocities: Some(vec![[0.0, 1.0, 0.0], [0.0; 3], [0.0; 3], [0.0; 3]]),
        ..Default::default()
    };
    let s = snapshot_from_dump(&frame, &m, &crate::io::roles::TypeRoles::fivefold());
    assert_eq!(s.n_free, 2);
    assert_eq!(s.body, vec![0, 0, 1, 2]);
    assert_eq!(s.ids, vec![1, 3, 2, 0]);
    assert!(s.mass[2].is_infinite() && s.mass[0].is_finite());
    assert_eq!(s.plates.len(), 2);
    assert_eq!(s.plates[1].velocity.y, 1.0);
    assert_eq!(s.plates[1].z, 0.09);
}

#[test]
fn lattice_has_its_gr_peaks_and_coordination() {
    let nz = 6;
    let s = packing([6, 6, nz], 0.0, false, 5, |_| DVec3::ZERO);
    let g = grain_fields(&s, &opts_contacts()).unwrap();
    let dist = coordination_distribution(&g.coordination);
    assert_eq!(dist.len(), 7);
    assert!((dist[5] - 2.0 / nz as f64).abs() < 1e-12);
    assert!((dist[6] - (nz - 2) as f64 / nz as f64).abs() < 1e-12);
    let d = 1.02 * A;
    let gr = pair_distribution(&s.domain, &s.pos[..s.n_free], d, 2.9, 0.02);
    let at = |r_over_a: f64| {
        let x = r_over_a * A / d;
        let k =
            gr.r.iter()
                .position(|r| (r - x).abs() <= 0.01 + 1e-12)
                .unwrap();
        gr.g[k - 1]
            .max(gr.g[k])
            .max(gr.g.get(k + 1).copied().unwrap_or(0.0))
    };
    for (k, (r, v)) in gr.r.iter().zip(&gr.g).enumerate() {
        let ra = r * d / A;
        let near = [
            1.0,
            2f64.sqrt(),
            3f64.sqrt(),
            2.0,
            5f64.sqrt(),
            6f64.sqrt(),
            8f64.sqrt(),
        ]
        .iter()
        .any(|p| (ra - p).abs() < 0.03);
        if !near {
            assert_eq!(*v, 0.0, "bin {k} r/a {ra}");
        }
    }
    assert!(at(1.0) > 5.0 && at(2f64.sqrt()) > 3.0 && at(3f64.sqrt()) > 2.0);
}

#[test]
fn uniform_gas_has_unit_gr_in_a_slab() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let domain = Domain {
        lo: DVec3::ZERO,
        hi: DVec3::new(10.0, 10.0, 6.0),
        periodic: [true, true, false],
    };
    let pos: Vec<DVec3> = (0..6000)
        .map(|_| {
            DVec3::new(
                rng.gen_range(0.0..10.0),
                rng.gen_range(0.0..10.0),
                rng.gen_range(0.0..6.0),
            )
        })
        .collect();
    let gr = pair_distribution(&domain, &pos, 1.0, 3.0, 0.25);
    for (r, g) in gr.r.iter().zip(&gr.g) {
        if *r > 0.5 {
            assert!((g - 1.0).abs() < 0.06, "r {r} g {g}");
        }
    }
}

fn contact(i: u32, j: u32, n: DVec3, l: f64, force_on_i: DVec3) -> Contact {
    Contact {
        i,
        j,
        normal: n,
        branch: n * l,
        overlap: 1e-5,
        normal_force: (-force_on_i.dot(n)).max(0.0),
        force: force_on_i,
        elastic_energy: 0.0,
    }
}

#[test]
fn strong_network_carrying_all_shear_has_share_one() {
    let mut s = packing([3, 3, 3], 0.0, false, 6, |_| DVec3::ZERO);
    let z = DVec3::Z;
    // Two strong contacts with a tangential (y) force along a z branch; six weak normal-only.
    s.contacts = vec![
        contact(0, 9, z, A, DVec3::new(0.0, 3.0, -10.0)),
        contact(1, 10, z, A, DVec3::new(0.0, 3.0, -10.0)),
    ];
    for k in 2..8u32 {
        s.contacts
            .push(contact(k, k + 9, z, A, DVec3::new(0.0, 0.0, -1.0)));
    }
    let v = 1e-6;
    let n = networks(&s, v);
    assert!((n.threshold - 26.0 / 8.0).abs() < 1e-12);
    assert_eq!(n.strong.count, 2);
    assert!((n.strong.count_share - 0.25).abs() < 1e-12);
    assert!((n.strong.shear_share - 1.0).abs() < 1e-12);
    assert!(n.weak.shear_share.abs() < 1e-12);
    assert!((n.strong.force_share - 20.0 / 26.0).abs() < 1e-12);
    // σ_yz = (1/V) Σ f_y l_z with f = −force: 2 × (−3) A / V, symmetrised → half.
    assert!((n.all.shear - 0.5 * (-6.0 * A / v)).abs() < 1e-9 * (6.0 * A / v));
    // All normals along z: the fabric deviator norm is √(2/3).
    assert!((n.all.anisotropy - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
    let th = Thresholds::default();
    let c = claims::sfn_backbone(
        n.strong.count_share,
        n.strong.shear_share,
        n.strong.force_share,
        n.all.shear,
        n.all.pressure,
        &th,
    );
    assert_eq!(c.verdict, Verdict::Holds, "{c:?}");
    // Move the shear onto the weak contacts: the claim fails.
    for c in s.contacts.iter_mut() {
        if c.normal_force > 5.0 {
            c.force.y = 0.0;
        } else {
            c.force.y = 1.0;
        }
    }
    let n = networks(&s, v);
    assert!(n.strong.shear_share.abs() < 1e-12);
    let c = claims::sfn_backbone(
        n.strong.count_share,
        n.strong.shear_share,
        n.strong.force_share,
        n.all.shear,
        n.all.pressure,
        &th,
    );
    assert_eq!(c.verdict, Verdict::DoesNotHold);
    // No shear at all: inconclusive.
    for c in s.contacts.iter_mut() {
        c.force.y = 0.0;
    }
    let n = networks(&s, v);
    let c = claims::sfn_backbone(
        n.strong.count_share,
        n.strong.shear_share,
        n.strong.force_share,
        n.all.shear,
        n.all.pressure,
        &th,
    );
    assert_eq!(c.verdict, Verdict::Inconclusive);
}

#[test]
fn heterogeneity_and_change_verdicts_flip() {
    let th = Thresholds::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let spread: Vec<f64> = (0..500).map(|_| rng.gen_range(0.1..0.6)).collect();
    let narrow: Vec<f64> = (0..500).map(|_| 0.4 + rng.gen_range(-0.01..0.01)).collect();
    let prof_var = [0.2, 0.4, 0.3, 0.45, 0.25];
    let prof_flat = [0.4, 0.4001, 0.3999, 0.4, 0.4];
    let sems = [0.005; 5];
    assert_eq!(
        claims::heterogeneity(&spread, &prof_var, &sems, &th).verdict,
        Verdict::Holds
    );
    assert_eq!(
        claims::heterogeneity(&narrow, &prof_flat, &sems, &th).verdict,
        Verdict::DoesNotHold
    );
    let shifted: Vec<f64> = narrow.iter().map(|v| v * 1.2).collect();
    assert_eq!(
        claims::change_with_shear(&narrow, 0.0, &shifted, (1.0, 2.0), 5, &th).verdict,
        Verdict::Holds
    );
    assert_eq!(
        claims::change_with_shear(&narrow, 0.0, &narrow, (1.0, 2.0), 5, &th).verdict,
        Verdict::DoesNotHold
    );
    assert_eq!(
        claims::change_with_shear(&narrow, 0.0, &shifted, (0.0, 0.0), 1, &th).verdict,
        Verdict::Inconclusive
    );
}

fn is_png(path: &std::path::Path) -> bool {
    let b = std::fs::read(path).unwrap_or_default();
    b.len() > 4000 && b.starts_with(&[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a])
}

/// A sheared jittered packing whose spins are set from the measured LFFS: ω ∝ (1 − LFFS)
/// (small LFFS spins fast, as the seed claims) or ω ∝ LFFS (the opposite).
fn spun_run(anti: bool) -> Vec<Snapshot> {
    let rate = 10.0;
    let mut snaps = Vec::new();
    for (k, jitter) in [0.02, 0.15, 0.15].into_iter().enumerate() {
        let mut s = packing([6, 6, 12], jitter, true, 10 + k as u64, |p| {
            DVec3::new(0.0, rate * p.z, 0.0)
        });
        let g = grain_fields(&s, &FieldOptions::default()).unwrap();
        for i in 0..s.n_free {
            let l = g.lffs[i];
            let mag = if anti { 50.0 * (1.0 - l) } else { 50.0 * l };
            s.omega[i] = DVec3::new(mag, 0.0, 0.0);
        }
        s.step = 1000 * k as u64;
        s.time = 0.01 * k as f64;
        snaps.push(s);
    }
    snaps
}

#[test]
fn analyze_writes_tables_figures_and_flips_the_spin_verdict() {
    let opts = AnalysisOptions {
        wall_exclusion: 1.0,
        ..AnalysisOptions::default()
    };
    let dir = tempfile::tempdir().unwrap();
    // FIVEFOLD_ANALYSIS_OUT=<folder> keeps this run's outputs for inspection.
    let kept = std::env::var_os("FIVEFOLD_ANALYSIS_OUT").map(std::path::PathBuf::from);
    let dir_path = kept.clone().unwrap_or_else(|| dir.path().to_path_buf());
    let good = analyze(&spun_run(true), None, &dir_path, &opts).unwrap();
    let dir = dir_path;
    for name in [
        "profiles.png",
        "lffs_bins.png",
        "timeseries.png",
        "gr.png",
        "coordination.png",
        "force_networks.png",
        "fabric.png",
        "history.png",
        "lffs_autocorrelation.png",
        "region_correlations.png",
    ] {
        assert!(is_png(&dir.join(name)), "{name}");
    }
    for name in [
        "report.md",
        "profiles.csv",
        "lffs_bins.csv",
        "lffs_correlations.csv",
        "snapshot_series.csv",
        "force_networks.csv",
        "gr.csv",
        "coordination_distribution.csv",
        "grains_last.csv",
        "claims.csv",
        "history.csv",
        "lffs_autocorrelation.csv",
        "region_correlations.csv",
    ] {
        let p = dir.join(name);
        assert!(
            std::fs::metadata(&p).map(|m| m.len() > 20).unwrap_or(false),
            "{name}"
        );
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("Claim 3") && md.contains("Verdict"));
    // Strain from the plate velocities: 10 /s × 0.01 s per snapshot.
    assert!(
        (good.rows[2].strain - 0.2).abs() < 1e-9,
        "{}",
        good.rows[2].strain
    );
    let spin = |r: &super::Report| {
        r.correlations
            .iter()
            .find(|c| c.field.key == "spin")
            .unwrap()
            .clone()
    };
    let s = spin(&good);
    assert!(s.spearman < -0.9, "{s:?}");
    assert_eq!(s.verdict, Verdict::Holds, "{s:?}");
    // By region, the spin field alone is set from LFFS: it holds, the untouched fields do not.
    let region_spin = |r: &super::Report| -> Vec<f64> {
        r.referee
            .regions
            .iter()
            .filter(|x| super::referee::REGION_FIELDS[x.field].key == "spin")
            .map(|x| x.partial.estimate)
            .collect()
    };
    assert!(
        region_spin(&good).iter().all(|r| *r < -0.9),
        "{:?}",
        region_spin(&good)
    );
    assert!(good.claim("3").unwrap().measured.contains("|ω|: partial"));
    assert!(good.claim("3").unwrap().measured.contains("→ holds"));
    // Linear shear: the local shear rate is the imposed one everywhere.
    let rate = good.lffs_bins[0].fields[0].1.mean;
    assert!((rate - 10.0).abs() < 1e-6, "{rate}");

    let dir2 = tempfile::tempdir().unwrap();
    let bad = analyze(&spun_run(false), None, dir2.path(), &opts).unwrap();
    let s = spin(&bad);
    assert!(s.spearman > 0.9);
    assert_eq!(s.verdict, Verdict::DoesNotHold);
    assert_eq!(bad.claim("3").unwrap().verdict, Verdict::DoesNotHold);
    assert!(region_spin(&bad).iter().all(|r| *r > 0.9));
    let md = std::fs::read_to_string(dir2.path().join("report.md")).unwrap();
    assert!(md.contains("does not hold"));
}

#[test]
fn run_folder_round_trip_through_cmd_analyze() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    for (k, s) in spun_run(true).iter().enumerate() {
        crate::io::checkpoint::save(&run.join(format!("snap.{k:06}.bin")), s).unwrap();
    }
    let out = dir.path().join("out");
    crate::cmd::analyze::run(&[run], &out, None).unwrap();
    assert!(out.join("report.md").exists());
    // A dump of the same state is read too.
    let s = &spun_run(true)[2];
    let dump = dir.path().join("d.txt");
    std::fs::write(&dump, crate::io::dump_text(s)).unwrap();
    let out2 = dir.path().join("out2");
    crate::cmd::analyze::run(&[dump], &out2, None).unwrap();
    assert!(is_png(&out2.join("profiles.png")));
}

#[test]
fn analyses_snapshots_of_the_engine() {
    use crate::scene::{DEFAULT_SCENE, Scene};
    let scene = Scene::parse(DEFAULT_SCENE, "default.toml").unwrap();
    let mut st = crate::run::RunState::new(scene.build("default.toml").unwrap(), "d", "");
    let mut snaps = Vec::new();
    for _ in 0..2 {
        for _ in 0..300 {
            st.advance().unwrap();
        }
        snaps.push(st.snapshot());
    }
    let s = &snaps[1];
    assert!(s.n_free > 2000 && s.plates.len() == 2 && s.len() > s.n_free);
    let dir = tempfile::tempdir().unwrap();
    let r = analyze(
        &snaps,
        Some(&st.series),
        dir.path(),
        &AnalysisOptions::default(),
    )
    .unwrap();
    assert_eq!(r.rows.len(), 2);
    let row = &r.rows[1];
    assert!(row.lffs_mean > 0.0 && row.lffs_mean < 1.0, "{row:?}");
    assert!(row.phi_global > 0.0 && row.phi_global < 0.75, "{row:?}");
    let ids: Vec<&str> = r.claims.iter().map(|c| c.id).collect();
    assert_eq!(ids, ["1", "2a", "2b", "3", "4a", "4b"]);
    assert!(is_png(&dir.path().join("profiles.png")));
}

/// Strains come from the time series where it covers the snapshots and carry on from the
/// nearest covered snapshot by the plates' motion outside it, where they had taken the
/// series' first or last strain.
#[test]
fn strains_beyond_the_series_carry_on_by_the_plates() {
    use super::series::{StrainSource, snapshot_strains};
    use crate::observe::SeriesRow;
    let rate = 10.0;
    let snaps: Vec<Snapshot> = (0..4)
        .map(|k| {
            let mut s = packing([3, 3, 4], 0.0, true, 1, |p| {
                DVec3::new(0.0, rate * p.z, 0.0)
            });
            s.step = 1000 * k;
            s.time = 0.01 * k as f64;
            s
        })
        .collect();
    let row = |step: u64, strain: f64| SeriesRow {
        step,
        time: step as f64 * 1e-5,
        strain,
        ..SeriesRow::default()
    };
    let close = |g: &[f64], want: [f64; 4]| g.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12);
    // the plates shear at 10 /s: 0.1 of strain from one snapshot to the next
    let (g, src) = snapshot_strains(&snaps, Some(&[row(1000, 5.0), row(2000, 5.1)]));
    assert_eq!(src, StrainSource::SeriesExtended { beyond: 2 });
    assert!(close(&g, [4.9, 5.0, 5.1, 5.2]), "{g:?}");
    let (g, src) = snapshot_strains(&snaps, Some(&[row(0, 1.0), row(3000, 1.6)]));
    assert_eq!(src, StrainSource::Series);
    assert!(close(&g, [1.0, 1.2, 1.4, 1.6]), "{g:?}");
    // a series that covers none of them: the plates alone, from 0
    for series in [None, Some(&[row(10_000, 7.0)][..])] {
        let (g, src) = snapshot_strains(&snaps, series);
        assert_eq!(src, StrainSource::PlateVelocity);
        assert!(close(&g, [0.0, 0.1, 0.2, 0.3]), "{g:?}");
    }
}
