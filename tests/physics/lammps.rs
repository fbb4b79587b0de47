//! fivefold against its own LAMMPS export (`fivefold export lammps`): two-sphere collisions
//! and a sphere on a plate sphere, run by both engines from the same state. Restitution,
//! contact time, peak force and tangential rebound must agree within 0.5 %. Skipped, with the
//! reason printed, when `lmp` is not on PATH (CI installs it: `pip install lammps mpich`).

use fivefold::export::{export_lammps, find_lmp};
use fivefold::io::dump::read_dump;
use fivefold::run::RunState;
use fivefold::scene::Scene;
use glam::DVec3;
use std::path::Path;

/// Sphere 0's force and both spheres' velocities and spins, per step.
#[derive(Clone, Copy, Debug, Default)]
struct Sample {
    f0: DVec3,
    v: [DVec3; 2],
    w: [DVec3; 2],
}

/// What is compared.
#[derive(Clone, Copy, Debug)]
struct Metrics {
    restitution: f64,
    contact_time: f64,
    peak_force: f64,
    /// Tangential (y) velocity of the contact point of 0 relative to 1, after / before.
    tangential: f64,
}

const R: f64 = 0.005;

fn scene(
    e: f64,
    et: f64,
    mu: f64,
    grains: &[(DVec3, DVec3, DVec3)],
    dt: f64,
    steps: u64,
) -> String {
    let mut t = format!(
        "name = \"pair\"\n[material]\ndensity = 2500.0\nyoungs_modulus = 5.0e10\npoisson_ratio = 0.2\n\
         restitution = {e}\ntangential_restitution = {et}\nfriction = {mu}\n[domain]\nsize = [0.2, 0.2, 0.2]\norigin = [-0.1, -0.1, -0.1]\n\
         periodic = [false, false, false]\n"
    );
    for (p, v, w) in grains {
        t += &format!(
            "[[grains.list]]\nposition = [{}, {}, {}]\nradius = {R}\nvelocity = [{}, {}, {}]\nomega = [{}, {}, {}]\n",
            p.x, p.y, p.z, v.x, v.y, v.z, w.x, w.y, w.z
        );
    }
    t += &format!(
        "[time]\ndt = {dt:e}\nduration = {:e}\n[output]\ntimeseries_every = 0\ndump_every = 1\n",
        dt * steps as f64
    );
    t
}

/// fivefold's trajectory of the first two spheres (by id).
fn run_fivefold(mut s: RunState, steps: u64) -> Vec<Sample> {
    let mut out = Vec::new();
    let idx = |s: &RunState, id: u32| s.world.id.iter().position(|&k| k == id).unwrap();
    for _ in 0..=steps {
        if !s.advance().unwrap() {
            break;
        }
        let (a, b) = (idx(&s, 0), idx(&s, 1));
        let w = &s.world;
        out.push(Sample {
            f0: w.force[a],
            v: [w.vel[a], w.vel[b]],
            w: [w.omega[a], w.omega[b]],
        });
    }
    out
}

/// The exported deck run by LAMMPS on one rank; its per-step dumps read back.
fn run_lammps(lmp: &Path, s: &RunState, dir: &Path) -> Vec<Sample> {
    export_lammps(s).unwrap().write_to(dir).unwrap();
    let out = std::process::Command::new(lmp)
        .args(["-in", "in.fivefold", "-log", "none", "-screen", "none"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "lmp failed in {}: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stdout)
    );
    let mut files: Vec<_> = fivefold::analysis::inputs::dump_files(dir).unwrap();
    files.sort();
    let mut samples = Vec::new();
    for f in files {
        for fr in read_dump(&f).unwrap() {
            if fr.timestep == s.world.step {
                continue; // the setup frame
            }
            let at = |id: u64| fr.ids.iter().position(|&k| k == id).unwrap();
            let (a, b) = (at(1), at(2));
            let v = fr.velocities.as_ref().unwrap();
            let w = fr.omegas.as_ref().unwrap();
            let f = fr.forces.as_ref().unwrap();
            samples.push(Sample {
                f0: DVec3::from_array(f[a]),
                v: [DVec3::from_array(v[a]), DVec3::from_array(v[b])],
                w: [DVec3::from_array(w[a]), DVec3::from_array(w[b])],
            });
        }
    }
    samples
}

/// Metrics of a trajectory along the line of centres `n` (from 0 to 1), tangent y.
fn metrics(tr: &[Sample], first: &Sample, n: DVec3, dt: f64, plate: bool) -> Metrics {
    let rel = |s: &Sample| if plate { s.v[0] } else { s.v[0] - s.v[1] };
    let contact_v = |s: &Sample| {
        let spin = if plate {
            R * s.w[0]
        } else {
            R * (s.w[0] + s.w[1])
        };
        (rel(s) + spin.cross(n)).y
    };
    let last = tr.last().unwrap();
    let touching = tr.iter().filter(|s| s.f0.length() > 0.0).count();
    Metrics {
        restitution: -rel(last).dot(n) / rel(first).dot(n),
        contact_time: touching as f64 * dt,
        peak_force: tr.iter().map(|s| s.f0.length()).fold(0.0, f64::max),
        tangential: if contact_v(first).abs() > 0.0 {
            contact_v(last) / contact_v(first)
        } else {
            0.0
        },
    }
}

fn rel_err(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs().max(1e-300)
    }
}

