//! The seed's claims (SPEC §6) as verdicts computed from the measured numbers.

use super::profile::FieldDef;
use super::stats::{mean, pearson, sd, sem, significance_threshold, spearman};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Holds,
    DoesNotHold,
    Inconclusive,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::Inconclusive => "inconclusive",
        })
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    pub id: &'static str,
    pub statement: &'static str,
    pub verdict: Verdict,
    /// The measured figures, one line.
    pub measured: String,
    /// Why the verdict follows from them.
    pub why: String,
}

/// Thresholds of the verdicts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Claim 1: coefficient of variation of LFFS across grains that counts as strong.
    pub cv: f64,
    /// Claim 1: spread of the LFFS z-profile over its sampling noise that counts as structure.
    pub profile_ratio: f64,
    /// Claim 2: relative change of mean LFFS that counts as strong.
    pub change: f64,
    /// Claim 4: shear stress below this fraction of the pressure counts as no shear.
    pub min_shear_over_pressure: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            cv: 0.2,
            profile_ratio: 2.0,
            change: 0.05,
            min_shear_over_pressure: 1e-3,
        }
    }
}

/// Claim 1: LFFS is strongly heterogeneous in space. `lffs`: grain values (bulk, steady);
/// `prof_means`, `prof_sems`: the bulk bins of its z-profile.
pub fn heterogeneity(
    lffs: &[f64],
    prof_means: &[f64],
    prof_sems: &[f64],
    th: &Thresholds,
) -> Claim {
    let cv = sd(lffs) / mean(lffs);
    let ok: Vec<(f64, f64)> = prof_means
        .iter()
        .zip(prof_sems)
        .filter(|(m, e)| m.is_finite() && e.is_finite())
        .map(|(m, e)| (*m, *e))
        .collect();
    let means: Vec<f64> = ok.iter().map(|p| p.0).collect();
    let noise = (ok.iter().map(|p| p.1 * p.1).sum::<f64>() / ok.len().max(1) as f64).sqrt();
    let ratio = sd(&means) / noise;
    let measured = format!(
        "CV of LFFS across {} grains = {:.3} (threshold {}); z-profile: sd of {} bin means / rms standard error = {:.2} (threshold {})",
        lffs.len(),
        cv,
        th.cv,
        ok.len(),
        ratio,
        th.profile_ratio
    );
    let (verdict, why) = if lffs.len() < 20 || !cv.is_finite() {
        (
            Verdict::Inconclusive,
            "fewer than 20 grains with a cell".to_string(),
        )
    } else {
        let strong_grain = cv >= th.cv;
        let strong_prof = ok.len() >= 3 && ratio.is_finite() && ratio >= th.profile_ratio;
        match (strong_grain, strong_prof) {
            (true, true) => (
                Verdict::Holds,
                "grain-to-grain spread is large and the z-profile varies well beyond its sampling noise".into(),
            ),
            (false, false) if ok.len() >= 3 => (
                Verdict::DoesNotHold,
                "grain-to-grain spread is small and the z-profile is flat within its noise".into(),
            ),
            (true, false) => (
                Verdict::Inconclusive,
                "grains differ strongly but the z-profile shows no structure beyond noise (or too few bins)".into(),
            ),
            _ => (
                Verdict::Inconclusive,
                "z-profile varies but the grain-to-grain spread is below the threshold (or too few bins)".into(),
            ),
        }
    };
    Claim {
        id: "1",
        statement: "LFFS is strongly heterogeneous in space",
        verdict,
        measured,
        why,
    }
}

