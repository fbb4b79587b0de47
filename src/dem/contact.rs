//! The contact law (SPEC §2): Hertz normal spring, Tsuji damping, Mindlin tangential spring with
//! Coulomb cap. Small pure sub-models composed by [`contact_force`], in the spirit of LAMMPS's
//! `pair granular`. This file is the one place the law is written; energies elsewhere call it.
//!
//! Sign convention: `n` is the unit vector from grain i to grain j, `v_rel` is the velocity of
//! i's contact point relative to j's, so `v_rel · n > 0` means the overlap grows. Every returned
//! force is the force on grain i; j receives its opposite.

use super::material::{Material, damping_alpha, effective_shear, effective_youngs, harmonic};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Per-pair stiffness and damping constants, computed once per neighbour pair.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairParams {
    /// k_n = 4/3 √R_eff E_eff, N/m^{3/2}
    pub kn: f64,
    /// k_t = 8 √R_eff G_eff, N/m^{3/2}
    pub kt: f64,
    /// η_n = α(ε_n) √(m_eff k_n)
    pub eta_n: f64,
    /// η_t = α(ε_t) √(m_eff k_t) (the seed's form, √(3/2) above LIGGGHTS's)
    pub eta_t: f64,
    pub mu: f64,
}

/// Contact constants of a pair. Radii or masses may be infinite (glued sphere, plane).
pub fn pair_params(
    r_i: f64,
    r_j: f64,
    m_i: f64,
    m_j: f64,
    a: &Material,
    b: &Material,
) -> PairParams {
    let r_eff = harmonic(r_i, r_j);
    let m_eff = harmonic(m_i, m_j);
    let sqrt_r = r_eff.sqrt();
    let kn = 4.0 / 3.0 * sqrt_r * effective_youngs(a, b);
    let kt = 8.0 * sqrt_r * effective_shear(a, b);
    // Mixed pairs take the mean restitution and the smaller friction.
    let eps_n = 0.5 * (a.restitution + b.restitution);
    let eps_t = 0.5 * (a.tangential_restitution + b.tangential_restitution);
    PairParams {
        kn,
        kt,
        eta_n: damping_alpha(eps_n) * (m_eff * kn).sqrt(),
        eta_t: damping_alpha(eps_t) * (m_eff * kt).sqrt(),
        mu: a.friction.min(b.friction),
    }
}

/// The Hertz spring alone, k_n δ^{3/2}.
#[inline(always)]
pub fn normal_elastic_force(p: &PairParams, overlap: f64, sqrt_overlap: f64) -> f64 {
    p.kn * overlap * sqrt_overlap
}

/// Eq. 1 as a repulsive magnitude: k_n δ^{3/2} + η_n δ^{1/4} δ̇, clamped at zero (no attraction).
#[inline(always)]
pub fn normal_force(p: &PairParams, overlap: f64, sqrt_overlap: f64, overlap_rate: f64) -> f64 {
    let elastic = normal_elastic_force(p, overlap, sqrt_overlap);
    let damping = p.eta_n * sqrt_overlap.sqrt() * overlap_rate;
    (elastic + damping).max(0.0)
}

/// Brings the tangential spring into the current tangent plane, keeping its length, so that a
/// rigid rotation of the pair neither creates nor destroys stored elastic energy.
#[inline(always)]
pub fn rotate_spring(spring: DVec3, n: DVec3) -> DVec3 {
    let len2 = spring.length_squared();
    if len2 == 0.0 {
        return spring;
    }
    let sn = spring.dot(n);
    let projected = spring - sn * n;
    // Rescale by √(len²/plen²) = (1 − e)^{-1/2}, e = (ξ·n)²/|ξ|². The contact turns by a tiny
    // angle per step (e ~ 1e-8), where the series to e² is exact to f64 and avoids a sqrt.
    let e = sn * sn / len2;
    if e < 1e-4 {
        projected * (1.0 + e * (0.5 + 0.375 * e))
    } else if e < 1.0 - 1e-12 {
        projected * (1.0 / (1.0 - e)).sqrt()
    } else {
        // Spring along the normal (contact turned by 90° in one step): no tangential memory left.
        DVec3::ZERO
    }
}

/// Eq. 2 with the Coulomb cap: trial force −k_t δ^{1/2} ξ − η_t δ^{1/4} v_t; when it exceeds μ F_n
/// it is scaled back to μ F_n along its direction and the spring reset so the spring alone gives
/// that force (LIGGGHTS's choice: no damping while sliding). Returns (force on i, sliding).
#[inline(always)]
pub fn tangential_force(
    p: &PairParams,
    sqrt_overlap: f64,
    spring: &mut DVec3,
    v_t: DVec3,
    normal: f64,
) -> (DVec3, bool) {
    let ks = p.kt * sqrt_overlap;
    let trial = -ks * *spring - p.eta_t * sqrt_overlap.sqrt() * v_t;
    let cap = p.mu * normal;
    let t2 = trial.length_squared();
    if t2 > cap * cap {
        if t2 == 0.0 {
            return (DVec3::ZERO, true);
        }
        let f = trial * (cap / t2.sqrt());
        *spring = f * (-1.0 / ks);
        (f, true)
    } else {
        (trial, false)
    }
}

