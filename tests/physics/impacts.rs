//! Chung & Ooi (2011) tests 1–4 and 7 against Hertz theory and rigid-body limits (SPEC §4).

use fivefold::dem::material::rayleigh_time;
use fivefold::dem::stability::{DEFAULT_RAYLEIGH_FRACTION, STEPS_PER_CONTACT};
use fivefold::dem::validation::{Impact, test1, test2, test3};

/// The share of T_R the automatic step policy gives for this impact.
fn default_fraction(imp: &Impact) -> f64 {
    let t_r = rayleigh_time(imp.radius, &imp.material);
    let m = fivefold::dem::material::sphere_mass(imp.radius, &imp.material);
    let e = fivefold::dem::material::effective_youngs(&imp.material, &imp.material);
    let tc = fivefold::dem::material::hertz_contact_time(0.5 * m, 0.5 * imp.radius, e, imp.speed);
    let a = fivefold::dem::material::damping_alpha(imp.material.restitution);
    (DEFAULT_RAYLEIGH_FRACTION * t_r).min(tc / STEPS_PER_CONTACT) / (1.0 + 4.0 * a * a) / t_r
}

fn check_elastic(name: &str, mut imp: Impact) {
    imp.rayleigh_fraction = default_fraction(&imp);
    let (d, f, tc) = imp.theory();
    let r = imp.run();
    let ed = (r.max_overlap - d).abs() / d;
    let ef = (r.max_force - f).abs() / f;
    let et = (r.contact_time - tc).abs() / tc;
    println!(
        "{name}: dt = {:.3} T_R, δ_max err {ed:.2e}, F_max err {ef:.2e}, t_c err {et:.2e}, e = {:.6}",
        imp.rayleigh_fraction, r.restitution
    );
    assert!(ed < 5e-3, "{name}: peak overlap {} vs {d}", r.max_overlap);
    assert!(ef < 5e-3, "{name}: peak force {} vs {f}", r.max_force);
    assert!(et < 5e-3, "{name}: contact time {} vs {tc}", r.contact_time);
    assert!(
        (r.restitution - 1.0).abs() < 1e-3,
        "{name}: elastic impact lost energy: e = {}",
        r.restitution
    );
}

#[test]
fn test1_two_glass_spheres_hertz() {
    check_elastic("test 1", test1(0.2));
}

#[test]
fn test2_sphere_on_rigid_plane_hertz() {
    check_elastic("test 2", test2(0.2));
}

