//! [`analyze`]: everything from a sequence of snapshots, written into one folder as CSV
//! tables, PNG figures and `report.md`.
//!
//! The pipeline: per-snapshot fields and networks ([`pools::PerSnapshot`]) → the steady
//! snapshots ([`steady`]) → profiles and grain pools of their bulk ([`pools`]) → the claims →
//! [`tables`], [`figures`] and [`markdown`].

mod figures;
mod markdown;
pub(crate) mod pools;
mod steady;
mod tables;

use super::AnalysisOptions;
use super::claims::{self, Claim, FieldCorrelation};
use super::dissipation::{self, Measured};
use super::inputs::Inputs;
use super::network::Networks;
use super::profile::{self, FieldDef, Profile};
use super::referee::{Referee, referee};
use super::series::{SnapshotRow, StrainSource, snapshot_strains};
use super::stats::Moments;
use super::structure::PairDistribution;
use crate::energy::EnergyRow;
use crate::io::atomic_write;
use crate::observe::SeriesRow;
use crate::snapshot::Snapshot;
use pools::{GrainPools, PerSnapshot, SteadyProfile};
use std::path::{Path, PathBuf};

/// Conditional means of the dynamic fields in one LFFS quantile bin.
#[derive(Clone, Debug)]
pub struct LffsBin {
    pub lffs: Moments,
    pub fields: Vec<(FieldDef, Moments)>,
}

/// The fields the LFFS ↔ dynamics claim speaks of.
pub const DYNAMIC_FIELDS: [FieldDef; 4] = [
    profile::SHEAR_RATE,
    profile::SPIN,
    profile::DEK,
    profile::ELASTIC,
];

/// What [`analyze`] found (everything it wrote, in memory).
#[derive(Clone, Debug)]
pub struct Report {
    pub claims: Vec<Claim>,
    pub rows: Vec<SnapshotRow>,
    pub strain_source: StrainSource,
    /// Indices of the steady snapshots and how they were chosen.
    pub steady: Vec<usize>,
    pub steady_reason: String,
    pub profile: Profile,
    pub lffs_bins: Vec<LffsBin>,
    pub correlations: Vec<FieldCorrelation>,
    /// Pearson correlation of each profile field's bulk z-profile with the LFFS profile.
    pub profile_correlations: Vec<(FieldDef, f64)>,
    /// Per snapshot.
    pub networks: Vec<Networks>,
    /// Mean over the steady snapshots.
    pub steady_networks: Networks,
    pub gr: PairDistribution,
    pub coordination: Vec<f64>,
    /// Claims 2 (both readings) and 3 (regions) as a referee tests them, and the history.
    pub referee: Referee,
    /// Claim 4b's dissipation as the run's energy ledger measured it (with an energy series).
    pub dissipation: Option<Measured>,
    pub files: Vec<PathBuf>,
}

impl Report {
    pub fn claim(&self, id: &str) -> Option<&Claim> {
        self.claims.iter().find(|c| c.id == id)
    }
}

/// Analyses `snapshots` (in time order), with the run's time series when known, writing CSV
/// tables, PNG figures and `report.md` into `out`.
pub fn analyze(
    snapshots: &[Snapshot],
    series: Option<&[SeriesRow]>,
    out: &Path,
    opts: &AnalysisOptions,
) -> anyhow::Result<Report> {
    analyze_with(snapshots, series, None, out, opts)
}

/// [`analyze`] of everything the inputs hold, their energy series included.
pub fn analyze_inputs(
    inputs: &Inputs,
    out: &Path,
    opts: &AnalysisOptions,
) -> anyhow::Result<Report> {
    analyze_with(
        &inputs.snapshots,
        inputs.series(),
        inputs.energy(),
        out,
        opts,
    )
}