/// Claim 2: LFFS changes strongly with shearing: mean LFFS of the first snapshot against the
/// steady snapshots'.
pub fn change_with_shear(
    first: &[f64],
    first_strain: f64,
    steady: &[f64],
    steady_strain: (f64, f64),
    n_snapshots: usize,
    th: &Thresholds,
) -> Claim {
    let (m0, m1) = (mean(first), mean(steady));
    let rel = (m1 - m0) / m0;
    let se = (sem(first).powi(2) + sem(steady).powi(2)).sqrt();
    let significant = (m1 - m0).abs() > 2.0 * se;
    let measured = format!(
        "mean LFFS {:.4} at strain {:.3} → {:.4} over strain {:.3}–{:.3}: relative change {:+.2} % (threshold {:.1} %), difference {:.4} ± {:.4} (2σ)",
        m0,
        first_strain,
        m1,
        steady_strain.0,
        steady_strain.1,
        100.0 * rel,
        100.0 * th.change,
        m1 - m0,
        2.0 * se
    );
    let (verdict, why) = if n_snapshots < 2 {
        (
            Verdict::Inconclusive,
            "one snapshot only: no change can be measured".to_string(),
        )
    } else if !rel.is_finite() {
        (Verdict::Inconclusive, "mean LFFS undefined".to_string())
    } else if steady_strain.1 - first_strain <= 0.0 {
        (
            Verdict::Inconclusive,
            "the first snapshot is not before the steady ones in strain".to_string(),
        )
    } else if rel.abs() >= th.change && significant {
        (
            Verdict::Holds,
            "the mean LFFS moved by more than the threshold, beyond its standard error".into(),
        )
    } else if rel.abs() < th.change {
        (
            Verdict::DoesNotHold,
            "the mean LFFS moved by less than the threshold".into(),
        )
    } else {
        (
            Verdict::Inconclusive,
            "the change exceeds the threshold but not twice its standard error".into(),
        )
    };
    Claim {
        id: "2",
        statement: "LFFS changes strongly with shearing",
        verdict,
        measured,
        why,
    }
}

/// Correlation of LFFS with one dynamic field.
#[derive(Clone, Debug)]
pub struct FieldCorrelation {
    pub field: FieldDef,
    pub n_grains: usize,
    pub spearman: f64,
    pub pearson: f64,
    pub grain_threshold: f64,
    pub n_bins: usize,
    pub profile_pearson: f64,
    pub profile_threshold: f64,
    pub verdict: Verdict,
}

/// Grain-level (pairs of finite values) and profile-level correlation of LFFS with a field.
/// Verdict for "small LFFS ↔ large field": holds when both are significantly negative
/// (|r| > 2/√N); does not hold when either is significantly positive; else inconclusive.
pub fn correlate(
    field: FieldDef,
    lffs: &[f64],
    values: &[f64],
    prof_lffs: &[f64],
    prof_values: &[f64],
) -> FieldCorrelation {
    let pairs = |a: &[f64], b: &[f64]| -> (Vec<f64>, Vec<f64>) {
        a.iter()
            .zip(b)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(x, y)| (*x, *y))
            .unzip()
    };
    let (x, y) = pairs(lffs, values);
    let (px, py) = pairs(prof_lffs, prof_values);
    let (rs, rp, rprof) = (spearman(&x, &y), pearson(&x, &y), pearson(&px, &py));
    let (tg, tp) = (
        significance_threshold(x.len()),
        significance_threshold(px.len()),
    );
    let verdict = if rs > tg || rprof > tp {
        Verdict::DoesNotHold
    } else if rs < -tg && rprof < -tp {
        Verdict::Holds
    } else {
        Verdict::Inconclusive
    };
    FieldCorrelation {
        field,
        n_grains: x.len(),
        spearman: rs,
        pearson: rp,
        grain_threshold: tg,
        n_bins: px.len(),
        profile_pearson: rprof,
        profile_threshold: tp,
        verdict,
    }
}