/// The same Hertz–Tsuji law without the zero-force clamp, integrated by RK4 at a tiny step:
/// isolates what the clamp does from what α(ε) does.
fn unclamped_restitution(imp: &Impact) -> f64 {
    use fivefold::dem::contact::pair_params;
    let m = fivefold::dem::material::sphere_mass(imp.radius, &imp.material);
    let rigid = fivefold::dem::Material {
        youngs_modulus: f64::INFINITY,
        ..imp.material
    };
    let p = pair_params(
        imp.radius,
        f64::INFINITY,
        m,
        f64::INFINITY,
        &imp.material,
        &rigid,
    );
    let acc = |x: f64, v: f64| {
        if x <= 0.0 {
            0.0
        } else {
            -(p.kn * x.powf(1.5) + p.eta_n * x.powf(0.25) * v) / m
        }
    };
    let (_, _, tc) = imp.theory();
    let dt = tc / 20_000.0;
    let (mut x, mut v) = (0.0, imp.speed);
    loop {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (
            v + 0.5 * dt * k1v,
            acc(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * dt * k2v,
            acc(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v),
        );
        let (k4x, k4v) = (v + dt * k3v, acc(x + dt * k3x, v + dt * k3v));
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if x < 0.0 && v < 0.0 {
            return -v / imp.speed;
        }
    }
}

#[test]
fn test3_restitution_matches_input_and_is_speed_independent() {
    // Reference for each ε: the same impact at a tiny step (dt → 0).
    println!("ε_in   v[m/s]  e_out    e_ref(dt→0)  clamp bias  e_unclamped");
    for eps in [0.1, 0.3, 0.5, 0.7, 0.9, 0.95] {
        let reference = test3(eps, 1.0, 0.005).run().restitution;
        let unclamped = unclamped_restitution(&test3(eps, 1.0, 0.2));
        // α(ε) itself is exact for Hertz–Tsuji: without the clamp e = ε.
        assert!(
            (unclamped - eps).abs() / eps < 1e-3,
            "ε={eps}: unclamped e = {unclamped}"
        );
        let mut outs = vec![];
        for v in [0.1, 1.0, 10.0] {
            let mut imp = test3(eps, v, 0.2);
            imp.rayleigh_fraction = default_fraction(&imp);
            let e = imp.run().restitution;
            println!(
                "{eps:<6} {v:<7} {e:.5}  {reference:.5}      {:+6.2} %    {unclamped:.5}",
                100.0 * (reference / eps - 1.0)
            );
            outs.push(e);
            // Against the dt → 0 reference of the clamped law, always within 0.5 %.
            assert!(
                (e - reference).abs() / reference < 5e-3,
                "ε={eps} v={v}: e={e} ref={reference}"
            );
            // The clamp only ever raises e (no attraction means less work is taken back).
            assert!(e > eps * (1.0 - 1e-3), "ε={eps}: e={e}");
            if eps >= 0.9 {
                assert!((e - eps).abs() / eps < 1e-2, "ε={eps} v={v}: e={e}");
            }
        }
        let (lo, hi) = outs
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
        assert!(
            (hi - lo) / lo < 5e-3,
            "ε={eps}: e depends on speed: {outs:?}"
        );
    }
}

fn oblique(
    v_t: f64,
    spin: f64,
    on_plane: bool,
    mu: f64,
) -> (Impact, fivefold::dem::validation::ImpactResult) {
    let mut imp = test3(0.9, if on_plane { 1.0 } else { 2.0 }, 0.05);
    imp.material.friction = mu;
    imp.tangential = v_t;
    imp.spin = spin;
    imp.on_plane = on_plane;
    let r = imp.run();
    (imp, r)
}

#[test]
fn test4_oblique_impact_on_plane_sliding_and_sticking() {
    let mu = 0.3;
    // Normal restitution as simulated (the rigid-body limits use it).
    let e = oblique(0.0, 0.0, true, mu).1.restitution;
    let vn = 1.0;
    let limit = 3.5 * mu * (1.0 + e) * vn;
    // Gross sliding.
    let vt = 3.0 * limit;
    let (imp, r) = oblique(vt, 0.0, true, mu);
    let expect_vt = vt - mu * (1.0 + e) * vn;
    let expect_rw = 2.5 * mu * (1.0 + e) * vn;
    println!(
        "sliding: v_t' {} (rigid {expect_vt}), Rω' {} (rigid {expect_rw})",
        r.tangential_after,
        imp.radius * r.spin_after
    );
    assert!((r.tangential_after - expect_vt).abs() / expect_vt < 0.02);
    assert!(((imp.radius * r.spin_after).abs() - expect_rw).abs() / expect_rw < 0.02);
    // Sticking: the rigid-body limit is v_t' = 5/7 v_t. An elastic tangential spring rebounds
    // (Maw, Barber & Fawcett 1976), so the seed's model (ε_t = 0.9) leaves the contact with
    // more tangential speed; the deviation is printed and bounded, not hidden.
    let vt = 0.2 * limit;
    let (imp, r) = oblique(vt, 0.0, true, mu);
    let dev = r.tangential_after / (5.0 / 7.0 * vt) - 1.0;
    println!(
        "sticking: v_t' {} (rigid {}), Rω' {}, deviation {:+.1} %",
        r.tangential_after,
        5.0 / 7.0 * vt,
        imp.radius * r.spin_after,
        100.0 * dev
    );
    assert!(dev > 0.0 && dev < 0.15, "v_t' = {}", r.tangential_after);
}

#[test]
fn test7_two_spheres_with_opposite_spin() {
    let mu = 0.3;
    let e = oblique(0.0, 0.0, false, mu).1.restitution;
    let vn = 1.0; // each sphere's normal speed (approach 2 m/s)
    let (radius, limit) = (0.0025, 3.5 * mu * (1.0 + e) * vn);
    // Sliding throughout.
    let w = 3.0 * limit / radius;
    let (_, r) = oblique(0.0, w, false, mu);
    let expect_vt = mu * (1.0 + e) * vn;
    let expect_w = w - 2.5 * mu * (1.0 + e) * vn / radius;
    println!(
        "sliding: v_t' {} (rigid {expect_vt}), ω' {} (rigid {expect_w})",
        r.tangential_after, r.spin_after
    );
    assert!((r.tangential_after.abs() - expect_vt).abs() / expect_vt < 0.02);
    assert!((r.spin_after - expect_w).abs() / expect_w < 0.02);
    // Sticking: v_t' = 2Rω/7, ω' = 2ω/7.
    let w = 0.2 * limit / radius;
    let (_, r) = oblique(0.0, w, false, mu);
    println!(
        "sticking: v_t' {} (rigid {}), ω' {} (rigid {})",
        r.tangential_after,
        2.0 * radius * w / 7.0,
        r.spin_after,
        2.0 * w / 7.0
    );
    // As in test 4 the elastic tangential spring rebounds; bound the deviation from the rigid limit.
    assert!((r.tangential_after.abs() - 2.0 * radius * w / 7.0).abs() / (radius * w) < 0.7);
    assert!((r.spin_after - 2.0 * w / 7.0).abs() / w < 0.7);
}
