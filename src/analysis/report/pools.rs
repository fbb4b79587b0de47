//! What the report pools: per-snapshot fields, the bulk of each snapshot, the profiles over
//! the steady snapshots, the steady bulk's grain values and their LFFS bins, g(r), the
//! coordination distribution and the mean force networks.

use super::{DYNAMIC_FIELDS, LffsBin};
use crate::analysis::AnalysisOptions;
use crate::analysis::claims::{self, FieldCorrelation};
use crate::analysis::grain::{GrainFields, grain_fields};
use crate::analysis::network::{NetworkStats, Networks, networks};
use crate::analysis::profile::{self, FieldDef, PROFILE_FIELDS, Profile, profiles};
use crate::analysis::series::{SnapshotRow, row_of};
use crate::analysis::stats::{moments, pearson, quantile_bins};
use crate::analysis::structure::{PairDistribution, coordination_distribution, pair_distribution};
use crate::snapshot::Snapshot;

/// Per-grain fields, bulk grains, force networks and time-series row of every snapshot.
pub(super) struct PerSnapshot {
    pub fields: Vec<GrainFields>,
    /// Indices of the bulk grains (see [`bulk_of`]).
    pub bulks: Vec<Vec<usize>>,
    pub networks: Vec<Networks>,
    pub rows: Vec<SnapshotRow>,
}

impl PerSnapshot {
    pub fn compute(
        snapshots: &[Snapshot],
        strains: &[f64],
        opts: &AnalysisOptions,
    ) -> anyhow::Result<PerSnapshot> {
        let field_opts = opts.field_options();
        let mut per = PerSnapshot {
            fields: Vec::with_capacity(snapshots.len()),
            bulks: Vec::with_capacity(snapshots.len()),
            networks: Vec::with_capacity(snapshots.len()),
            rows: Vec::with_capacity(snapshots.len()),
        };
        for (k, s) in snapshots.iter().enumerate() {
            let g = grain_fields(s, &field_opts)?;
            let bulk = bulk_of(&g, opts.wall_exclusion);
            let volume = g.slab.map_or(0.0, |sl| sl.volume());
            let n = networks(s, volume);
            per.rows.push(row_of(s, &g, &bulk, &n, strains[k]));
            per.fields.push(g);
            per.bulks.push(bulk);
            per.networks.push(n);
        }
        Ok(per)
    }
}

/// Grains with a finite LFFS more than `exclusion` mean diameters from both plates; all
/// grains with a finite LFFS when none are (or when there are no plates: none).
pub(crate) fn bulk_of(g: &GrainFields, exclusion: f64) -> Vec<usize> {
    let Some(slab) = g.slab else {
        return vec![];
    };
    let (lo, hi) = (
        exclusion * slab.d_mean,
        slab.height() - exclusion * slab.d_mean,
    );
    let b: Vec<usize> = (0..g.len())
        .filter(|&k| g.z[k] >= lo && g.z[k] <= hi && g.lffs[k].is_finite())
        .collect();
    if b.is_empty() {
        (0..g.len()).filter(|&k| g.lffs[k].is_finite()).collect()
    } else {
        b
    }
}

/// The z-profiles over the steady snapshots, and the bins of the bulk among them.
pub(super) struct SteadyProfile {
    pub profile: Profile,
    /// Bins away from the plates with at least two grains (all such bins when fewer than
    /// three are).
    bulk_bins: Vec<usize>,
    /// The LFFS profile over the bulk bins, and its standard errors.
    pub lffs: Vec<f64>,
    pub lffs_sem: Vec<f64>,
}

impl SteadyProfile {
    pub fn compute(fields: &[GrainFields], steady: &[usize], opts: &AnalysisOptions) -> Self {
        let pool: Vec<&GrainFields> = steady.iter().map(|&k| &fields[k]).collect();
        let profile = profiles(&pool, opts.bin_width, &PROFILE_FIELDS);
        let gap_in_diameters: f64 = steady
            .iter()
            .filter_map(|&k| fields[k].slab.map(|s| s.height() / s.d_mean))
            .sum::<f64>()
            / steady.len() as f64;
        let bulk_bins: Vec<usize> = (0..profile.z.len())
            .filter(|&b| {
                profile.z[b] >= opts.wall_exclusion
                    && profile.z[b] <= gap_in_diameters - opts.wall_exclusion
                    && profile.count[b] >= 2
            })
            .collect();
        let bulk_bins: Vec<usize> = if bulk_bins.len() >= 3 {
            bulk_bins
        } else {
            (0..profile.z.len())
                .filter(|&b| profile.count[b] >= 2)
                .collect()
        };
        let lffs_sem = {
            let m = profile.field("lffs").unwrap_or(&[]);
            bulk_bins.iter().map(|&b| m[b].sem).collect()
        };
        let mut steady_profile = SteadyProfile {
            profile,
            bulk_bins,
            lffs: vec![],
            lffs_sem,
        };
        steady_profile.lffs = steady_profile.bulk("lffs");
        steady_profile
    }

    /// The profile of the field `key` over the bulk bins.
    pub fn bulk(&self, key: &str) -> Vec<f64> {
        let m = self.profile.means(key);
        self.bulk_bins.iter().map(|&b| m[b]).collect()
    }

    /// Pearson correlation of every other profile field's bulk profile with the LFFS one
    /// (over the bins where both are finite).
    pub fn correlations_with_lffs(&self) -> Vec<(FieldDef, f64)> {
        PROFILE_FIELDS
            .iter()
            .filter(|f| f.key != "lffs")
            .map(|f| {
                let v = self.bulk(f.key);
                let (a, b): (Vec<f64>, Vec<f64>) = self
                    .lffs
                    .iter()
                    .zip(&v)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| (*a, *b))
                    .unzip();
                (*f, pearson(&a, &b))
            })
            .collect()
    }
}

