//! Sanity anchors for LFFS: static random packings over a range of packing fractions, from
//! random loose to random close packing, measured in their bulk exactly as the sheared
//! snapshots are (same tessellation, filters and bulk rule), and where the sheared steady state
//! sits against them.
//!
//! The packings differ by the friction μ during compaction (μ = 0 gives random close packing,
//! high μ random loose packing): the engine makes them with the run's own compaction stage.

use super::grain::{grain_fields, tessellation};
use super::plot::{self, Curve, Panel};
use super::report::pools::bulk_of;
use super::stats::{mean, moments, sd};
use super::{AnalysisOptions, Report};
use crate::io::table::{self, TableError};
use crate::snapshot::Snapshot;
use crate::tess::Filters;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One static packing's bulk, as `static_packings.csv` holds it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StaticPacking {
    /// Friction during compaction.
    pub friction: f64,
    pub bulk_grains: u64,
    /// Bulk mean of the local packing fraction (grain / cell volume).
    pub phi_local_mean: f64,
    /// Σ grain volume / Σ cell volume over the bulk.
    pub phi_bulk: f64,
    /// Bulk LFFS with the default small-feature filters, and without them.
    pub lffs_mean: f64,
    pub lffs_sd: f64,
    pub lffs_unfiltered_mean: f64,
    pub lffs_unfiltered_sd: f64,
    pub coordination: f64,
    pub compaction_steps: u64,
}

impl StaticPacking {
    /// Standard error of a bulk mean whose spread is `sd`.
    pub fn se(&self, sd: f64) -> f64 {
        sd / (self.bulk_grains.max(1) as f64).sqrt()
    }
}

/// The bulk of a packing `s`, with the analysis' settings `opts`.
pub fn measure(
    s: &Snapshot,
    friction: f64,
    compaction_steps: u64,
    opts: &AnalysisOptions,
) -> anyhow::Result<StaticPacking> {
    let g = grain_fields(s, &opts.field_options())?;
    // Unfiltered, only the LFFS is wanted: one more tessellation, not all the fields again.
    let raw_lffs: Vec<f64> = tessellation(s, &Filters::NONE)?.cells[..s.n_free]
        .iter()
        .map(|c| if c.empty { f64::NAN } else { c.lffs })
        .collect();
    anyhow::ensure!(
        g.slab.is_some(),
        "step {}: a packing needs its two plates",
        s.step
    );
    let b = bulk_of(&g, opts.wall_exclusion);
    anyhow::ensure!(!b.is_empty(), "step {}: no bulk grains", s.step);
    let pick =
        |v: &[f64]| -> Vec<f64> { b.iter().map(|&k| v[k]).filter(|x| x.is_finite()).collect() };
    let (mut solid, mut cells) = (0.0, 0.0);
    for &k in &b {
        let v = crate::dem::material::sphere_volume(s.radius[k]);
        solid += v;
        cells += v / g.phi[k];
    }
    let z: Vec<f64> = b.iter().map(|&k| g.coordination[k] as f64).collect();
    let (filtered, unfiltered) = (moments(&pick(&g.lffs)), moments(&pick(&raw_lffs)));
    Ok(StaticPacking {
        friction,
        bulk_grains: b.len() as u64,
        phi_local_mean: mean(&pick(&g.phi)),
        phi_bulk: solid / cells,
        lffs_mean: filtered.mean,
        lffs_sd: filtered.sd,
        lffs_unfiltered_mean: unfiltered.mean,
        lffs_unfiltered_sd: unfiltered.sd,
        coordination: mean(&z),
        compaction_steps,
    })
}

/// The bulk means of a report's steady snapshots (`steady_state.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SteadyMeans {
    pub strain_from: f64,
    pub snapshots: u64,
    pub lffs_mean: f64,
    /// Standard deviation of the snapshots' bulk mean LFFS about `lffs_mean`.
    pub lffs_sd_between: f64,
    pub phi_local_mean: f64,
    pub phi_global: f64,
    pub coordination: f64,
}