/// Everything the pipeline and the analysis need from one contact evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce {
    /// Total force on grain i (normal + tangential).
    pub force: DVec3,
    /// Tangential part of `force`.
    pub tangential: DVec3,
    /// Repulsive normal force magnitude, ≥ 0.
    pub normal: f64,
    pub sliding: bool,
}

/// Composes the sub-models for one touching pair. `spring` is `None` when the scene has no
/// friction (no tangential history is kept then).
#[inline(always)]
pub fn contact_force(
    p: &PairParams,
    n: DVec3,
    overlap: f64,
    v_rel: DVec3,
    spring: Option<&mut DVec3>,
    dt: f64,
) -> ContactForce {
    let sqrt_overlap = overlap.sqrt();
    let v_n = v_rel.dot(n);
    let normal = normal_force(p, overlap, sqrt_overlap, v_n);
    let mut out = ContactForce {
        force: -normal * n,
        normal,
        ..ContactForce::default()
    };
    if let Some(spring) = spring {
        let v_t = v_rel - v_n * n;
        *spring = rotate_spring(*spring, n) + v_t * dt;
        let (ft, sliding) = tangential_force(p, sqrt_overlap, spring, v_t, normal);
        out.tangential = ft;
        out.force += ft;
        out.sliding = sliding;
    }
    out
}

/// What one contact evaluation dissipates over a step dt, J (SPEC §7), from the work its force
/// does. In velocity Verlet a force evaluated at step k does exactly F_k·v_k dt on the grains,
/// v_k the synchronised velocities (after the second half kick), so `v_rel` is the relative
/// contact-point velocity at those.
/// - normal: the work of the non-elastic part of F_n, (F_n − k_n δ^{3/2}) δ̇ dt: Tsuji damping,
///   or, where the no-attraction clamp holds F_n at zero, the spring energy it takes away;
/// - tangential: the work the tangential force absorbs less what its spring stored over the
///   step (`spring_stored`, the change of ½ k_t δ^{1/2} |ξ|² at this δ): damping while sticking,
///   Coulomb sliding when capped.
///
/// Returns (normal, tangential).
#[inline(always)]
pub fn contact_dissipation(
    normal: f64,
    elastic: f64,
    tangential: DVec3,
    spring_stored: f64,
    n: DVec3,
    v_rel: DVec3,
    dt: f64,
) -> (f64, f64) {
    let d_n = (normal - elastic) * v_rel.dot(n) * dt;
    let d_t = -tangential.dot(v_rel) * dt - spring_stored;
    (d_n, d_t)
}

/// Distance from a grain's centre to the contact point: the centre of the overlap lens. Using
/// R − δ/2 on both sides (their sum is the centre distance) makes the relative velocity of a
/// rigidly rotating pair exactly zero (objectivity); it differs from R by δ/2R ≈ 1e-3.
#[inline]
pub fn contact_arm(radius: f64, overlap: f64) -> f64 {
    radius - 0.5 * overlap
}

/// Hertz normal elastic energy ∫ k_n δ^{3/2} dδ = ⅖ k_n δ^{5/2}.
pub fn normal_elastic_energy(p: &PairParams, overlap: f64) -> f64 {
    0.4 * p.kn * overlap * overlap * overlap.sqrt()
}

