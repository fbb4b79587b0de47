//! Claims 2 and 3 as a referee of the seed paper tests them.
//!
//! - Claim 2, reading (a): the mean LFFS from the generated loose state to the steady state.
//!   It needs snapshots from the start of compaction (`output.snapshot_shear_only = false`);
//!   without them it is inconclusive, and the change from the end of compaction is reported
//!   beside it.
//! - Claim 2, reading (b): each grain's LFFS under steady shear ([`super::persistence`]).
//! - Claim 3 at the scale of regions ([`super::regions`]) over at most
//!   [`MAX_REGION_SNAPSHOTS`] steady snapshots, evenly spread.
//!
//! Also the LFFS history over every snapshot (mean, spread, quantiles, φ, Z against time),
//! written as `history.csv` and `history.png`.

use super::claims::{self, Claim, Thresholds, Verdict};
use super::coarse::Geometry;
use super::grain::GrainFields;
use super::persistence::{Frame, Persistence, claim_2b, persistence};
use super::profile::{self, FieldDef};
use super::regions::{
    RegionFrame, RegionOptions, RegionRow, RegionSetup, claim_3, region_correlations,
};
use super::series::SnapshotRow;
use crate::observe::SeriesRow;
use crate::snapshot::Snapshot;

/// Steady snapshots the region analysis uses at most.
pub const MAX_REGION_SNAPSHOTS: usize = 12;

/// The fields of the region analysis; the first four are the claim's.
pub const REGION_FIELDS: [FieldDef; 5] = [
    profile::SHEAR_RATE,
    profile::SPIN,
    profile::DEK,
    profile::ELASTIC,
    profile::PHI,
];

/// Strain within which a grain's LFFS must decorrelate for reading (b) to hold: a unit
/// strain moves a grain past its neighbours one layer over, renewing its cage.
pub const RENEWAL_STRAIN: f64 = 1.0;

/// Strain over which the share of changing grains is measured.
pub const SHARE_STRAIN: f64 = 0.1;

/// One snapshot of the history.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HistoryRow {
    pub step: u64,
    pub time: f64,
    /// 0 compaction, 1 shear, 2 free; 255 unknown.
    pub stage: u8,
    pub strain: f64,
    pub lffs_mean: f64,
    pub lffs_sd: f64,
    pub lffs_q10: f64,
    pub lffs_q50: f64,
    pub lffs_q90: f64,
    pub phi_global: f64,
    pub coordination: f64,
    pub bulk: usize,
}

pub const HISTORY_HEADER: [&str; 12] = [
    "step",
    "time_s",
    "stage",
    "strain",
    "lffs_mean",
    "lffs_sd",
    "lffs_q10",
    "lffs_q50",
    "lffs_q90",
    "phi_global",
    "coordination",
    "n_bulk_grains",
];

impl HistoryRow {
    pub fn values(&self) -> [f64; 12] {
        [
            self.step as f64,
            self.time,
            self.stage as f64,
            self.strain,
            self.lffs_mean,
            self.lffs_sd,
            self.lffs_q10,
            self.lffs_q50,
            self.lffs_q90,
            self.phi_global,
            self.coordination,
            self.bulk as f64,
        ]
    }
}