impl SteadyMeans {
    pub fn of(r: &Report) -> SteadyMeans {
        let rows: Vec<_> = r.steady.iter().map(|&k| &r.rows[k]).collect();
        let avg = |f: &dyn Fn(&super::series::SnapshotRow) -> f64| {
            mean(&rows.iter().map(|w| f(w)).collect::<Vec<_>>())
        };
        SteadyMeans {
            strain_from: rows.first().map_or(f64::NAN, |w| w.strain),
            snapshots: rows.len() as u64,
            lffs_mean: avg(&|w| w.lffs_mean),
            lffs_sd_between: sd(&rows.iter().map(|w| w.lffs_mean).collect::<Vec<_>>()),
            phi_local_mean: avg(&|w| w.phi_local_mean),
            phi_global: avg(&|w| w.phi_global),
            coordination: avg(&|w| w.coordination),
        }
    }
}

pub fn write_steady(m: &SteadyMeans, path: &Path) -> std::io::Result<()> {
    table::to_csv(std::slice::from_ref(m))
        .map_err(std::io::Error::other)?
        .write(path)
}

pub fn read_steady(path: &Path) -> Result<SteadyMeans, TableError> {
    let rows: Vec<SteadyMeans> = table::read_csv(path)?;
    rows.first().copied().ok_or_else(|| TableError::Row {
        file: path.display().to_string(),
        line: 2,
        reason: "no row".into(),
    })
}

/// The static curve's LFFS at packing fraction `phi` and its standard error (linear between the
/// two packings around it, packings sorted by φ), `None` outside their range.
pub fn lffs_at(packings: &[StaticPacking], phi: f64) -> Option<(f64, f64)> {
    let mut p: Vec<&StaticPacking> = packings
        .iter()
        .filter(|p| p.phi_local_mean.is_finite())
        .collect();
    p.sort_by(|a, b| a.phi_local_mean.total_cmp(&b.phi_local_mean));
    p.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (phi >= a.phi_local_mean && phi <= b.phi_local_mean).then(|| {
            let t = if b.phi_local_mean > a.phi_local_mean {
                (phi - a.phi_local_mean) / (b.phi_local_mean - a.phi_local_mean)
            } else {
                0.0
            };
            (
                a.lffs_mean + t * (b.lffs_mean - a.lffs_mean),
                a.se(a.lffs_sd) + t * (b.se(b.lffs_sd) - a.se(a.lffs_sd)),
            )
        })
    })
}

/// Spearman's rank correlation of LFFS with φ over the packings (does LFFS rise with φ?).
pub fn rises_with_phi(packings: &[StaticPacking]) -> f64 {
    let x: Vec<f64> = packings.iter().map(|p| p.phi_local_mean).collect();
    let y: Vec<f64> = packings.iter().map(|p| p.lffs_mean).collect();
    super::stats::spearman(&x, &y)
}

/// The table, the figure and the markdown of the packings, with the sheared steady state when
/// given; `put` names each file.
pub fn write(
    packings: &[StaticPacking],
    steady: Option<&SteadyMeans>,
    put: &mut impl FnMut(&str) -> PathBuf,
) -> anyhow::Result<String> {
    table::to_csv(packings)
        .map_err(anyhow::Error::msg)?
        .write(&put("static_packings.csv"))?;
    let mut p: Vec<&StaticPacking> = packings.iter().collect();
    p.sort_by(|a, b| a.phi_local_mean.total_cmp(&b.phi_local_mean));
    let x: Vec<f64> = p.iter().map(|q| q.phi_local_mean).collect();
    let mut curves = vec![
        Curve {
            name: "static, filtered (1 % area, 5 % edge)".into(),
            x: x.clone(),
            y: p.iter().map(|q| q.lffs_mean).collect(),
            err: Some(p.iter().map(|q| q.se(q.lffs_sd)).collect()),
            points: true,
        },
        Curve {
            name: "static, unfiltered".into(),
            x,
            y: p.iter().map(|q| q.lffs_unfiltered_mean).collect(),
            err: Some(p.iter().map(|q| q.se(q.lffs_unfiltered_sd)).collect()),
            points: true,
        },
    ];
    if let Some(s) = steady {
        curves.push(Curve {
            name: "sheared steady state (filtered)".into(),
            x: vec![s.phi_local_mean],
            y: vec![s.lffs_mean],
            err: None,
            points: true,
        });
    }
    plot::panels(
        &put("static_packings.png"),
        "Static packings: bulk LFFS (error bars: s.e.)",
        &[Panel {
            title: "Mean LFFS against φ".into(),
            x_label: "bulk mean local packing fraction φ (1)".into(),
            y_label: "mean LFFS (1)".into(),
            curves,
            transposed: false,
        }],
        1,
    )?;
    Ok(markdown(packings, steady))
}