/// Energy of the tangential spring, ½ k_t δ^{1/2} |ξ|².
pub fn tangential_elastic_energy(p: &PairParams, overlap: f64, spring: DVec3) -> f64 {
    0.5 * p.kt * overlap.sqrt() * spring.length_squared()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> PairParams {
        let m = Material::SEED;
        pair_params(0.0035, 0.0035, 1.8e-4, 1.8e-4, &m, &m)
    }

    #[test]
    fn normal_force_is_hertz_at_rest_and_never_attractive() {
        let p = params();
        let d: f64 = 1e-5;
        let f = normal_force(&p, d, d.sqrt(), 0.0);
        assert!((f - p.kn * d.powf(1.5)).abs() < 1e-12 * f);
        // Fast separation: damping would pull; the clamp makes it zero.
        assert_eq!(normal_force(&p, d, d.sqrt(), -100.0), 0.0);
        // Approach adds damping.
        assert!(normal_force(&p, d, d.sqrt(), 0.1) > f);
    }

    #[test]
    fn dissipation_is_the_work_of_damping_and_of_friction_beyond_the_spring() {
        let p = params();
        let (d, dt): (f64, f64) = (1e-5, 1e-6);
        let el = normal_elastic_force(&p, d, d.sqrt());
        // Approach at 0.2 m/s: the damping part (F_n − F_el) dissipates η δ^{1/4} v² dt.
        let v = 0.2;
        let f = normal_force(&p, d, d.sqrt(), v);
        let (dn, dt_) = contact_dissipation(f, el, DVec3::ZERO, 0.0, DVec3::Z, v * DVec3::Z, dt);
        let want = p.eta_n * d.powf(0.25) * v * v * dt;
        assert!((dn - want).abs() < 1e-12 * want && dt_ == 0.0);
        // Clamped separation: F_n = 0, the spring energy F_el |v| dt is lost.
        let (dn, _) = contact_dissipation(0.0, el, DVec3::ZERO, 0.0, DVec3::Z, -v * DVec3::Z, dt);
        assert!((dn - el * v * dt).abs() < 1e-12 * dn);
        // Friction opposing sliding at 1 m/s with a spring that stored nothing: all is lost.
        let ft = DVec3::new(-0.3, 0.0, 0.0);
        let (_, dtan) = contact_dissipation(1.0, el, ft, 0.0, DVec3::Z, DVec3::X, dt);
        assert!((dtan - 0.3 * dt).abs() < 1e-15);
        // A spring that stored all the work dissipates nothing.
        let (_, dtan) = contact_dissipation(1.0, el, ft, 0.3 * dt, DVec3::Z, DVec3::X, dt);
        assert!(dtan.abs() < 1e-18);
    }

    #[test]
    fn spring_rotation_keeps_length_and_lies_in_plane() {
        let s = DVec3::new(1.0, 2.0, 0.5);
        let n = DVec3::new(0.3, -0.2, 0.9).normalize();
        let r = rotate_spring(s, n);
        assert!((r.length() - s.length()).abs() < 1e-12);
        assert!(r.dot(n).abs() < 1e-12);
    }

    #[test]
    fn coulomb_cap_resets_spring_to_give_the_cap() {
        let p = params();
        let d: f64 = 1e-5;
        let normal = p.kn * d.powf(1.5);
        let mut spring = DVec3::new(1e-3, 0.0, 0.0); // far beyond the stick limit
        let (f, sliding) =
            tangential_force(&p, d.sqrt(), &mut spring, DVec3::new(0.0, 0.3, 0.0), normal);
        assert!(sliding);
        assert!((f.length() - p.mu * normal).abs() < 1e-12 * normal);
        // The reset spring alone reproduces the capped force.
        let alone = -p.kt * d.sqrt() * spring;
        assert!((alone - f).length() < 1e-12 * normal);
    }

    #[test]
    fn sticking_force_opposes_displacement() {
        let p = params();
        let d: f64 = 1e-5;
        let normal = p.kn * d.powf(1.5);
        let mut spring = DVec3::new(1e-9, 0.0, 0.0);
        let (f, sliding) = tangential_force(&p, d.sqrt(), &mut spring, DVec3::ZERO, normal);
        assert!(!sliding);
        assert!(f.x < 0.0 && f.y == 0.0);
    }

    #[test]
    fn frictionless_contact_has_no_tangential_force() {
        let p = params();
        let n = DVec3::Z;
        let c = contact_force(&p, n, 1e-5, DVec3::new(1.0, 0.0, 0.0), None, 1e-6);
        assert_eq!(c.tangential, DVec3::ZERO);
        assert!(c.force.z < 0.0, "repulsion pushes i away from j (−n)");
    }

    #[test]
    fn seed_tangential_damping_is_sqrt_three_halves_above_liggghts() {
        let m = Material::SEED;
        let (r, mass) = (0.0035, 1.8e-4);
        let p = pair_params(r, r, mass, mass, &m, &m);
        let r_eff: f64 = r / 2.0;
        let m_eff = mass / 2.0;
        let g_eff = effective_shear(&m, &m);
        let beta = -(0.9f64.ln()) / (0.9f64.ln().powi(2) + std::f64::consts::PI.powi(2)).sqrt();
        // LIGGGHTS: 2√(5/6) β √(S_t m), S_t = 8 G_eff √(R_eff δ); per δ^{1/4}.
        let liggghts =
            2.0 * (5.0f64 / 6.0).sqrt() * beta * (8.0 * g_eff * r_eff.sqrt() * m_eff).sqrt();
        assert!((p.eta_t / liggghts - 1.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn wall_pair_uses_grain_mass() {
        let m = Material::SEED;
        let a = pair_params(0.0035, f64::INFINITY, 1.8e-4, f64::INFINITY, &m, &m);
        let b = pair_params(0.0035, f64::INFINITY, 1.8e-4, 1e30, &m, &m);
        assert!((a.eta_n - b.eta_n).abs() < 1e-9 * a.eta_n);
        assert!(
            (a.kn - 4.0 / 3.0 * 0.0035f64.sqrt() * effective_youngs(&m, &m)).abs() < 1e-9 * a.kn
        );
    }
}
