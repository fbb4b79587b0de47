//! Conservation, objectivity and determinism.

use fivefold::dem::material::rayleigh_time;
use fivefold::dem::{Domain, Material, World};
use glam::{DMat3, DVec3};
use rand::{Rng, SeedableRng};

/// A granular gas in a fully periodic box (no walls), random velocities.
fn gas(n: usize, material: Material, fraction_of_tr: f64, seed: u64) -> World {
    let r: f64 = 0.0035;
    let side = (n as f64 * 4.19 * r.powi(3) * 1.3f64.powi(3) / 0.15).cbrt();
    let domain = Domain {
        lo: DVec3::ZERO,
        hi: DVec3::splat(side),
        periodic: [true; 3],
    };
    let radii = fivefold::dem::packing::bidisperse_radii(n, r, 1.3, 0.5, seed);
    let pos = fivefold::dem::packing::random_sequential(
        &domain, domain.lo, domain.hi, &radii, seed, 10_000,
    )
    .unwrap();
    let dt = fraction_of_tr * rayleigh_time(r, &material);
    let mut w = World::new(domain, material, dt, 0.2 * r);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for (p, &rad) in pos.iter().zip(&radii) {
        let v = DVec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        let om = DVec3::new(
            rng.gen_range(-50.0..50.0),
            rng.gen_range(-50.0..50.0),
            rng.gen_range(-50.0..50.0),
        );
        w.add_grain(*p, v, om, rad);
    }
    w.rayleigh_time = rayleigh_time(r, &material);
    w.prepare();
    w
}

fn total_energy(w: &World) -> f64 {
    w.kinetic_energy() + fivefold::dem::validation::contact_energy(w)
}

#[test]
fn momentum_is_conserved_in_a_periodic_box() {
    let mut w = gas(400, Material::SEED, 0.1, 3);
    let p0 = w.momentum();
    let scale: f64 = (0..w.n_free).map(|i| w.mass[i] * w.vel[i].length()).sum();
    let mut contacts = 0;
    for _ in 0..4000 {
        w.step().unwrap();
        contacts += w.last_contacts;
    }
    let drift = (w.momentum() - p0).length() / scale;
    println!("momentum drift {drift:.2e} relative, {contacts} contact-steps");
    assert!(contacts > 1000, "the gas must collide");
    assert!(drift < 1e-12, "{drift}");
}

#[test]
fn undamped_frictionless_gas_keeps_its_energy() {
    let m = Material {
        restitution: 1.0,
        tangential_restitution: 1.0,
        friction: 0.0,
        ..Material::SEED
    };
    let mut w = gas(150, m, 0.02, 5);
    assert!(
        !w.tangential && !w.rotation,
        "μ = 0: no springs, no rotation"
    );
    let e0 = total_energy(&w);
    let mut worst = 0.0f64;
    let mut contacts = 0;
    for k in 0..100_000 {
        w.step().unwrap();
        contacts += w.last_contacts;
        if k % 1000 == 0 {
            worst = worst.max((total_energy(&w) - e0).abs() / e0);
        }
    }
    let drift = (total_energy(&w) - e0).abs() / e0;
    println!(
        "energy drift {drift:.2e} (worst sampled {worst:.2e}), {contacts} contact-steps over 1e5 steps"
    );
    assert!(contacts > 1000);
    assert!(drift < 1e-6, "{drift}");
}

#[test]
fn damped_frictional_collisions_never_add_energy() {
    // Binary oblique collisions with spin, many random set-ups: energy out ≤ energy in.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let mut worst = 0.0f64;
    for case in 0..200 {
        let m = Material {
            restitution: [0.3, 0.9, 0.99][case % 3],
            tangential_restitution: [0.3, 0.9, 0.99][case % 3],
            friction: [0.1, 0.5, 1.0][(case / 3) % 3],
            ..Material::SEED
        };
        let (r1, r2) = (0.003, 0.003 * rng.gen_range(1.0..3.0));
        let domain = Domain {
            lo: DVec3::splat(-1.0),
            hi: DVec3::splat(1.0),
            periodic: [false; 3],
        };
        let ts = fivefold::dem::stability::choose_time_step(None, 0.2, r1, r2, &m, 2.0).unwrap();
        let mut w = World::new(domain, m, ts.dt, 0.2 * r1);
        let off = rng.gen_range(0.0..0.9) * (r1 + r2);
        let along = ((r1 + r2).powi(2) - off * off).sqrt() + 1e-5;
        let mut spin = || {
            DVec3::new(
                rng.gen_range(-300.0..300.0),
                rng.gen_range(-300.0..300.0),
                rng.gen_range(-300.0..300.0),
            )
        };
        let (s1, s2) = (spin(), spin());
        w.add_grain(
            DVec3::new(-along, off, 0.0),
            DVec3::new(rng.gen_range(0.2..2.0), 0.0, 0.0),
            s1,
            r1,
        );
        w.add_grain(DVec3::ZERO, DVec3::ZERO, s2, r2);
        w.prepare();
        let e0 = total_energy(&w);
        let mut touched = false;
        for _ in 0..200_000 {
            w.step().unwrap();
            let touching = w.last_contacts > 0;
            touched |= touching;
            if touched && !touching {
                break;
            }
        }
        assert!(touched, "case {case}: no collision");
        let e1 = total_energy(&w);
        worst = worst.max(e1 / e0);
        assert!(e1 <= e0 * (1.0 + 1e-12), "case {case}: energy {e0} → {e1}");
    }
    println!("200 damped frictional collisions: largest energy out/in {worst:.6}");
}