fn markdown(packings: &[StaticPacking], steady: Option<&SteadyMeans>) -> String {
    let mut m = String::from(
        "# LFFS of static packings\n\nPackings compacted at P = 10 kPa with friction μ during compaction (μ = 0: random close packing; high μ: random loose packing), measured in their bulk with the analysis' tessellation and bulk rule.\n\n| μ | bulk grains | φ_local (bulk mean) | φ (Σ V_grain / Σ V_cell) | LFFS filtered | LFFS unfiltered | Z | compaction steps |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut p: Vec<&StaticPacking> = packings.iter().collect();
    p.sort_by(|a, b| a.friction.total_cmp(&b.friction));
    for q in &p {
        let _ = writeln!(
            m,
            "| {} | {} | {:.4} | {:.4} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.2} | {} |",
            q.friction,
            q.bulk_grains,
            q.phi_local_mean,
            q.phi_bulk,
            q.lffs_mean,
            q.lffs_sd,
            q.lffs_unfiltered_mean,
            q.lffs_unfiltered_sd,
            q.coordination,
            q.compaction_steps
        );
    }
    let rho = rises_with_phi(packings);
    let _ = writeln!(
        m,
        "\nLFFS against φ: Spearman ρ = {rho:.3} over {} packings ({}; the expectation is that LFFS rises with φ, ρ > 0).",
        packings.len(),
        if rho.is_nan() {
            "undetermined: too few packings"
        } else if rho > 0.0 {
            "rises"
        } else {
            "does not rise"
        }
    );
    if let Some(s) = steady {
        match lffs_at(packings, s.phi_local_mean) {
            Some((at, se)) => {
                // Two combined standard errors: the static point's grain-level one and the
                // sheared state's spread between snapshots (conservative: not divided by √n).
                let tol = 2.0 * (se * se + s.lffs_sd_between * s.lffs_sd_between).sqrt();
                let diff = s.lffs_mean - at;
                let place = if diff.abs() <= tol {
                    "is indistinguishable from"
                } else if diff < 0.0 {
                    "sits below"
                } else {
                    "sits above"
                };
                let _ = writeln!(
                    m,
                    "\nSheared steady state (from strain {:.2}, {} snapshots): φ_local = {:.4}, LFFS = {:.4} (sd between snapshots {:.4}). A static packing at the same φ has LFFS {:.4} ± {:.4} (s.e.; linear between the two packings around it). Difference {:+.4} ({:+.1} %) against a threshold of ±{:.4} (2 combined standard errors): the sheared state {place} a static packing at the same φ.",
                    s.strain_from,
                    s.snapshots,
                    s.phi_local_mean,
                    s.lffs_mean,
                    s.lffs_sd_between,
                    at,
                    se,
                    diff,
                    100.0 * (s.lffs_mean / at - 1.0),
                    tol
                );
            }
            None => {
                let _ = writeln!(
                    m,
                    "\nSheared steady state: φ_local = {:.4}, LFFS = {:.4}, outside the static packings' φ range: no comparison at the same φ.",
                    s.phi_local_mean, s.lffs_mean
                );
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(mu: f64, phi: f64, lffs: f64) -> StaticPacking {
        StaticPacking {
            friction: mu,
            phi_local_mean: phi,
            lffs_mean: lffs,
            bulk_grains: 100,
            ..Default::default()
        }
    }

    #[test]
    fn interpolation_and_the_rise_with_phi() {
        let ps = [p(0.0, 0.64, 0.40), p(1.0, 0.56, 0.30), p(0.2, 0.60, 0.36)];
        assert!((lffs_at(&ps, 0.62).unwrap().0 - 0.38).abs() < 1e-12);
        assert!(lffs_at(&ps, 0.50).is_none());
        assert!(rises_with_phi(&ps) > 0.99);
        let falling = [p(0.0, 0.64, 0.30), p(1.0, 0.56, 0.40), p(0.2, 0.60, 0.36)];
        assert!(rises_with_phi(&falling) < -0.99);
        let steady = SteadyMeans {
            phi_local_mean: 0.58,
            lffs_mean: 0.30,
            ..Default::default()
        };
        let md = markdown(&ps, Some(&steady));
        assert!(md.contains("sits below") && md.contains("rises"), "{md}");
        let close = SteadyMeans {
            lffs_mean: 0.3395,
            lffs_sd_between: 0.01,
            ..steady
        };
        assert!(markdown(&ps, Some(&close)).contains("indistinguishable"));
    }
}
