//! Claim 3 at the scale of regions: LFFS and the dynamic fields coarse-grained with Gaussian
//! widths w (mean diameters), correlated region by region, with spatial block-bootstrap
//! intervals and with the distance to the nearest plate held fixed.
//!
//! For each width: every field of every snapshot is coarse-grained at the grains' centres
//! ([`super::coarse`]); the correlation length ξ of each coarse field is measured
//! ([`super::bootstrap::correlation_length`]) and the bootstrap blocks are the fewest that tile
//! the cell with sides ≥ max ξ (at least two per axis; a row says when that floor made them
//! smaller than ξ). Blocks pool the snapshots. Coefficients: Pearson and Spearman of the
//! coarse fields, and the partial Spearman coefficient: ranks minus their trend in the distance
//! to the nearest plate (bin means of 0.5 d joined by lines), correlated.
//!
//! The verdict is from effect size, never from the number of grains: a field "holds" when its
//! partial Spearman coefficient is ≤ −0.3 at some w ≥ 2 d with an interval that excludes 0;
//! "does not hold" when at every w ≥ 2 d the interval excludes −0.3 from below (no strong
//! anti-correlation is compatible with the data), or when a strong positive correlation is
//! found; otherwise inconclusive.

use super::bootstrap::{
    BlockGrid, BootstrapOptions, Interval, block_bootstrap, correlation_length, finite_ranks,
    residual_by_bins,
};
use super::claims::{Claim, Verdict};
use super::coarse::{Geometry, coarse_grain};
use super::grain::GrainFields;
use super::profile::FieldDef;
use crate::snapshot::Snapshot;
use glam::DVec3;

/// The widths of the claim, mean diameters.
pub const WIDTHS: [f64; 4] = [1.0, 2.0, 3.0, 5.0];

/// One snapshot's grains: positions, distance to the nearest plate, LFFS and the other fields.
#[derive(Clone, Debug, Default)]
pub struct RegionFrame {
    pub pos: Vec<DVec3>,
    /// m.
    pub plate_distance: Vec<f64>,
    pub lffs: Vec<f64>,
    pub fields: Vec<Vec<f64>>,
}

impl RegionFrame {
    /// The flowing grains of a snapshot with the given fields.
    pub fn of(s: &Snapshot, g: &GrainFields, fields: &[FieldDef]) -> RegionFrame {
        let n = g.len();
        let h = g.slab.map_or(f64::NAN, |sl| sl.height());
        RegionFrame {
            pos: s.pos[..n].to_vec(),
            plate_distance: g.z.iter().map(|z| z.min(h - z)).collect(),
            lffs: g.lffs.clone(),
            fields: fields
                .iter()
                .map(|f| (0..n).map(|k| (f.get)(g, k)).collect())
                .collect(),
        }
    }
}

/// The cell the frames live in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionSetup {
    pub geom: Geometry,
    /// Bottom and top plate planes, m (the bootstrap blocks tile z between them).
    pub z_lo: f64,
    pub z_hi: f64,
    /// Length unit, m.
    pub d_mean: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionOptions {
    pub widths: &'static [f64],
    /// Bins of the plate distance for the partial coefficient, mean diameters.
    pub plate_bin: f64,
    /// Bin of C(r) for the correlation length, mean diameters.
    pub xi_dr: f64,
    /// About this many reference grains per frame for C(r).
    pub xi_references: usize,
    pub bootstrap: BootstrapOptions,
    /// |r| that counts as a strong regional correlation.
    pub threshold: f64,
    /// Smallest width at which the verdict looks, mean diameters.
    pub min_width: f64,
}

impl Default for RegionOptions {
    fn default() -> Self {
        RegionOptions {
            widths: &WIDTHS,
            plate_bin: 0.5,
            xi_dr: 0.5,
            xi_references: 300,
            bootstrap: BootstrapOptions::default(),
            threshold: 0.3,
            min_width: 2.0,
        }
    }
}

/// One field at one width.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionRow {
    /// Index into the frames' `fields`.
    pub field: usize,
    pub width: f64,
    pub samples: usize,
    /// Largest correlation length of the coarse fields at this width, mean diameters.
    pub xi: f64,
    /// Smallest block side, mean diameters, and the number of blocks.
    pub block_side: f64,
    pub blocks: usize,
    pub pearson: Interval,
    pub spearman: Interval,
    /// Spearman with the plate distance held fixed: the verdict's coefficient.
    pub partial: Interval,
}