/// Claim 3 from the per-field correlations.
pub fn dynamics(corrs: &[FieldCorrelation]) -> Claim {
    let measured = corrs
        .iter()
        .map(|c| {
            format!(
                "{}: Spearman {:+.3} over {} grains (|r| > {:.3} significant), z-profile Pearson {:+.3} over {} bins (> {:.3}) → {}",
                c.field.label,
                c.spearman,
                c.n_grains,
                c.grain_threshold,
                c.profile_pearson,
                c.n_bins,
                c.profile_threshold,
                c.verdict
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let all = |v: Verdict| !corrs.is_empty() && corrs.iter().all(|c| c.verdict == v);
    let (verdict, why) = if all(Verdict::Holds) {
        (
            Verdict::Holds,
            "every field is significantly anti-correlated with LFFS, grain by grain and along z"
                .into(),
        )
    } else if corrs.iter().any(|c| c.verdict == Verdict::DoesNotHold) {
        let bad: Vec<&str> = corrs
            .iter()
            .filter(|c| c.verdict == Verdict::DoesNotHold)
            .map(|c| c.field.label)
            .collect();
        (
            Verdict::DoesNotHold,
            format!(
                "significantly positive correlation with LFFS for {}",
                bad.join(", ")
            ),
        )
    } else {
        (
            Verdict::Inconclusive,
            "some correlations are not significant at grain level or along z".into(),
        )
    };
    claim_3(verdict, measured, why)
}

/// Claim 3 with its verdict, whether judged grain by grain or region by region.
pub fn claim_3(verdict: Verdict, measured: String, why: String) -> Claim {
    Claim {
        id: "3",
        statement: "regions with small LFFS have large velocity gradients, large angular velocities, large fluctuations of kinetic and elastic energy",
        verdict,
        measured,
        why,
    }
}

/// Claim 4a: the strong network carries most of the shear stress while being a minority.
pub fn sfn_backbone(
    strong_count_share: f64,
    strong_shear_share: f64,
    strong_force_share: f64,
    shear: f64,
    pressure: f64,
    th: &Thresholds,
) -> Claim {
    let measured = format!(
        "SFN: {:.1} % of the contacts, {:.1} % of the normal force, {:.1} % of the contact shear stress (total σ_yz {:.4e} Pa, pressure {:.4e} Pa)",
        100.0 * strong_count_share,
        100.0 * strong_force_share,
        100.0 * strong_shear_share,
        shear,
        pressure
    );
    let (verdict, why) = if !(shear.is_finite() && pressure.is_finite())
        || shear.abs() < th.min_shear_over_pressure * pressure.abs()
        || !strong_shear_share.is_finite()
    {
        (
            Verdict::Inconclusive,
            "the contact shear stress is too small to share out (not sheared?)".to_string(),
        )
    } else if strong_shear_share > 0.5 && strong_count_share < 0.5 {
        (
            Verdict::Holds,
            "a minority of contacts (SFN) carries more than half the shear stress".into(),
        )
    } else if strong_shear_share <= 0.5 {
        (
            Verdict::DoesNotHold,
            "the SFN carries at most half of the shear stress".into(),
        )
    } else {
        (
            Verdict::Inconclusive,
            "the SFN carries most of the shear stress but is not a minority of the contacts".into(),
        )
    };
    Claim {
        id: "4a",
        statement: "the strong force network (F_n > ⟨F_n⟩) is the backbone with high shear resistance: it carries most of the shear stress",
        verdict,
        measured,
        why,
    }
}

/// Claim 4b: the weak network is dissipative: its share of the (estimated) dissipation exceeds
/// its share of the shear stress.
pub fn wfn_dissipative(
    weak_count_share: f64,
    weak_shear_share: f64,
    weak_dissipation_share: f64,
    total_dissipation: f64,
) -> Claim {
    let measured = format!(
        "WFN: {:.1} % of the contacts, {:.1} % of the shear stress, {:.1} % of the estimated dissipation (total {:.4e} W; estimate from the contact law at the snapshot state: the run has no energy series, set output.energy_every to measure it)",
        100.0 * weak_count_share,
        100.0 * weak_shear_share,
        100.0 * weak_dissipation_share,
        total_dissipation
    );
    let (verdict, why) = if (total_dissipation.is_nan() || total_dissipation <= 0.0)
        || !weak_dissipation_share.is_finite()
    {
        (
            Verdict::Inconclusive,
            "no dissipation estimated (grains at rest?)".to_string(),
        )
    } else if !weak_shear_share.is_finite() {
        (Verdict::Inconclusive, "no shear stress".to_string())
    } else if weak_dissipation_share > weak_shear_share {
        (
            Verdict::Holds,
            "the WFN dissipates a larger share than the share of shear stress it carries".into(),
        )
    } else {
        (
            Verdict::DoesNotHold,
            "the WFN's dissipation share does not exceed its shear-stress share".into(),
        )
    };
    claim_4b(verdict, measured, why)
}

/// Claim 4b with its verdict, whichever way the dissipation was obtained.
pub fn claim_4b(verdict: Verdict, measured: String, why: String) -> Claim {
    Claim {
        id: "4b",
        statement: "the weak force network consists of dissipative inclusions (more dissipation than shear resistance)",
        verdict,
        measured,
        why,
    }
}