/// The values of the bulk grains of the steady snapshots, pooled in snapshot order.
pub(super) struct GrainPools {
    pub lffs: Vec<f64>,
    /// One pool per field of [`DYNAMIC_FIELDS`].
    pub dynamic: Vec<Vec<f64>>,
}

impl GrainPools {
    pub fn of(per: &PerSnapshot, steady: &[usize]) -> GrainPools {
        let pooled = |f: &FieldDef| -> Vec<f64> {
            let get = f.get;
            steady
                .iter()
                .flat_map(|&k| per.bulks[k].iter().map(move |&i| get(&per.fields[k], i)))
                .collect()
        };
        GrainPools {
            lffs: pooled(&profile::LFFS),
            dynamic: DYNAMIC_FIELDS.iter().map(pooled).collect(),
        }
    }

    /// Moments of the LFFS and of the dynamic fields in `n_bins` LFFS quantile bins.
    pub fn lffs_bins(&self, n_bins: usize) -> Vec<LffsBin> {
        quantile_bins(&self.lffs, n_bins)
            .iter()
            .map(|idx| LffsBin {
                lffs: moments(&idx.iter().map(|&i| self.lffs[i]).collect::<Vec<_>>()),
                fields: DYNAMIC_FIELDS
                    .iter()
                    .zip(&self.dynamic)
                    .map(|(f, v)| {
                        let x: Vec<f64> = idx
                            .iter()
                            .map(|&i| v[i])
                            .filter(|v| v.is_finite())
                            .collect();
                        (*f, moments(&x))
                    })
                    .collect(),
            })
            .collect()
    }

    /// LFFS ↔ each dynamic field, grain by grain and profile against profile.
    pub fn correlations(&self, steady_profile: &SteadyProfile) -> Vec<FieldCorrelation> {
        DYNAMIC_FIELDS
            .iter()
            .zip(&self.dynamic)
            .map(|(f, v)| {
                claims::correlate(
                    *f,
                    &self.lffs,
                    v,
                    &steady_profile.lffs,
                    &steady_profile.bulk(f.key),
                )
            })
            .collect()
    }
}

/// g(r) of the flowing grains, averaged over the steady snapshots that have plates (those
/// with another bin count than the first are left out).
pub(super) fn pair_distribution_of(
    snapshots: &[Snapshot],
    fields: &[GrainFields],
    steady: &[usize],
    opts: &AnalysisOptions,
) -> PairDistribution {
    let mut gr = PairDistribution::default();
    let mut count = 0usize;
    for &k in steady {
        let s = &snapshots[k];
        let Some(slab) = fields[k].slab else { continue };
        let p = pair_distribution(
            &s.domain,
            &s.pos[..s.n_free],
            slab.d_mean,
            opts.gr_max,
            opts.gr_dr,
        );
        if count == 0 {
            gr = p;
            count = 1;
        } else if p.g.len() == gr.g.len() {
            for (a, b) in gr.g.iter_mut().zip(&p.g) {
                *a += b;
            }
            count += 1;
        }
    }
    if count > 1 {
        for a in gr.g.iter_mut() {
            *a /= count as f64;
        }
    }
    gr
}

/// Distribution of the coordination number over the bulk grains of the steady snapshots.
pub(super) fn coordination(per: &PerSnapshot, steady: &[usize]) -> Vec<f64> {
    let pool: Vec<u32> = steady
        .iter()
        .flat_map(|&k| {
            per.bulks[k]
                .iter()
                .map(move |&i| per.fields[k].coordination[i])
        })
        .collect();
    coordination_distribution(&pool)
}

/// The mean of the snapshots' networks, statistic by statistic.
pub(super) fn mean_networks(v: &[&Networks]) -> Networks {
    Networks {
        threshold: v.iter().map(|n| n.threshold).sum::<f64>() / v.len().max(1) as f64,
        all: mean_stats(&v.iter().map(|n| &n.all).collect::<Vec<_>>()),
        strong: mean_stats(&v.iter().map(|n| &n.strong).collect::<Vec<_>>()),
        weak: mean_stats(&v.iter().map(|n| &n.weak).collect::<Vec<_>>()),
    }
}

fn mean_stats(v: &[&NetworkStats]) -> NetworkStats {
    let n = v.len().max(1) as f64;
    let avg = |f: &dyn Fn(&NetworkStats) -> f64| v.iter().map(|s| f(s)).sum::<f64>() / n;
    NetworkStats {
        count: (v.iter().map(|s| s.count).sum::<usize>() as f64 / n).round() as usize,
        count_share: avg(&|s| s.count_share),
        mean_force: avg(&|s| s.mean_force),
        force_share: avg(&|s| s.force_share),
        stress: v
            .iter()
            .map(|s| s.stress)
            .fold(glam::DMat3::ZERO, |a, b| a + b)
            * (1.0 / n),
        shear: avg(&|s| s.shear),
        shear_share: avg(&|s| s.shear_share),
        pressure: avg(&|s| s.pressure),
        pressure_share: avg(&|s| s.pressure_share),
        fabric: v
            .iter()
            .map(|s| s.fabric)
            .fold(glam::DMat3::ZERO, |a, b| a + b)
            * (1.0 / n),
        anisotropy: avg(&|s| s.anisotropy),
        dissipation: avg(&|s| s.dissipation),
        dissipation_share: avg(&|s| s.dissipation_share),
    }
}
