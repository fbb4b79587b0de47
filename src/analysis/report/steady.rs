//! Which snapshots count as steady: those past the steady state of the run's time series;
//! without one, the upper half of the strain range; without strains, the later half.

use crate::observe::{SeriesRow, steady_state};

/// The steady snapshots and how they were chosen.
pub(super) struct Steady {
    /// Indices into the snapshots, in order.
    pub snapshots: Vec<usize>,
    pub reason: String,
}

/// The steady snapshots among those at `strains`, from the run's `series` (strain blocks of
/// `block`) when it has a steady state.
pub(super) fn choose(strains: &[f64], series: Option<&[SeriesRow]>, block: f64) -> Steady {
    let n = strains.len();
    let mut steady = Steady {
        snapshots: Vec::new(),
        reason: String::new(),
    };
    if let Some(found) = series.and_then(|r| steady_state(r, block)) {
        steady.snapshots = (0..n).filter(|&k| strains[k] >= found.strain).collect();
        steady.reason = format!(
            "snapshots at strain ≥ {:.3}, where the run's time series reaches steady state (μ_eff = {:.4} ± {:.4}, P_w = {:.4e} ± {:.3e} Pa)",
            found.strain, found.mu_mean, found.mu_std, found.p_mean, found.p_std
        );
    }
    let strain_max = strains.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if steady.snapshots.is_empty() && strain_max > 0.0 {
        steady.snapshots = (0..n).filter(|&k| strains[k] >= 0.5 * strain_max).collect();
        steady.reason = format!(
            "no steady state detected in a time series; assumed: snapshots in the upper half of the strain range (strain ≥ {:.3})",
            0.5 * strain_max
        );
    }
    if steady.snapshots.is_empty() {
        steady.snapshots = if n == 1 {
            vec![0]
        } else {
            (n / 2..n).collect()
        };
        steady.reason = "no strains known; assumed: the later half of the snapshots".into();
    }
    steady
}
