//! Claim 4b measured: the energy series (`energy.csv`, from the run's energy ledger) over steady
//! shear gives the balance W + S = D + ΔE with its residual, and the weak network's share of
//! the dissipation with an interval from contiguous strain blocks.
//!
//! Interval: the steady stretch is cut into [`BLOCKS`] contiguous blocks of equal row count;
//! each block gives the weak share D_weak / (D_weak + D_strong) of its own increments, and the
//! 95 % interval is the blocks' mean ± t(0.975, B − 1) · sd / √B. Blocks span far more strain
//! (≈ 0.1–0.3) than a contact's life, so their shares are close to independent.

use super::claims::{Claim, Verdict};
use super::plot::{self, Curve, Panel};
use crate::energy::{Balance, EnergyRow, balance, stretch};
use crate::io::Csv;
use crate::observe::StageKind;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Blocks of the share's interval.
pub const BLOCKS: usize = 10;
/// t(0.975, 9).
const T_975_9: f64 = 2.262;
/// Largest |residual| of the balance that lets the measurement stand, and why: the ledger
/// closes to ~1e-4 on the smoke scene and to the integrator's O(dt²) on isolated impacts, so
/// a residual beyond 1 % means a term is missing, not noise.
pub const MAX_RESIDUAL: f64 = 0.01;

/// The measured dissipation over the steady stretch.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub balance: Balance,
    /// Weak share of the dissipation: over the whole stretch, and the blocks' mean with its
    /// 95 % interval.
    pub weak_share: f64,
    pub block_mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub blocks: usize,
}

/// The measurement from the energy rows, over shear at strain ≥ `from_strain`.
pub fn measure(rows: &[EnergyRow], from_strain: f64) -> Option<Measured> {
    let (a, b) = stretch(rows, StageKind::Shear, from_strain)?;
    let whole = balance(&rows[a], &rows[b])?;
    let n = b - a;
    if n < BLOCKS {
        return None;
    }
    let shares: Vec<f64> = (0..BLOCKS)
        .filter_map(|k| {
            let (s, e) = (a + k * n / BLOCKS, a + (k + 1) * n / BLOCKS);
            let bal = balance(&rows[s], &rows[e])?;
            let d = bal.weak + bal.strong;
            (d > 0.0).then(|| bal.weak / d)
        })
        .collect();
    // The t quantile is for BLOCKS − 1 degrees of freedom: every block must have dissipated.
    if shares.len() < BLOCKS {
        return None;
    }
    let m = super::stats::mean(&shares);
    let half = T_975_9 * super::stats::sem(&shares);
    let d = whole.weak + whole.strong;
    Some(Measured {
        weak_share: if d > 0.0 { whole.weak / d } else { f64::NAN },
        block_mean: m,
        lo: m - half,
        hi: m + half,
        blocks: shares.len(),
        balance: whole,
    })
}

/// Claim 4b from the measured dissipation: the WFN dissipates more than its share of the
/// shear stress when the share's interval lies above the shear-stress share. A balance that
/// does not close within [`MAX_RESIDUAL`] leaves it inconclusive.
pub fn claim(weak_count_share: f64, weak_shear_share: f64, m: &Measured, estimate: f64) -> Claim {
    let b = &m.balance;
    let measured = format!(
        "WFN: {:.1} % of the contacts, {:.1} % of the shear stress; measured share of the dissipation {:.1} % over strain {:.2}–{:.2} (blocks' mean {:.1} %, 95 % interval {:.1}–{:.1} %, {} blocks); energy balance residual {:+.2e} (W = {:.4e} J, D = {:.4e} J); snapshot estimate {:.1} %",
        100.0 * weak_count_share,
        100.0 * weak_shear_share,
        100.0 * m.weak_share,
        b.strain.0,
        b.strain.1,
        100.0 * m.block_mean,
        100.0 * m.lo,
        100.0 * m.hi,
        m.blocks,
        b.residual,
        b.work,
        b.dissipation,
        100.0 * estimate
    );
    let (verdict, why) = if !b.residual.is_finite() || b.residual.abs() > MAX_RESIDUAL {
        (
            Verdict::Inconclusive,
            format!(
                "the energy balance does not close within {:.0} % (residual {:+.2e}): a term is missing",
                100.0 * MAX_RESIDUAL,
                b.residual
            ),
        )
    } else if !weak_shear_share.is_finite() {
        (Verdict::Inconclusive, "no shear stress".to_string())
    } else if m.lo > weak_shear_share {
        (
            Verdict::Holds,
            format!(
                "the 95 % interval of the WFN's measured dissipation share lies above its shear-stress share ({:.1} %): it dissipates more than it resists",
                100.0 * weak_shear_share
            ),
        )
    } else if m.hi < weak_shear_share {
        (
            Verdict::DoesNotHold,
            "the WFN's measured dissipation share lies below its shear-stress share".to_string(),
        )
    } else {
        (
            Verdict::Inconclusive,
            "the interval of the WFN's dissipation share covers its shear-stress share".to_string(),
        )
    };
    super::claims::claim_4b(verdict, measured, why)
}

