//! Time-step policy and blow-up detection (SPEC §3).

use super::material::{
    Material, effective_youngs, harmonic, hertz_contact_time, rayleigh_time, sphere_mass,
};

/// Default share of the Rayleigh time taken as the step.
pub const DEFAULT_RAYLEIGH_FRACTION: f64 = 0.2;
/// Steps per Hertz contact at the largest expected impact speed.
pub const STEPS_PER_CONTACT: f64 = 20.0;
/// Above this share of T_R a user step is warned about.
pub const WARN_RAYLEIGH_FRACTION: f64 = 0.35;
/// Above this share of T_R a user step is refused: explicit Hertz contacts lose stability there.
pub const MAX_RAYLEIGH_FRACTION: f64 = 1.0;
/// Fewer steps than this per Hertz contact (at the expected speed) is refused as well.
pub const MIN_STEPS_PER_CONTACT: f64 = 4.0;

/// What the time-step policy decided and why.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStep {
    pub dt: f64,
    pub rayleigh_time: f64,
    pub contact_time: f64,
    pub warning: Option<String>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TimeStepError {
    #[error(
        "time step {dt:e} s is {share:.2} × the Rayleigh time {rayleigh:e} s of the smallest grain; \
         the stable limit is {limit:e} s (min of 1 × T_R and a quarter of the Hertz contact time {contact:e} s) \
         — use dt ≤ {limit:e} s or omit dt for the automatic step"
    )]
    TooLarge {
        dt: f64,
        share: f64,
        rayleigh: f64,
        limit: f64,
        contact: f64,
    },
    #[error("time step must be a positive finite number of seconds, got {0}")]
    Invalid(f64),
}

/// dt = min(fraction · T_R, t_c(v_max)/N) by default; a user dt is checked against the same limits.
pub fn choose_time_step(
    user_dt: Option<f64>,
    fraction: f64,
    r_min: f64,
    r_max: f64,
    material: &Material,
    expected_speed: f64,
) -> Result<TimeStep, TimeStepError> {
    let t_r = rayleigh_time(r_min, material);
    // Shortest contact: the two smallest grains (smallest m_eff²/R_eff) at the top speed.
    let m_min = sphere_mass(r_min, material);
    let _ = r_max;
    let e_eff = effective_youngs(material, material);
    let t_c = hertz_contact_time(
        harmonic(m_min, m_min),
        harmonic(r_min, r_min),
        e_eff,
        expected_speed.max(1e-6),
    );
    // Damped contacts end early (the clamped force reaches zero before the overlap does), so
    // low restitution takes a step (1 + 4α²) times smaller.
    let alpha = super::material::damping_alpha(material.restitution);
    let auto = (fraction * t_r).min(t_c / STEPS_PER_CONTACT) / (1.0 + 4.0 * alpha * alpha);
    match user_dt {
        None => Ok(TimeStep {
            dt: auto,
            rayleigh_time: t_r,
            contact_time: t_c,
            warning: None,
        }),
        Some(dt) => {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(TimeStepError::Invalid(dt));
            }
            let share = dt / t_r;
            let limit = (MAX_RAYLEIGH_FRACTION * t_r).min(t_c / MIN_STEPS_PER_CONTACT);
            if dt > limit {
                return Err(TimeStepError::TooLarge {
                    dt,
                    share,
                    rayleigh: t_r,
                    limit,
                    contact: t_c,
                });
            }
            let warning = if share > WARN_RAYLEIGH_FRACTION || dt > t_c / 10.0 {
                Some(format!(
                    "WARNING: dt = {dt:e} s is {share:.2} × T_R (T_R = {t_r:e} s) and resolves a contact in {:.0} steps \
                     (t_c = {t_c:e} s at {expected_speed} m/s); the automatic step would be {auto:e} s",
                    t_c / dt
                ))
            } else {
                None
            };
            Ok(TimeStep {
                dt,
                rayleigh_time: t_r,
                contact_time: t_c,
                warning,
            })
        }
    }
}

/// Speed a grain gains falling across the box from rest: √(2 Σ |g_k| L_k) over the bounded
/// axes (along a periodic axis a fall has no end, and no bound).
pub fn free_fall_speed(gravity: [f64; 3], length: [f64; 3], periodic: [bool; 3]) -> f64 {
    let work: f64 = (0..3)
        .filter(|&k| !periodic[k])
        .map(|k| gravity[k].abs() * length[k])
        .sum();
    (2.0 * work).sqrt()
}