/// What the referee found.
#[derive(Clone, Debug)]
pub struct Referee {
    pub history: Vec<HistoryRow>,
    pub claim_2a: Claim,
    pub claim_2b: Claim,
    pub persistence: Persistence,
    pub claim_3: Claim,
    pub regions: Vec<RegionRow>,
    /// Snapshot indices the region analysis used.
    pub region_snapshots: Vec<usize>,
    pub region_options: RegionOptions,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// The stage of each snapshot from the run's time series (255 without one).
pub fn snapshot_stages(snaps: &[Snapshot], series: Option<&[SeriesRow]>) -> Vec<u8> {
    let Some(rows) = series.filter(|r| !r.is_empty()) else {
        return vec![255; snaps.len()];
    };
    let mut rows: Vec<&SeriesRow> = rows.iter().collect();
    rows.sort_by_key(|r| r.step);
    snaps
        .iter()
        .map(|s| {
            // The first row at or after the snapshot: its stage is the one the step belongs to.
            let k = rows.partition_point(|r| r.step < s.step);
            rows[k.min(rows.len() - 1)].stage.code()
        })
        .collect()
}

fn history(
    rows: &[SnapshotRow],
    stages: &[u8],
    fields: &[GrainFields],
    bulks: &[Vec<usize>],
) -> Vec<HistoryRow> {
    rows.iter()
        .enumerate()
        .map(|(k, r)| {
            let mut v: Vec<f64> = bulks[k]
                .iter()
                .map(|&i| fields[k].lffs[i])
                .filter(|x| x.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            HistoryRow {
                step: r.step,
                time: r.time,
                stage: stages[k],
                strain: r.strain,
                lffs_mean: r.lffs_mean,
                lffs_sd: r.lffs_sd,
                lffs_q10: quantile(&v, 0.1),
                lffs_q50: quantile(&v, 0.5),
                lffs_q90: quantile(&v, 0.9),
                phi_global: r.phi_global,
                coordination: r.coordination,
                bulk: v.len(),
            }
        })
        .collect()
}

/// Claim 2 (a): from the loose state. `first` and `first_shear` are snapshot indices; the
/// steady pool is the bulk LFFS of the steady snapshots.
#[allow(clippy::too_many_arguments)]
fn claim_2a(
    lffs_of: &dyn Fn(usize) -> Vec<f64>,
    stages: &[u8],
    strains: &[f64],
    times: &[f64],
    steady: &[usize],
    steady_pool: &[f64],
    th: &Thresholds,
) -> Claim {
    let n = strains.len();
    let steady_strain = (
        steady
            .iter()
            .map(|&k| strains[k])
            .fold(f64::INFINITY, f64::min),
        steady
            .iter()
            .map(|&k| strains[k])
            .fold(f64::NEG_INFINITY, f64::max),
    );
    let first_shear = (0..n).find(|&k| stages[k] == 1);
    let from_end = first_shear.map(|k| {
        claims::change_with_shear(&lffs_of(k), strains[k], steady_pool, steady_strain, n, th)
    });
    let loose = stages.first() == Some(&0);
    let mut c = if loose {
        let mut c =
            claims::change_with_shear(&lffs_of(0), strains[0], steady_pool, steady_strain, n, th);
        c.measured = format!(
            "generated loose state (first snapshot, t = {:.4} s, in compaction): {}",
            times[0], c.measured
        );
        c
    } else {
        Claim {
            id: "2a",
            statement: "",
            verdict: Verdict::Inconclusive,
            measured: "the snapshots start after compaction".into(),
            why: "the generated loose state was not observed (the snapshots start at shear; run with output.snapshot_shear_only = false)".into(),
        }
    };
    if let Some(e) = from_end {
        c.measured = format!(
            "{}; from the end of compaction instead: {}",
            c.measured, e.measured
        );
        if loose && c.verdict == Verdict::Holds && e.verdict == Verdict::DoesNotHold {
            c.why = format!(
                "{}; the change happens during compaction: from the end of compaction the mean LFFS stays within the threshold",
                c.why
            );
        }
    }
    c.id = "2a";
    c.statement = "LFFS changes strongly with shearing — reading (a): the mean LFFS from the generated loose state to the steady state";
    c
}

/// Claims 2 (both readings) and 3 (regions) and the history. `steady` are indices into
/// `snaps`; `bulks` the bulk grains of each snapshot.
#[allow(clippy::too_many_arguments)]
pub fn referee(
    snaps: &[Snapshot],
    fields: &[GrainFields],
    bulks: &[Vec<usize>],
    rows: &[SnapshotRow],
    strains: &[f64],
    series: Option<&[SeriesRow]>,
    steady: &[usize],
    steady_pool: &[f64],
    th: &Thresholds,
    region_options: &RegionOptions,
) -> Referee {
    let stages = snapshot_stages(snaps, series);
    let history = history(rows, &stages, fields, bulks);
    let lffs_of = |k: usize| -> Vec<f64> {
        bulks[k]
            .iter()
            .map(|&i| fields[k].lffs[i])
            .filter(|v| v.is_finite())
            .collect()
    };
    let times: Vec<f64> = snaps.iter().map(|s| s.time).collect();
    let claim_2a = claim_2a(&lffs_of, &stages, strains, &times, steady, steady_pool, th);

    // Reading (b): the bulk grains of the steady snapshots, by id.
    let frames: Vec<Frame> = steady
        .iter()
        .map(|&k| {
            let mut values = vec![f64::NAN; fields[k].len()];
            for &i in &bulks[k] {
                values[i] = fields[k].lffs[i];
            }
            Frame {
                strain: strains[k],
                ids: snaps[k].ids[..fields[k].len()].to_vec(),
                values,
            }
        })
        .collect();
    let persistence = persistence(&frames, frames.len().saturating_sub(1), SHARE_STRAIN);
    let claim_2b = claim_2b(&persistence, RENEWAL_STRAIN);

    // Claim 3: regions.
    let m = steady.len().min(MAX_REGION_SNAPSHOTS);
    let region_snapshots: Vec<usize> = (0..m)
        .map(|j| steady[(j * steady.len()) / m.max(1)])
        .collect();
    let region_frames: Vec<RegionFrame> = region_snapshots
        .iter()
        .map(|&k| RegionFrame::of(&snaps[k], &fields[k], &REGION_FIELDS))
        .collect();
    let regions = match region_snapshots
        .first()
        .and_then(|&k| Some((k, fields[k].slab?)))
    {
        Some((k, slab)) => {
            let setup = RegionSetup {
                geom: Geometry::of_domain(&snaps[k].domain),
                z_lo: slab.z_lo,
                z_hi: slab.z_hi,
                d_mean: slab.d_mean,
            };
            region_correlations(&region_frames, &setup, region_options)
        }
        None => vec![],
    };
    let labels: Vec<&str> = REGION_FIELDS.iter().map(|f| f.label).collect();
    let claim_3 = claim_3(&regions, &labels, &[0, 1, 2, 3], region_options);
    Referee {
        history,
        claim_2a,
        claim_2b,
        persistence,
        claim_3,
        regions,
        region_snapshots,
        region_options: *region_options,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claim_2a_needs_the_loose_state_and_flips_with_the_data() {
        let th = Thresholds::default();
        let steady_pool = vec![0.40; 200];
        let steady_pool = steady_pool
            .iter()
            .enumerate()
            .map(|(k, v)| v + 0.001 * (k % 7) as f64)
            .collect::<Vec<_>>();
        let noisy = |v: f64| -> Vec<f64> { (0..50).map(|k| v + 0.001 * (k % 5) as f64).collect() };
        let lffs = |k: usize| if k == 0 { noisy(0.30) } else { noisy(0.40) };
        let strains = [0.0, 0.0, 0.5, 1.0, 1.5];
        let times = [0.01, 0.1, 0.2, 0.3, 0.4];
        let steady = [3, 4];
        let c = claim_2a(
            &lffs,
            &[0, 0, 1, 1, 1],
            &strains,
            &times,
            &steady,
            &steady_pool,
            &th,
        );
        assert_eq!(c.id, "2a");
        assert_eq!(c.verdict, Verdict::Holds, "{c:?}");
        assert!(c.measured.contains("loose state") && c.measured.contains("end of compaction"));
        assert!(c.why.contains("during compaction"), "{}", c.why);
        // Same data but the loose state equal to the steady one: does not hold.
        let flat = |_: usize| noisy(0.40);
        let c = claim_2a(
            &flat,
            &[0, 0, 1, 1, 1],
            &strains,
            &times,
            &steady,
            &steady_pool,
            &th,
        );
        assert_eq!(c.verdict, Verdict::DoesNotHold, "{c:?}");
        // Snapshots from shear only: the loose state is not observed.
        let c = claim_2a(
            &lffs,
            &[1, 1, 1, 1, 1],
            &strains,
            &times,
            &steady,
            &steady_pool,
            &th,
        );
        assert_eq!(c.verdict, Verdict::Inconclusive);
    }
}