/// `energy_balance.csv` (one row per energy row of the stretch: the balance from its start) and,
/// when asked, `energy_balance.png`.
pub fn write(
    rows: &[EnergyRow],
    m: &Measured,
    put: &mut impl FnMut(&str) -> PathBuf,
    figures: bool,
) -> anyhow::Result<()> {
    let start = rows
        .iter()
        .position(|r| r.step == m.balance.from_step)
        .unwrap_or(0);
    let mut csv = Csv::new(&[
        "step",
        "strain",
        "plate_work",
        "stiffening",
        "dissipation",
        "strong",
        "weak",
        "normal_damping",
        "tangential_damping",
        "sliding",
        "d_kinetic",
        "d_elastic",
        "residual",
    ]);
    let mut curves = (vec![], vec![], vec![], vec![], vec![]);
    for r in rows[start..]
        .iter()
        .take_while(|r| r.step <= m.balance.to_step)
    {
        let Some(b) = balance(&rows[start], r) else {
            continue;
        };
        csv.row(&[
            r.step as f64,
            r.strain,
            b.work,
            b.stiffening,
            b.dissipation,
            b.strong,
            b.weak,
            b.normal_damping,
            b.tangential_damping,
            b.sliding,
            b.d_kinetic,
            b.d_elastic,
            b.residual,
        ]);
        curves.0.push(r.strain);
        curves.1.push(b.work + b.stiffening);
        curves.2.push(b.dissipation + b.d_kinetic + b.d_elastic);
        curves.3.push(b.weak);
        curves.4.push(b.strong);
    }
    csv.write(&put("energy_balance.csv"))?;
    if figures {
        let line = |name: &str, y: &[f64]| Curve {
            name: name.into(),
            x: curves.0.clone(),
            y: y.to_vec(),
            err: None,
            points: false,
        };
        plot::panels(
            &put("energy_balance.png"),
            "Energy over steady shear, measured at every step (from the stretch's start)",
            &[
                Panel {
                    title: "Balance".into(),
                    x_label: "shear strain γ (1)".into(),
                    y_label: "energy (J)".into(),
                    curves: vec![
                        line("plate work + stiffening", &curves.1),
                        line("dissipation + ΔE_kin + ΔE_el", &curves.2),
                    ],
                    transposed: false,
                },
                Panel {
                    title: "Dissipation by network".into(),
                    x_label: "shear strain γ (1)".into(),
                    y_label: "dissipated energy (J)".into(),
                    curves: vec![
                        line("weak (F_n ≤ ⟨F_n⟩)", &curves.3),
                        line("strong (F_n > ⟨F_n⟩)", &curves.4),
                    ],
                    transposed: false,
                },
            ],
            2,
        )?;
    }
    Ok(())
}