impl RegionRow {
    /// Blocks smaller than the correlation length (the two-per-axis floor bound).
    pub fn undersized(&self) -> bool {
        self.block_side < self.xi
    }
}

/// r(w) of LFFS against every field of the frames, at every width.
pub fn region_correlations(
    frames: &[RegionFrame],
    setup: &RegionSetup,
    opts: &RegionOptions,
) -> Vec<RegionRow> {
    let nf = frames.first().map_or(0, |f| f.fields.len());
    let d = setup.d_mean;
    let mut rows = Vec::new();
    if frames.is_empty() || d.is_nan() || d <= 0.0 {
        return rows;
    }
    let plate: Vec<f64> = frames
        .iter()
        .flat_map(|f| f.plate_distance.iter().map(|p| p / d))
        .collect();
    let half = 0.5 * setup.geom.len.x.min(setup.geom.len.y);
    for &w in opts.widths {
        // Coarse fields, pooled over frames: [0] LFFS, [1..] the fields.
        let mut pooled: Vec<Vec<f64>> = vec![Vec::new(); nf + 1];
        let mut xi: f64 = 0.0;
        for f in frames {
            let mut all: Vec<&[f64]> = vec![&f.lffs];
            all.extend(f.fields.iter().map(|v| v.as_slice()));
            let cg = coarse_grain(&f.pos, &all, &setup.geom, w * d);
            if xi == 0.0 {
                let stride = (f.pos.len() / opts.xi_references.max(1)).max(1);
                for v in &cg {
                    let l =
                        correlation_length(&f.pos, v, &setup.geom, opts.xi_dr * d, half, stride);
                    if l.is_finite() {
                        xi = xi.max(l / d);
                    }
                }
            }
            for (p, v) in pooled.iter_mut().zip(cg) {
                p.extend(v);
            }
        }
        let grid = BlockGrid::new(&setup.geom, setup.z_lo, setup.z_hi, xi * d);
        let block: Vec<usize> = frames
            .iter()
            .flat_map(|f| f.pos.iter().map(|p| grid.block_of(&setup.geom, *p)))
            .collect();
        let lffs_rank = finite_ranks(&pooled[0]);
        let lffs_part = residual_by_bins(&lffs_rank, &plate, opts.plate_bin);
        for k in 0..nf {
            let y = &pooled[k + 1];
            let y_rank = finite_ranks(y);
            let y_part = residual_by_bins(&y_rank, &plate, opts.plate_bin);
            let bs =
                |a: &[f64], b: &[f64]| block_bootstrap(a, b, &block, grid.count(), &opts.bootstrap);
            rows.push(RegionRow {
                field: k,
                width: w,
                samples: (0..y.len())
                    .filter(|&i| y[i].is_finite() && pooled[0][i].is_finite())
                    .count(),
                xi,
                block_side: grid.min_side() / d,
                blocks: grid.count(),
                pearson: bs(&pooled[0], y),
                spearman: bs(&lffs_rank, &y_rank),
                partial: bs(&lffs_part, &y_part),
            });
        }
    }
    rows
}

/// The verdict of one field from its rows (see the module docs).
pub fn field_verdict(rows: &[&RegionRow], opts: &RegionOptions) -> Verdict {
    let wide: Vec<&&RegionRow> = rows
        .iter()
        .filter(|r| r.width >= opts.min_width && r.partial.estimate.is_finite())
        .collect();
    let t = opts.threshold;
    if wide.is_empty() {
        return Verdict::Inconclusive;
    }
    if wide
        .iter()
        .any(|r| r.partial.estimate <= -t && r.partial.hi < 0.0)
    {
        Verdict::Holds
    } else if wide
        .iter()
        .any(|r| r.partial.estimate >= t && r.partial.lo > 0.0)
        || wide.iter().all(|r| r.partial.lo > -t)
    {
        Verdict::DoesNotHold
    } else {
        Verdict::Inconclusive
    }
}

