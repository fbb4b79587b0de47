//! Material constants and the closed-form quantities built from them (SPEC §2–3).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Elastic and frictional constants of one grain material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// kg/m³
    pub density: f64,
    /// Young's modulus, Pa
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    /// Coefficient of normal restitution ε_n (the seed uses ε_t = ε_n).
    pub restitution: f64,
    /// Tangential restitution ε_t: sets the tangential damping through α(ε_t).
    pub tangential_restitution: f64,
    /// Coulomb friction coefficient μ.
    pub friction: f64,
}

impl Material {
    /// The seed paper's material (Table 1).
    pub const SEED: Material = Material {
        density: 1000.0,
        youngs_modulus: 1.0e8,
        poisson_ratio: 0.15,
        restitution: 0.9,
        tangential_restitution: 0.9,
        friction: 0.5,
    };

    /// Shear modulus G = E / (2 (1 + ν)).
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }
}

/// E_eff = [(1 − ν₁²)/E₁ + (1 − ν₂²)/E₂]⁻¹
pub fn effective_youngs(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio.powi(2)) / a.youngs_modulus
        + (1.0 - b.poisson_ratio.powi(2)) / b.youngs_modulus)
}

/// G_eff = [2(1 + ν₁)(2 − ν₁)/E₁ + 2(1 + ν₂)(2 − ν₂)/E₂]⁻¹
pub fn effective_shear(a: &Material, b: &Material) -> f64 {
    let term =
        |m: &Material| 2.0 * (1.0 + m.poisson_ratio) * (2.0 - m.poisson_ratio) / m.youngs_modulus;
    1.0 / (term(a) + term(b))
}

/// Harmonic combination used for R_eff and m_eff; an infinite partner (glued sphere, plane) drops out.
pub fn harmonic(a: f64, b: f64) -> f64 {
    if a.is_infinite() {
        b
    } else if b.is_infinite() {
        a
    } else {
        a * b / (a + b)
    }
}

/// Tsuji damping ratio α(ε) = −√5 ln ε / √(ln² ε + π²); α(1) = 0.
pub fn damping_alpha(restitution: f64) -> f64 {
    if restitution >= 1.0 {
        return 0.0;
    }
    let l = restitution.ln();
    -(5.0f64).sqrt() * l / (l * l + PI * PI).sqrt()
}

/// Rayleigh wave time of a sphere of radius r: T_R = π r √(ρ/G) / (0.1631 ν + 0.8766).
pub fn rayleigh_time(radius: f64, m: &Material) -> f64 {
    PI * radius * (m.density / m.shear_modulus()).sqrt() / (0.1631 * m.poisson_ratio + 0.8766)
}

/// Hertz contact duration at impact speed v: t_c = 2.87 (m_eff² / (R_eff E_eff² v))^{1/5}.
pub fn hertz_contact_time(m_eff: f64, r_eff: f64, e_eff: f64, speed: f64) -> f64 {
    2.87 * (m_eff * m_eff / (r_eff * e_eff * e_eff * speed)).powf(0.2)
}

/// Peak overlap of an elastic Hertz impact: δ_max = (15 m_eff v² / (16 E_eff √R_eff))^{2/5}.
pub fn hertz_max_overlap(m_eff: f64, r_eff: f64, e_eff: f64, speed: f64) -> f64 {
    (15.0 * m_eff * speed * speed / (16.0 * e_eff * r_eff.sqrt())).powf(0.4)
}

/// Peak force of an elastic Hertz impact: F_max = 4/3 E_eff √R_eff δ_max^{3/2}.
pub fn hertz_max_force(m_eff: f64, r_eff: f64, e_eff: f64, speed: f64) -> f64 {
    let d = hertz_max_overlap(m_eff, r_eff, e_eff, speed);
    4.0 / 3.0 * e_eff * r_eff.sqrt() * d.powf(1.5)
}

pub fn sphere_volume(radius: f64) -> f64 {
    4.0 / 3.0 * PI * radius.powi(3)
}

pub fn sphere_mass(radius: f64, m: &Material) -> f64 {
    m.density * sphere_volume(radius)
}

/// Moment of inertia of a solid sphere, 2/5 m r².
pub fn sphere_inertia(radius: f64, m: &Material) -> f64 {
    0.4 * sphere_mass(radius, m) * radius * radius
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_matches_spec_value() {
        assert!(
            (damping_alpha(0.9) - 0.07495).abs() < 5e-6,
            "{}",
            damping_alpha(0.9)
        );
        assert_eq!(damping_alpha(1.0), 0.0);
        // α grows as ε falls.
        assert!(damping_alpha(0.1) > damping_alpha(0.5));
    }

    #[test]
    fn rayleigh_time_of_seed_small_grain() {
        // SPEC §3: T_R ≈ 5.1e-5 s for the 6.087 mm small grain of the seed material.
        let t = rayleigh_time(0.5 * 6.087e-3, &Material::SEED);
        assert!((t - 5.1e-5).abs() < 0.1e-5, "{t}");
    }

    #[test]
    fn effective_moduli_of_identical_materials() {
        let m = Material::SEED;
        let e = effective_youngs(&m, &m);
        assert!((e - m.youngs_modulus / (2.0 * (1.0 - 0.15f64.powi(2)))).abs() < 1e-6 * e);
        let g = effective_shear(&m, &m);
        let expect = m.youngs_modulus / (4.0 * 1.15 * 1.85);
        assert!((g - expect).abs() < 1e-9 * expect);
    }

    #[test]
    fn harmonic_drops_infinite_partner() {
        assert_eq!(harmonic(2.0, f64::INFINITY), 2.0);
        assert_eq!(harmonic(f64::INFINITY, 3.0), 3.0);
        assert!((harmonic(2.0, 2.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn hertz_peak_overlap_energy_balance() {
        // ∫ F dδ = 2/5 k_n δ^{5/2} must equal ½ m v² at δ_max.
        let (m, r, e, v) = (0.01, 0.005, 1e9, 2.0);
        let d = hertz_max_overlap(m, r, e, v);
        let kn = 4.0 / 3.0 * r.sqrt() * e;
        let work = 0.4 * kn * d.powf(2.5);
        assert!((work - 0.5 * m * v * v).abs() < 1e-12 * work.max(1.0));
    }
}