/// The report's section: the balance and the split by mechanism and network.
pub fn markdown(m: &Measured) -> String {
    let b = &m.balance;
    let mut s = String::new();
    let pct = |x: f64| 100.0 * x / b.dissipation;
    let _ = writeln!(
        s,
        "\n## Energy balance (measured at every step, steady shear, strain {:.2}–{:.2}, steps {}–{})\n",
        b.strain.0, b.strain.1, b.from_step, b.to_step
    );
    let _ = writeln!(
        s,
        "| term | energy (J) | share of D |\n|---|---|---|\n| plate work W | {:.5e} | |\n| spring stiffening S (k_t ∝ δ^{{1/2}}) | {:.5e} | |\n| dissipation D | {:.5e} | 100 % |\n| — normal damping | {:.5e} | {:.1} % |\n| — tangential damping (sticking) | {:.5e} | {:.1} % |\n| — Coulomb sliding | {:.5e} | {:.1} % |\n| — flat walls | {:.5e} | {:.1} % |\n| — strong network | {:.5e} | {:.1} % |\n| — weak network | {:.5e} | {:.1} % |\n| ΔE_kin | {:.5e} | |\n| ΔE_el | {:.5e} | |\n| **residual (W + S − D − ΔE) / W** | **{:+.3e}** | threshold ±{:.0} % |",
        b.work,
        b.stiffening,
        b.dissipation,
        b.normal_damping,
        pct(b.normal_damping),
        b.tangential_damping,
        pct(b.tangential_damping),
        b.sliding,
        pct(b.sliding),
        b.planes,
        pct(b.planes),
        b.strong,
        pct(b.strong),
        b.weak,
        pct(b.weak),
        b.d_kinetic,
        b.d_elastic,
        b.residual,
        100.0 * MAX_RESIDUAL
    );
    let _ = writeln!(
        s,
        "\nWeak share of D: {:.2} % (blocks' mean {:.2} %, 95 % interval {:.2}–{:.2} %, {} contiguous strain blocks, t-interval). The network of a contact is decided at each step by F_n against the mean F_n of the previous step's contacts.",
        100.0 * m.weak_share,
        100.0 * m.block_mean,
        100.0 * m.lo,
        100.0 * m.hi,
        m.blocks
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of a steady run in which the weak network dissipates `weak` of every joule and the
    /// plates' work is dissipated with a `leak` share missing.
    fn rows(weak: f64, leak: f64) -> Vec<EnergyRow> {
        (0..=200)
            .map(|k| {
                let w = k as f64;
                let wiggle = 0.02 * ((k * 7919 % 11) as f64 / 11.0 - 0.5);
                EnergyRow {
                    step: 100 * k,
                    stage: StageKind::Shear,
                    strain: 0.01 * w,
                    plate_work: w,
                    sliding_weak: (weak + wiggle) * w * (1.0 - leak),
                    normal_damping_strong: (1.0 - weak - wiggle) * w * (1.0 - leak),
                    ..EnergyRow::default()
                }
            })
            .collect()
    }

    #[test]
    fn the_verdict_follows_the_share_against_the_shear_share_and_the_balance() {
        let m = measure(&rows(0.7, 0.0), 0.5).unwrap();
        assert!(m.balance.residual.abs() < 1e-9);
        assert!((m.weak_share - 0.7).abs() < 0.02 && m.lo < m.block_mean && m.hi > m.block_mean);
        assert_eq!(claim(0.6, 0.4, &m, 0.5).verdict, Verdict::Holds);
        // The data flip: the weak network dissipates less than its shear share.
        let m2 = measure(&rows(0.2, 0.0), 0.5).unwrap();
        assert_eq!(claim(0.6, 0.4, &m2, 0.5).verdict, Verdict::DoesNotHold);
        // A share whose interval covers the shear share decides nothing.
        assert_eq!(
            claim(0.6, m.block_mean, &m, 0.5).verdict,
            Verdict::Inconclusive
        );
        // A balance that leaks 5 % is refused.
        let m3 = measure(&rows(0.7, 0.05), 0.5).unwrap();
        assert!((m3.balance.residual - 0.05).abs() < 1e-9);
        assert_eq!(claim(0.6, 0.4, &m3, 0.5).verdict, Verdict::Inconclusive);
    }

    #[test]
    fn too_few_rows_measure_nothing() {
        assert!(measure(&rows(0.7, 0.0)[..5], 0.0).is_none());
        assert!(measure(&rows(0.7, 0.0), 5.0).is_none());
    }
}