/// Claim 3 from the rows of the dynamic fields (`labels[k]` names field k; fields whose index
/// is not in `dynamic` are reported by the table only, not judged).
pub fn claim_3(
    rows: &[RegionRow],
    labels: &[&str],
    dynamic: &[usize],
    opts: &RegionOptions,
) -> Claim {
    let mut parts = Vec::new();
    let mut verdicts = Vec::new();
    for &k in dynamic {
        let mine: Vec<&RegionRow> = rows.iter().filter(|r| r.field == k).collect();
        let v = field_verdict(&mine, opts);
        verdicts.push((labels[k], v));
        let best = mine
            .iter()
            .filter(|r| r.width >= opts.min_width && r.partial.estimate.is_finite())
            .min_by(|a, b| a.partial.estimate.total_cmp(&b.partial.estimate));
        let rw = mine
            .iter()
            .map(|r| format!("{:+.2}", r.partial.estimate))
            .collect::<Vec<_>>()
            .join("/");
        parts.push(match best {
            Some(b) => format!(
                "{}: partial ρ(w = {}) = {rw}, strongest at w ≥ {} d: {:+.3} [{:+.3}, {:+.3}] at w = {} d ({} blocks of ≥ {:.1} d, ξ = {:.1} d) → {v}",
                labels[k],
                mine.iter()
                    .map(|r| format!("{}", r.width))
                    .collect::<Vec<_>>()
                    .join("/"),
                opts.min_width,
                b.partial.estimate,
                b.partial.lo,
                b.partial.hi,
                b.width,
                b.blocks,
                b.block_side,
                b.xi
            ),
            None => format!("{}: no rows → {v}", labels[k]),
        });
    }
    let measured = format!(
        "{}; threshold |ρ| ≥ {} at some w ≥ {} d with its {:.0} % block-bootstrap interval excluding 0",
        parts.join("; "),
        opts.threshold,
        opts.min_width,
        100.0 * opts.bootstrap.level
    );
    let all = |x: Verdict| !verdicts.is_empty() && verdicts.iter().all(|(_, v)| *v == x);
    let named = |x: Verdict| {
        verdicts
            .iter()
            .filter(|(_, v)| *v == x)
            .map(|(l, _)| *l)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (verdict, why) = if all(Verdict::Holds) {
        (
            Verdict::Holds,
            "every field is strongly anti-correlated with LFFS region by region, with the plates held fixed".to_string(),
        )
    } else if verdicts.iter().any(|(_, v)| *v == Verdict::DoesNotHold) {
        (
            Verdict::DoesNotHold,
            format!(
                "no strong regional anti-correlation with LFFS (plates held fixed) for {}",
                named(Verdict::DoesNotHold)
            ),
        )
    } else {
        (
            Verdict::Inconclusive,
            format!(
                "the intervals leave a strong anti-correlation open for {}",
                named(Verdict::Inconclusive)
            ),
        )
    };
    super::claims::claim_3(verdict, measured, why)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const LEN: DVec3 = DVec3::new(32.0, 16.0, 16.0);

    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        let u: f64 = rng.gen_range(f64::EPSILON..1.0);
        let v: f64 = rng.gen_range(0.0..1.0);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    fn setup() -> RegionSetup {
        RegionSetup {
            geom: Geometry {
                lo: DVec3::ZERO,
                len: LEN,
                periodic: [true, true, false],
            },
            z_lo: 0.0,
            z_hi: LEN.z,
            d_mean: 1.0,
        }
    }

    /// Random grains at the packing's number density (1.1 per d³) with LFFS = a(p) + noise and
    /// one field = b(p) + noise (independent noises of sd `noise`).
    fn frame(
        seed: u64,
        noise: f64,
        a: impl Fn(DVec3) -> f64,
        b: impl Fn(DVec3) -> f64,
    ) -> RegionFrame {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = (1.1 * LEN.x * LEN.y * LEN.z) as usize;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..LEN.x),
                    rng.gen_range(0.0..LEN.y),
                    rng.gen_range(0.0..LEN.z),
                )
            })
            .collect();
        let lffs = pos
            .iter()
            .map(|p| a(*p) + noise * gauss(&mut rng))
            .collect();
        let field = pos
            .iter()
            .map(|p| b(*p) + noise * gauss(&mut rng))
            .collect();
        RegionFrame {
            plate_distance: pos.iter().map(|p| p.z.min(LEN.z - p.z)).collect(),
            pos,
            lffs,
            fields: vec![field],
        }
    }

    fn wave(p: DVec3) -> f64 {
        (std::f64::consts::TAU * p.x / LEN.x).sin()
    }

    fn opts() -> RegionOptions {
        RegionOptions {
            bootstrap: BootstrapOptions {
                replicates: 500,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn a_field_correlated_at_region_scale_but_not_at_grain_scale() {
        let f = frame(1, 20.0, wave, |p| -wave(p));
        // Grain by grain the correlation is buried in the noise.
        let raw = crate::analysis::stats::pearson(&f.lffs, &f.fields[0]);
        assert!(raw.abs() < 0.03, "{raw}");
        let o = opts();
        let rows = region_correlations(&[f], &setup(), &o);
        assert_eq!(rows.len(), WIDTHS.len());
        let at = |w: f64| rows.iter().find(|r| r.width == w).unwrap();
        assert!(at(1.0).partial.estimate.abs() < 0.15, "{:?}", at(1.0));
        assert!(at(3.0).partial.estimate < -0.35, "{:?}", at(3.0));
        assert!(at(5.0).partial.estimate < -0.5, "{:?}", at(5.0));
        assert!(at(5.0).pearson.hi < 0.0 && at(5.0).spearman.hi < 0.0);
        // Blocks grow with the width, and are at least the correlation length where possible.
        assert!(at(5.0).xi > at(1.0).xi);
        assert!(at(1.0).block_side >= at(1.0).xi);
        assert_eq!(
            field_verdict(&rows.iter().collect::<Vec<_>>(), &o),
            Verdict::Holds
        );
        let c = claim_3(&rows, &["X"], &[0], &o);
        assert_eq!(c.verdict, Verdict::Holds);
        assert!(c.measured.contains("X: partial"));
    }

    #[test]
    fn the_verdict_flips_when_the_data_flip() {
        let o = opts();
        let f = frame(2, 20.0, wave, wave);
        let rows = region_correlations(&[f], &setup(), &o);
        assert!(
            rows.iter()
                .find(|r| r.width == 5.0)
                .unwrap()
                .partial
                .estimate
                > 0.5
        );
        assert_eq!(
            claim_3(&rows, &["X"], &[0], &o).verdict,
            Verdict::DoesNotHold
        );
    }

    #[test]
    fn uncorrelated_fields_give_intervals_that_cover_zero() {
        let o = opts();
        let f = frame(3, 1.0, |_| 0.0, |_| 0.0);
        let rows = region_correlations(&[f], &setup(), &o);
        for r in &rows {
            assert!(r.partial.covers(0.0), "{r:?}");
            assert!(r.pearson.covers(0.0), "{r:?}");
        }
        assert_ne!(claim_3(&rows, &["X"], &[0], &o).verdict, Verdict::Holds);
    }

    #[test]
    fn a_shared_dependence_on_the_plate_distance_is_held_fixed() {
        // Both follow the distance to the plates (layering), nothing else: the raw coefficient
        // is strong, the partial one is not.
        let o = opts();
        let layer = |p: DVec3| (-p.z.min(LEN.z - p.z) / 2.0).exp();
        let f = frame(4, 1.0, layer, |p| -layer(p));
        let rows = region_correlations(&[f], &setup(), &o);
        let r3 = rows.iter().find(|r| r.width == 3.0).unwrap();
        assert!(r3.spearman.estimate < -0.5, "{r3:?}");
        assert!(r3.partial.estimate.abs() < 0.2, "{r3:?}");
        assert_ne!(
            field_verdict(&rows.iter().collect::<Vec<_>>(), &o),
            Verdict::Holds
        );
    }

    #[test]
    fn verdict_rules_on_given_intervals() {
        let o = RegionOptions::default();
        let row = |w: f64, e: f64, lo: f64, hi: f64| RegionRow {
            field: 0,
            width: w,
            samples: 100,
            xi: 1.0,
            block_side: 2.0,
            blocks: 8,
            pearson: Interval::NAN,
            spearman: Interval::NAN,
            partial: Interval {
                estimate: e,
                lo,
                hi,
            },
        };
        let v = |rows: Vec<RegionRow>| field_verdict(&rows.iter().collect::<Vec<_>>(), &o);
        // Strong at w = 1 only does not count.
        assert_eq!(
            v(vec![row(1.0, -0.6, -0.7, -0.5), row(2.0, -0.1, -0.2, 0.0)]),
            Verdict::DoesNotHold
        );
        assert_eq!(v(vec![row(2.0, -0.35, -0.5, -0.2)]), Verdict::Holds);
        // Strong but the interval reaches 0: open.
        assert_eq!(v(vec![row(3.0, -0.35, -0.7, 0.05)]), Verdict::Inconclusive);
        assert_eq!(v(vec![row(3.0, 0.35, 0.2, 0.5)]), Verdict::DoesNotHold);
        assert_eq!(v(vec![row(5.0, -0.1, -0.45, 0.2)]), Verdict::Inconclusive);
        assert_eq!(v(vec![]), Verdict::Inconclusive);
    }
}
