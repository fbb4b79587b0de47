//! Stiff and extreme cases with the automatic step; a step far too large gives a clear error.

use fivefold::dem::material::{effective_youngs, harmonic, hertz_max_overlap, sphere_mass};
use fivefold::dem::stability::{BlowUp, choose_time_step};
use fivefold::dem::{Domain, Material, World};
use glam::DVec3;

struct Case {
    e: f64,
    v: f64,
    ratio: f64,
    eps: f64,
    mu: f64,
}

/// A small sphere hits a big one obliquely; returns Ok(max energy ratio) or the blow-up.
fn collide(c: &Case, dt_scale: f64) -> Result<f64, BlowUp> {
    let m = Material {
        density: 2500.0,
        youngs_modulus: c.e,
        poisson_ratio: 0.25,
        restitution: c.eps,
        tangential_restitution: c.eps,
        friction: c.mu,
    };
    let (rs, rl) = (0.001, 0.001 * c.ratio);
    let ts = choose_time_step(None, 0.2, rs, rl, &m, c.v).unwrap();
    let domain = Domain {
        lo: DVec3::splat(-1.0),
        hi: DVec3::splat(1.0),
        periodic: [false; 3],
    };
    let mut w = World::new(domain, m, ts.dt * dt_scale, 0.2 * rs);
    w.rayleigh_time = ts.rayleigh_time;
    let gap = 3.0 * c.v * w.dt;
    // Oblique: offset by 30 % of the radii sum, so friction acts.
    let off = 0.3 * (rs + rl);
    let along = ((rs + rl).powi(2) - off * off).sqrt() + gap;
    w.add_grain(
        DVec3::new(-along, off, 0.0),
        DVec3::new(c.v, 0.0, 0.0),
        DVec3::ZERO,
        rs,
    );
    w.add_grain(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO, rl);
    w.limits.check_interval = 1;
    w.prepare();
    let e0 = w.kinetic_energy();
    w.limits.reference_energy = e0;
    let tc = ts.contact_time;
    let steps = ((4.0 * tc + 2.0 * gap / c.v) / w.dt) as u64 + 50;
    for _ in 0..steps {
        w.step()?;
    }
    // After the collision: energy out over energy in.
    Ok((w.kinetic_energy() + fivefold::dem::validation::contact_energy(&w)) / e0)
}

#[test]
fn stiff_soft_fast_slow_polydisperse_cases_stay_stable() {
    let mut ran = 0;
    let mut refused = 0;
    for e in [1e6, 1e8, 1e11] {
        for v in [0.01, 1.0, 20.0] {
            for ratio in [1.0, 10.0] {
                for eps in [0.1, 0.9, 1.0] {
                    for mu in [0.0, 0.5, 1.0] {
                        let c = Case {
                            e,
                            v,
                            ratio,
                            eps,
                            mu,
                        };
                        // Hertz theory says how deep the impact goes; beyond the overlap limit the
                        // model itself does not apply and the run must stop with that reason.
                        let mat = Material {
                            density: 2500.0,
                            youngs_modulus: e,
                            poisson_ratio: 0.25,
                            restitution: eps,
                            tangential_restitution: eps,
                            friction: mu,
                        };
                        let (rs, rl) = (0.001, 0.001 * ratio);
                        let meff = harmonic(sphere_mass(rs, &mat), sphere_mass(rl, &mat));
                        let v_n = v * (1.0f64 - 0.09).sqrt(); // 30 % offset
                        let dmax = hertz_max_overlap(
                            meff,
                            harmonic(rs, rl),
                            effective_youngs(&mat, &mat),
                            v_n,
                        );
                        match collide(&c, 1.0) {
                            Ok(ratio_e) => {
                                assert!(
                                    eps < 0.9 || dmax < 0.25 * rs * 1.3,
                                    "E={e} v={v}: ran although δ_max/R = {}",
                                    dmax / rs
                                );
                                // With ε_t = 1 nothing damps the tangential spring, and the seed's
                                // history spring (stiffness ∝ √δ_n) is not conservative while δ_n
                                // changes: up to 1 % of energy can appear (see README).
                                let allowed = match (eps == 1.0, mu > 0.0) {
                                    (true, true) => 1.0 + 1e-2,
                                    (true, false) => 1.0 + 1e-3,
                                    _ => 1.0 + 1e-6,
                                };
                                assert!(
                                    ratio_e <= allowed,
                                    "E={e} v={v} ratio={ratio} ε={eps} μ={mu}: energy grew ×{ratio_e}"
                                );
                                ran += 1;
                            }
                            Err(b) => {
                                assert!(
                                    matches!(b, BlowUp::Overlap { .. }),
                                    "E={e} v={v} ratio={ratio} ε={eps} μ={mu}: {b}"
                                );
                                assert!(
                                    dmax > 0.25 * rs * 0.7,
                                    "E={e} v={v}: stopped although δ_max/R = {}: {b}",
                                    dmax / rs
                                );
                                refused += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    println!("{ran} cases ran cleanly, {refused} stopped with the overlap limit (beyond Hertz)");
    assert!(ran >= 120);
}

#[test]
fn a_step_ten_times_too_large_is_refused_or_stops_cleanly() {
    let m = Material::SEED;
    let ts = choose_time_step(None, 0.2, 0.0035, 0.0035, &m, 1.0).unwrap();
    let err = choose_time_step(Some(10.0 * ts.dt), 0.2, 0.0035, 0.0035, &m, 1.0);
    match err {
        Err(e) => {
            let t = e.to_string();
            println!("{t}");
            assert!(t.contains("stable limit"));
        }
        Ok(t) => assert!(t.warning.is_some(), "a 10× step must at least warn"),
    }
    // Forced past the policy, the run stops with a named cause instead of producing NaN.
    let c = Case {
        e: 1e8,
        v: 1.0,
        ratio: 1.0,
        eps: 0.9,
        mu: 0.5,
    };
    let b = collide(&c, 50.0).unwrap_err();
    let t = b.to_string();
    println!("{t}");
    assert!(t.contains("step") && t.contains("likely cause"), "{t}");
}