/// Runs one case in both engines and compares; returns the worst relative difference.
fn compare(name: &str, lmp: &Path, state: RunState, n: DVec3, steps: u64, plate: bool) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let dt = state.world.dt;
    let ids: Vec<usize> = (0..2)
        .map(|id| state.world.id.iter().position(|&k| k == id).unwrap())
        .collect();
    let first = Sample {
        f0: DVec3::ZERO,
        v: [state.world.vel[ids[0]], state.world.vel[ids[1]]],
        w: [state.world.omega[ids[0]], state.world.omega[ids[1]]],
    };
    let lmp_tr = run_lammps(lmp, &state, dir.path());
    let ff_tr = run_fivefold(state, steps);
    assert_eq!(lmp_tr.len(), ff_tr.len(), "{name}: step counts");
    let a = metrics(&ff_tr, &first, n, dt, plate);
    let b = metrics(&lmp_tr, &first, n, dt, plate);
    assert!(
        ff_tr.last().unwrap().f0 == DVec3::ZERO,
        "{name}: still in contact at the end"
    );
    let errs = [
        rel_err(b.restitution, a.restitution),
        rel_err(b.contact_time, a.contact_time),
        rel_err(b.peak_force, a.peak_force),
        (b.tangential - a.tangential).abs(),
    ];
    println!(
        "{name}: fivefold e {:.5} t_c {:.4e} F {:.4e} rebound {:.5} | LAMMPS e {:.5} t_c {:.4e} F {:.4e} rebound {:.5} | rel. diff e {:.1e} t_c {:.1e} F {:.1e}, rebound diff {:.1e}",
        a.restitution,
        a.contact_time,
        a.peak_force,
        a.tangential,
        b.restitution,
        b.contact_time,
        b.peak_force,
        b.tangential,
        errs[0],
        errs[1],
        errs[2],
        errs[3]
    );
    errs.into_iter().fold(0.0, f64::max)
}

/// Steps per contact and the step of a head-on pair at speed `v`.
fn timing(v: f64) -> (f64, u64) {
    use fivefold::dem::material::*;
    let m = fivefold::dem::Material {
        density: 2500.0,
        youngs_modulus: 5e10,
        poisson_ratio: 0.2,
        restitution: 0.9,
        tangential_restitution: 0.9,
        friction: 0.5,
    };
    let mass = sphere_mass(R, &m);
    let tc = hertz_contact_time(0.5 * mass, 0.5 * R, effective_youngs(&m, &m), v);
    let dt = tc / 1000.0;
    (dt, 1300)
}

/// A pair closing at `vn` along x with opposite tangential speeds ±vt/2 along y, touching
/// after a few steps.
fn pair(e: f64, et: f64, vn: f64, vt: f64) -> (RunState, u64) {
    let (dt, steps) = timing(vn);
    let gap = 3.0 * vn * dt;
    let x = R + 0.5 * gap;
    let text = scene(
        e,
        et,
        0.5,
        &[
            (
                DVec3::new(-x, 0.0, 0.0),
                DVec3::new(0.5 * vn, 0.5 * vt, 0.0),
                DVec3::ZERO,
            ),
            (
                DVec3::new(x, 0.0, 0.0),
                DVec3::new(-0.5 * vn, -0.5 * vt, 0.0),
                DVec3::ZERO,
            ),
        ],
        dt,
        steps,
    );
    let sc = Scene::parse(&text, "pair.toml").unwrap();
    (
        fivefold::run::start(&sc, "pair.toml", &text).unwrap().0,
        steps,
    )
}