/// Thresholds of the run-time checks.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    /// Overlap beyond this share of the smaller radius stops the run.
    pub max_overlap_ratio: f64,
    /// Kinetic energy beyond this multiple of the reference energy stops the run.
    pub max_energy_factor: f64,
    /// Reference kinetic energy (½ M v_ref²), J.
    pub reference_energy: f64,
    /// Steps between checks.
    pub check_interval: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_overlap_ratio: 0.25,
            max_energy_factor: 100.0,
            reference_energy: f64::INFINITY,
            check_interval: 10,
        }
    }
}

/// A run stopped by a check, with what a person needs to act on it.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum BlowUp {
    #[error("blow-up at step {step}: non-finite {what} of grain {id}; likely cause: {cause}")]
    NonFinite {
        step: u64,
        id: u32,
        what: &'static str,
        cause: String,
    },
    #[error(
        "blow-up at step {step}: grains {a} and {b} overlap by {ratio_pct:.1} % of the smaller radius (limit {limit_pct:.0} %); likely cause: {cause}"
    )]
    Overlap {
        step: u64,
        a: u32,
        b: u32,
        ratio_pct: f64,
        limit_pct: f64,
        cause: String,
    },
    #[error(
        "blow-up at step {step}: kinetic energy {energy:e} J exceeds {factor:e} × the reference {reference:e} J (fastest grain {id}); likely cause: {cause}"
    )]
    EnergyJump {
        step: u64,
        id: u32,
        energy: f64,
        reference: f64,
        factor: f64,
        cause: String,
    },
}

impl BlowUp {
    pub fn step(&self) -> u64 {
        match self {
            BlowUp::NonFinite { step, .. }
            | BlowUp::Overlap { step, .. }
            | BlowUp::EnergyJump { step, .. } => *step,
        }
    }
}

/// Names the likely cause of a failed check from the step size relative to the Rayleigh time.
pub fn likely_cause(dt: f64, rayleigh: f64) -> String {
    let share = dt / rayleigh;
    if share > WARN_RAYLEIGH_FRACTION {
        format!(
            "time step too large (dt = {dt:e} s = {share:.2} × T_R; automatic step ≈ {:e} s)",
            DEFAULT_RAYLEIGH_FRACTION * rayleigh
        )
    } else {
        format!(
            "grains placed overlapping or moved into each other, or a material too soft for the impact speed \
             (dt = {dt:e} s = {share:.2} × T_R is within the stable range)"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn automatic_step_is_a_fraction_of_rayleigh_time() {
        let m = Material::SEED;
        let ts = choose_time_step(None, 0.2, 0.0035, 0.00455, &m, 1.0).unwrap();
        assert!((ts.dt - 0.2 * ts.rayleigh_time).abs() < 1e-18 || ts.dt < 0.2 * ts.rayleigh_time);
        assert!(ts.dt > 1e-6 && ts.dt < 2e-5, "{}", ts.dt);
    }

    #[test]
    fn free_fall_counts_the_bounded_axes_only() {
        let v = free_fall_speed([0.0, 0.0, -9.81], [0.1, 0.1, 0.5], [true, true, false]);
        assert!((v - (2.0 * 9.81 * 0.5f64).sqrt()).abs() < 1e-12, "{v}");
        let v = free_fall_speed([3.0, 0.0, -4.0], [2.0, 1.0, 1.0], [true, true, false]);
        assert!((v - 8.0f64.sqrt()).abs() < 1e-12, "{v}");
        assert_eq!(free_fall_speed([0.0; 3], [1.0; 3], [false; 3]), 0.0);
    }

    #[test]
    fn fast_impacts_shorten_the_step() {
        let m = Material::SEED;
        let slow = choose_time_step(None, 0.2, 0.0035, 0.0035, &m, 0.1).unwrap();
        let fast = choose_time_step(None, 0.2, 0.0035, 0.0035, &m, 1000.0).unwrap();
        assert!(fast.dt < slow.dt);
    }

    #[test]
    fn user_step_beyond_limit_is_refused_with_the_limit() {
        let m = Material::SEED;
        let t_r = rayleigh_time(0.0035, &m);
        let err = choose_time_step(Some(2.0 * t_r), 0.2, 0.0035, 0.0035, &m, 1.0).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("stable limit"), "{text}");
        assert!(matches!(err, TimeStepError::TooLarge { .. }));
        let warned = choose_time_step(Some(0.5 * t_r), 0.2, 0.0035, 0.0035, &m, 1.0).unwrap();
        assert!(warned.warning.is_some());
        assert!(choose_time_step(Some(-1.0), 0.2, 0.0035, 0.0035, &m, 1.0).is_err());
    }
}