fn analyze_with(
    snapshots: &[Snapshot],
    series: Option<&[SeriesRow]>,
    energy: Option<&[EnergyRow]>,
    out: &Path,
    opts: &AnalysisOptions,
) -> anyhow::Result<Report> {
    anyhow::ensure!(!snapshots.is_empty(), "no snapshots to analyse");
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", out.display()))?;
    let (strains, strain_source) = snapshot_strains(snapshots, series);
    let per = PerSnapshot::compute(snapshots, &strains, opts)?;
    let steady = steady::choose(&strains, series, opts.steady_block);
    let steady_profile = SteadyProfile::compute(&per.fields, &steady.snapshots, opts);
    let grain_pools = GrainPools::of(&per, &steady.snapshots);
    let correlations = grain_pools.correlations(&steady_profile);
    let steady_networks = pools::mean_networks(
        &steady
            .snapshots
            .iter()
            .map(|&k| &per.networks[k])
            .collect::<Vec<_>>(),
    );
    // The grain-level forms of claims 2 and 3 stay in `correlations` and the tables; the
    // verdicts come from the referee's readings.
    let referee = referee(
        snapshots,
        &per.fields,
        &per.bulks,
        &per.rows,
        &strains,
        series,
        &steady.snapshots,
        // The bulk LFFS of the steady snapshots, already pooled for claim 1.
        &grain_pools.lffs,
        &opts.thresholds,
        &opts.regions,
    );
    // The ledger's measurement over the steady snapshots' strain range, when there is one.
    let from_strain = steady
        .snapshots
        .first()
        .map_or(f64::INFINITY, |&k| strains[k]);
    let measured = energy.and_then(|rows| dissipation::measure(rows, from_strain));
    let claim_4b = match &measured {
        Some(m) => dissipation::claim(
            steady_networks.weak.count_share,
            steady_networks.weak.shear_share,
            m,
            steady_networks.weak.dissipation_share,
        ),
        None => claims::wfn_dissipative(
            steady_networks.weak.count_share,
            steady_networks.weak.shear_share,
            steady_networks.weak.dissipation_share,
            steady_networks.all.dissipation,
        ),
    };
    let claims = vec![
        claims::heterogeneity(
            &grain_pools.lffs,
            &steady_profile.lffs,
            &steady_profile.lffs_sem,
            &opts.thresholds,
        ),
        referee.claim_2a.clone(),
        referee.claim_2b.clone(),
        referee.claim_3.clone(),
        claims::sfn_backbone(
            steady_networks.strong.count_share,
            steady_networks.strong.shear_share,
            steady_networks.strong.force_share,
            steady_networks.all.shear,
            steady_networks.all.pressure,
            &opts.thresholds,
        ),
        claim_4b,
    ];
    let mut report = Report {
        claims,
        rows: per.rows.clone(),
        strain_source,
        lffs_bins: grain_pools.lffs_bins(opts.lffs_bins.max(1)),
        correlations,
        profile_correlations: steady_profile.correlations_with_lffs(),
        gr: pools::pair_distribution_of(snapshots, &per.fields, &steady.snapshots, opts),
        coordination: pools::coordination(&per, &steady.snapshots),
        profile: steady_profile.profile,
        steady: steady.snapshots,
        steady_reason: steady.reason,
        networks: per.networks.clone(),
        steady_networks,
        referee,
        dissipation: measured,
        files: vec![],
    };
    write_outputs(&mut report, snapshots, &per, series, energy, out, opts)?;
    Ok(report)
}

/// Writes the tables, the figures (when asked) and `report.md`, in that order, and lists them
/// in `report.files`.
fn write_outputs(
    report: &mut Report,
    snapshots: &[Snapshot],
    per: &PerSnapshot,
    series: Option<&[SeriesRow]>,
    energy: Option<&[EnergyRow]>,
    out: &Path,
    opts: &AnalysisOptions,
) -> anyhow::Result<()> {
    let mut files = Vec::new();
    let mut put = |name: &str| {
        let p = out.join(name);
        files.push(p.clone());
        p
    };
    let last = snapshots.len() - 1;
    tables::write_all(
        report,
        &snapshots[last],
        &per.fields[last],
        &per.bulks,
        &mut put,
    )?;
    if opts.figures {
        figures::write_all(report, series, &mut put)?;
    }
    crate::analysis::referee_out::write(&report.referee, &mut put, opts.figures)?;
    crate::analysis::anchors::write_steady(
        &crate::analysis::anchors::SteadyMeans::of(report),
        &put("steady_state.csv"),
    )?;
    if let (Some(m), Some(rows)) = (&report.dissipation, energy) {
        dissipation::write(rows, m, &mut put, opts.figures)?;
    }
    let md_path = put("report.md");
    report.files = files;
    let md = markdown::render(report, opts);
    atomic_write(&md_path, md.as_bytes())?;
    Ok(())
}