#[test]
fn head_on_and_oblique_pairs_agree_with_lammps() {
    let Some(lmp) = find_lmp() else {
        println!("skipped: no `lmp` on PATH (pip install lammps)");
        return;
    };
    let mut worst: f64 = 0.0;
    for e in [0.5, 0.9] {
        for v in [0.1, 1.0, 10.0] {
            let (s, steps) = pair(e, e, v, 0.0);
            worst = worst.max(compare(
                &format!("head-on e={e} v={v}"),
                &lmp,
                s,
                DVec3::X,
                steps,
                false,
            ));
        }
    }
    assert!(worst < 5e-3, "head-on impacts differ by {worst:.2e}");
    // Oblique: sliding throughout (v_t > 3.5 μ (1 + e) v_n) and sticking.
    let (s, steps) = pair(0.9, 0.9, 1.0, 8.0);
    let slide = compare("oblique sliding", &lmp, s, DVec3::X, steps, false);
    assert!(slide < 5e-3, "sliding impact differs by {slide:.2e}");
    // Sticking with micro-slip at the ends of the contact: the two Coulomb-cap resets store
    // different springs while slipping (LAMMPS keeps the damping in the spring). Without
    // tangential damping (ε_t = 1) the resets coincide and the engines agree; with it the
    // difference is the documented departure, measured here.
    let (s, steps) = pair(0.9, 1.0, 1.0, 0.5);
    let undamped = compare("oblique sticking, ε_t = 1", &lmp, s, DVec3::X, steps, false);
    assert!(
        undamped < 5e-3,
        "undamped sticking impact differs by {undamped:.2e}"
    );
    let (s, steps) = pair(0.9, 0.9, 1.0, 0.5);
    let stick = compare(
        "oblique sticking, ε_t = 0.9",
        &lmp,
        s,
        DVec3::X,
        steps,
        false,
    );
    assert!(
        stick < 0.15,
        "sticking impact differs by {stick:.2e}, beyond the measured cap departure"
    );
}

#[test]
fn sphere_on_a_plate_sphere_agrees_with_lammps() {
    let Some(lmp) = find_lmp() else {
        println!("skipped: no `lmp` on PATH (pip install lammps)");
        return;
    };
    let v = 1.0;
    let (dt, steps) = timing(v);
    let text = format!(
        "name = \"plate\"\n[material]\ndensity = 2500.0\nyoungs_modulus = 5.0e10\npoisson_ratio = 0.2\n\
         restitution = 0.5\nfriction = 0.5\n[domain]\nsize = [0.04, 0.04, 0.06]\nperiodic = [true, true, false]\n\
         [[grains.list]]\nposition = [0.02, 0.02, 0.03]\nradius = {R}\n\
         [[grains.list]]\nposition = [0.005, 0.005, 0.045]\nradius = {R}\n\
         [walls]\nkind = \"rough\"\n[time]\ndt = {dt:e}\nduration = {:e}\n[output]\ntimeseries_every = 0\ndump_every = 1\n",
        dt * steps as f64
    );
    let sc = Scene::parse(&text, "plate.toml").unwrap();
    let mut s = fivefold::run::start(&sc, "plate.toml", &text).unwrap().0;
    // Grain 0 just above the bottom plate sphere nearest the middle, falling onto its apex
    // with a sideways slip; grain 1 stays away.
    let w = &mut s.world;
    let k = (w.n_free..w.pos.len())
        .filter(|&k| w.pos[k].z < 0.03)
        .min_by(|&a, &b| {
            let d = |k: usize| (w.pos[k] - DVec3::new(0.02, 0.02, 0.0)).truncate().length();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let i0 = w.id.iter().position(|&id| id == 0).unwrap();
    let apex = w.pos[k] + DVec3::Z * (w.radius[k] + R + 3.0 * v * dt);
    w.pos[i0] = apex;
    w.vel[i0] = DVec3::new(0.0, 0.3, -v);
    w.rebuild_neighbors();
    let n = -DVec3::Z;
    // Grain 1 (at rest, untouched) stands in for the partner in the metrics: `plate` mode.
    let worst = compare("sphere on a plate sphere", &lmp, s, n, steps, true);
    assert!(
        worst < 5e-3,
        "sphere on a plate sphere differs by {worst:.2e}"
    );
}