/// Two grains pressed together with a loaded tangential spring.
fn loaded_pair() -> World {
    let r = 0.005;
    let domain = Domain {
        lo: DVec3::splat(-1.0),
        hi: DVec3::splat(1.0),
        periodic: [false; 3],
    };
    let mut w = World::new(domain, Material::SEED, 1e-6, 0.001);
    w.add_grain(DVec3::new(-r + 2e-5, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO, r);
    w.add_grain(DVec3::new(r - 2e-5, 0.0, 0.0), DVec3::ZERO, DVec3::ZERO, r);
    w.prepare();
    // Load the spring: slide j along y for a few evaluations (below the Coulomb limit).
    w.vel[1] = DVec3::new(0.0, 0.01, 0.0);
    for _ in 0..20 {
        w.evaluate_forces();
    }
    w.vel[1] = DVec3::ZERO;
    w.evaluate_forces();
    w
}

#[test]
#[allow(clippy::needless_range_loop)]
fn rigid_rotation_of_a_contacting_pair_keeps_the_tangential_force() {
    let mut w = loaded_pair();
    let ft0 = w.force[0] - w.force[0].dot(DVec3::X) * DVec3::X;
    assert!(ft0.length() > 0.0, "spring must be loaded");
    // About z (in the tangent plane of the spring's motion) the force must also turn with the
    // pair; a twist about the normal is not tracked by the projection (as in LIGGGHTS/LAMMPS).
    let omega = DVec3::new(0.0, 0.0, 200.0);
    let steps = 400;
    let dt = 1e-6 * 0.5 * std::f64::consts::PI / (200.0 * 400.0 * 1e-6); // a quarter turn in total
    let rot_step = DMat3::from_axis_angle(omega.normalize(), omega.length() * dt);
    w.dt = dt;
    let mut rot = DMat3::IDENTITY;
    let p0 = [w.pos[0], w.pos[1]];
    for _ in 0..steps {
        rot = rot_step * rot;
        for k in 0..2 {
            w.pos[k] = rot * p0[k];
            w.vel[k] = omega.cross(w.pos[k]);
            w.omega[k] = omega;
        }
        w.evaluate_forces();
    }
    let n = (w.pos[1] - w.pos[0]).normalize();
    let ft = w.force[0] - w.force[0].dot(n) * n;
    let rel = (ft.length() - ft0.length()).abs() / ft0.length();
    println!(
        "|F_t| before {:.6e} after a quarter turn {:.6e} (rel change {rel:.1e})",
        ft0.length(),
        ft.length()
    );
    assert!(rel < 1e-9, "{rel}");
    // The force turned with the pair.
    assert!(
        (ft - rot * ft0).length() < 1e-6 * ft0.length(),
        "direction must follow the rotation"
    );
}

#[test]
fn same_state_gives_bitwise_identical_trajectories_on_1_and_2_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut w = gas(3000, Material::SEED, 0.2, 11);
            for _ in 0..300 {
                w.step().unwrap();
            }
            (
                w.pos.clone(),
                w.vel.clone(),
                w.omega.clone(),
                w.springs.clone(),
            )
        })
    };
    let a = run(1);
    let b = run(2);
    assert!(
        a.0.iter()
            .zip(&b.0)
            .all(|(x, y)| x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits))
    );
    assert!(
        a.1.iter()
            .zip(&b.1)
            .all(|(x, y)| x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits))
    );
    assert!(
        a.2.iter()
            .zip(&b.2)
            .all(|(x, y)| x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits))
    );
    assert_eq!(a.3.len(), b.3.len());
    assert!(
        a.3.iter()
            .zip(&b.3)
            .all(|(x, y)| x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits))
    );
}
