//! Correlations of spatially correlated samples, with honest intervals: Pearson and Spearman
//! coefficients, the partial correlation with a nuisance variable held fixed, the correlation
//! length of a field, and a spatial block bootstrap.
//!
//! Neighbouring grains are not independent, so an interval from N alone is far too narrow.
//! The block bootstrap cuts space into blocks larger than the correlation length, draws whole
//! blocks with replacement, and takes the 2.5 and 97.5 percentiles of the coefficient over the
//! draws. A block holds every sample (from every snapshot) whose position falls in it, so
//! correlation between snapshots is resampled with the block too. Per block only the sums of
//! x, y, x², y², xy are kept, so a draw costs one pass over the blocks.
//!
//! Spearman: values are ranked once over all samples and the bootstrap draws the Pearson
//! coefficient of those ranks (ranks are not recomputed per draw).
//!
//! Partial correlation with a control c: each variable minus its mean in bins of c (so c is
//! held fixed within a bin whatever the shape of the dependence), then correlated.

use super::coarse::Geometry;
use super::stats::{mean, ranks};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A coefficient with its bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub estimate: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub const NAN: Interval = Interval {
        estimate: f64::NAN,
        lo: f64::NAN,
        hi: f64::NAN,
    };

    pub fn excludes_zero(&self) -> bool {
        self.lo > 0.0 || self.hi < 0.0
    }

    pub fn covers(&self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }
}

/// Sums of one block.
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    n: f64,
    x: f64,
    y: f64,
    xx: f64,
    yy: f64,
    xy: f64,
}

impl Sums {
    fn add(&mut self, o: &Sums) {
        self.n += o.n;
        self.x += o.x;
        self.y += o.y;
        self.xx += o.xx;
        self.yy += o.yy;
        self.xy += o.xy;
    }

    fn r(&self) -> f64 {
        if self.n < 3.0 {
            return f64::NAN;
        }
        let sxx = self.xx - self.x * self.x / self.n;
        let syy = self.yy - self.y * self.y / self.n;
        let sxy = self.xy - self.x * self.y / self.n;
        if sxx <= 0.0 || syy <= 0.0 {
            return f64::NAN;
        }
        (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0)
    }
}

/// Block bootstrap settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BootstrapOptions {
    pub replicates: usize,
    /// Two-sided coverage of the interval.
    pub level: f64,
    pub seed: u64,
}

impl Default for BootstrapOptions {
    fn default() -> Self {
        BootstrapOptions {
            replicates: 2000,
            level: 0.95,
            seed: 0x5eed_b007,
        }
    }
}

/// Pearson coefficient of (x, y) with a percentile interval from resampling whole blocks
/// (`block[k]` in 0..n_blocks is sample k's). Pairs with a non-finite member are left out; so
/// are empty blocks. The coefficient is centred on data whose means differ from zero by far,
/// so the sums are taken about the pooled means.
pub fn block_bootstrap(
    x: &[f64],
    y: &[f64],
    block: &[usize],
    n_blocks: usize,
    opts: &BootstrapOptions,
) -> Interval {
    assert!(x.len() == y.len() && x.len() == block.len());
    let keep: Vec<usize> = (0..x.len())
        .filter(|&k| x[k].is_finite() && y[k].is_finite() && block[k] < n_blocks)
        .collect();
    if keep.len() < 3 {
        return Interval::NAN;
    }
    let mx = keep.iter().map(|&k| x[k]).sum::<f64>() / keep.len() as f64;
    let my = keep.iter().map(|&k| y[k]).sum::<f64>() / keep.len() as f64;
    let mut sums = vec![Sums::default(); n_blocks];
    for &k in &keep {
        let (a, b) = (x[k] - mx, y[k] - my);
        let s = &mut sums[block[k]];
        s.n += 1.0;
        s.x += a;
        s.y += b;
        s.xx += a * a;
        s.yy += b * b;
        s.xy += a * b;
    }
    let full: Vec<Sums> = sums.into_iter().filter(|s| s.n > 0.0).collect();
    let mut total = Sums::default();
    for s in &full {
        total.add(s);
    }
    let estimate = total.r();
    if full.len() < 2 || opts.replicates == 0 {
        return Interval {
            estimate,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut draws: Vec<f64> = (0..opts.replicates)
        .map(|_| {
            let mut t = Sums::default();
            for _ in 0..full.len() {
                t.add(&full[rng.gen_range(0..full.len())]);
            }
            t.r()
        })
        .filter(|r| r.is_finite())
        .collect();
    if draws.is_empty() {
        return Interval {
            estimate,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    draws.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let i = (p * (draws.len() - 1) as f64).round() as usize;
        draws[i.min(draws.len() - 1)]
    };
    let tail = 0.5 * (1.0 - opts.level);
    Interval {
        estimate,
        lo: q(tail),
        hi: q(1.0 - tail),
    }
}

/// Ranks of the finite values (tie-averaged), NaN elsewhere.
pub fn finite_ranks(x: &[f64]) -> Vec<f64> {
    let idx: Vec<usize> = (0..x.len()).filter(|&k| x[k].is_finite()).collect();
    let r = ranks(&idx.iter().map(|&k| x[k]).collect::<Vec<_>>());
    let mut out = vec![f64::NAN; x.len()];
    for (k, v) in idx.into_iter().zip(r) {
        out[k] = v;
    }
    out
}

/// `x` minus its trend in `control`: the means of x in bins of `control` of width `bin`,
/// placed at the bins' mean control value and joined by straight lines (flat beyond the end
/// bins), so that a dependence on `control` is removed also within a bin. Non-finite stays
/// non-finite; a sample whose control is not finite becomes NaN.
pub fn residual_by_bins(x: &[f64], control: &[f64], bin: f64) -> Vec<f64> {
    assert_eq!(x.len(), control.len());
    let key =
        |c: f64| -> Option<i64> { (c.is_finite() && bin > 0.0).then(|| (c / bin).floor() as i64) };
    let mut acc: std::collections::BTreeMap<i64, (f64, f64, usize)> = Default::default();
    for (v, c) in x.iter().zip(control) {
        if let (true, Some(b)) = (v.is_finite(), key(*c)) {
            let e = acc.entry(b).or_insert((0.0, 0.0, 0));
            e.0 += c;
            e.1 += v;
            e.2 += 1;
        }
    }
    let knots: Vec<(f64, f64)> = acc
        .values()
        .map(|(c, v, n)| (c / *n as f64, v / *n as f64))
        .collect();
    let trend = |c: f64| -> f64 {
        let k = knots.partition_point(|(a, _)| *a < c);
        if k == 0 {
            knots[0].1
        } else if k == knots.len() {
            knots[k - 1].1
        } else {
            let ((c0, v0), (c1, v1)) = (knots[k - 1], knots[k]);
            if c1 > c0 {
                v0 + (v1 - v0) * (c - c0) / (c1 - c0)
            } else {
                v0
            }
        }
    };
    x.iter()
        .zip(control)
        .map(|(v, c)| {
            if v.is_finite() && key(*c).is_some() && !knots.is_empty() {
                v - trend(*c)
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Linear partial correlation of x and y with z held fixed, from the three coefficients.
pub fn partial_from(rxy: f64, rxz: f64, ryz: f64) -> f64 {
    let d = ((1.0 - rxz * rxz) * (1.0 - ryz * ryz)).sqrt();
    if d > 0.0 {
        (rxy - rxz * ryz) / d
    } else {
        f64::NAN
    }
}

/// Blocks that tile the sample space: periodic axes into equal parts, the bounded z axis
/// between `z_lo` and `z_hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockGrid {
    pub n: [usize; 3],
    /// Block sides, m.
    pub side: DVec3,
    pub lo: DVec3,
}

impl BlockGrid {
    /// The grid with the fewest blocks whose sides are all at least `min_side` (m), capped at
    /// `max_side_blocks` blocks per axis and floored at 2 per axis (so that there is
    /// something to resample); `side` then says how large they came out.
    pub fn new(geom: &Geometry, z_lo: f64, z_hi: f64, min_side: f64) -> BlockGrid {
        let len = DVec3::new(geom.len.x, geom.len.y, z_hi - z_lo);
        let mut n = [2usize; 3];
        let mut side = DVec3::ZERO;
        for k in 0..3 {
            let c = if min_side > 0.0 && len[k] > 0.0 {
                (len[k] / min_side).floor() as usize
            } else {
                2
            };
            n[k] = c.clamp(2, 64);
            side[k] = len[k] / n[k] as f64;
        }
        BlockGrid {
            n,
            side,
            lo: DVec3::new(geom.lo.x, geom.lo.y, z_lo),
        }
    }

    pub fn count(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Smallest side, m.
    pub fn min_side(&self) -> f64 {
        self.side.min_element()
    }

    /// Block of a (wrapped) position.
    pub fn block_of(&self, geom: &Geometry, p: DVec3) -> usize {
        let p = geom.wrap(p);
        let mut c = [0usize; 3];
        for k in 0..3 {
            let f = ((p[k] - self.lo[k]) / self.side[k]).floor();
            c[k] = (f.max(0.0) as usize).min(self.n[k] - 1);
        }
        (c[0] * self.n[1] + c[1]) * self.n[2] + c[2]
    }
}

/// Correlation length of a field sampled at points: the distance at which its normalised
/// spatial autocorrelation C(r) (pairs binned by minimum-image distance, bins of `dr`) first
/// falls below 1/e, linearly interpolated. References: every `stride`-th point against all
/// points within `r_max` (keep r_max below half the periodic lengths). Returns `r_max` when
/// C(r) stays above 1/e, NaN for a constant field.
pub fn correlation_length(
    pos: &[DVec3],
    v: &[f64],
    geom: &Geometry,
    dr: f64,
    r_max: f64,
    stride: usize,
) -> f64 {
    let idx: Vec<usize> = (0..v.len()).filter(|&k| v[k].is_finite()).collect();
    let vals: Vec<f64> = idx.iter().map(|&k| v[k]).collect();
    let m = mean(&vals);
    let var = vals.iter().map(|x| (x - m).powi(2)).sum::<f64>() / vals.len().max(1) as f64;
    if var.is_nan() || var <= 0.0 || dr.is_nan() || dr <= 0.0 || r_max.is_nan() || r_max <= dr {
        return f64::NAN;
    }
    let nb = (r_max / dr).ceil() as usize;
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for &a in idx.iter().step_by(stride.max(1)) {
        for &b in &idx {
            if a == b {
                continue;
            }
            let r = geom.delta(pos[a], pos[b]).length();
            if r < r_max {
                let k = ((r / dr) as usize).min(nb - 1);
                sum[k] += (v[a] - m) * (v[b] - m);
                cnt[k] += 1;
            }
        }
    }
    let level = (-1.0f64).exp();
    let (mut r_prev, mut c_prev) = (0.0, 1.0);
    for k in 0..nb {
        if cnt[k] == 0 {
            continue;
        }
        let c = sum[k] / (cnt[k] as f64 * var);
        let r = (k as f64 + 0.5) * dr;
        if c < level {
            return r_prev + (r - r_prev) * (c_prev - level) / (c_prev - c);
        }
        (r_prev, c_prev) = (r, c);
    }
    r_max
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::stats::pearson;

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        // Box–Muller.
        let u: f64 = rng.gen_range(f64::EPSILON..1.0);
        let v: f64 = rng.gen_range(0.0..1.0);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    #[test]
    fn independent_samples_give_an_interval_that_covers_zero_and_narrows_with_blocks() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 4000;
        let x: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let y: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let block: Vec<usize> = (0..n).map(|k| k % 100).collect();
        let iv = block_bootstrap(&x, &y, &block, 100, &BootstrapOptions::default());
        assert!(iv.covers(0.0), "{iv:?}");
        assert!(!iv.excludes_zero());
        assert!((iv.estimate - pearson(&x, &y)).abs() < 1e-12);
        // Half-width of about 2/√n for independent samples.
        assert!(iv.hi - iv.lo < 4.0 * 2.0 / (n as f64).sqrt());
    }

    #[test]
    fn correlated_blocks_widen_the_interval_far_beyond_the_naive_one() {
        // Each block shares one value of x and y (perfectly correlated within the block, no
        // correlation between blocks): the naive 2/√N says significant, blocks say not.
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let (nb, per) = (12, 300);
        let bx: Vec<f64> = (0..nb).map(|_| normal(&mut rng)).collect();
        let by: Vec<f64> = (0..nb).map(|_| normal(&mut rng)).collect();
        let mut x = vec![];
        let mut y = vec![];
        let mut block = vec![];
        for b in 0..nb {
            for _ in 0..per {
                x.push(bx[b] + 0.01 * normal(&mut rng));
                y.push(by[b] + 0.01 * normal(&mut rng));
                block.push(b);
            }
        }
        let iv = block_bootstrap(&x, &y, &block, nb, &BootstrapOptions::default());
        let naive = 2.0 / (x.len() as f64).sqrt();
        assert!(iv.hi - iv.lo > 10.0 * naive, "{iv:?}");
        assert!(iv.covers(0.0) || iv.estimate.abs() > 0.5);
    }

    #[test]
    fn a_strong_correlation_gives_an_interval_that_excludes_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 3000;
        let x: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let y: Vec<f64> = x.iter().map(|v| -v + 0.8 * normal(&mut rng)).collect();
        let block: Vec<usize> = (0..n).map(|k| k / 30).collect();
        let iv = block_bootstrap(&x, &y, &block, 100, &BootstrapOptions::default());
        assert!(iv.excludes_zero() && iv.hi < -0.6, "{iv:?}");
        assert!(iv.lo <= iv.estimate && iv.estimate <= iv.hi);
    }

    #[test]
    fn binned_residuals_remove_a_shared_nonlinear_dependence() {
        // x and y both follow z² (strongly correlated through z), independent otherwise.
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let n = 5000;
        let z: Vec<f64> = (0..n).map(|_| rng.gen_range(0.0..10.0)).collect();
        let x: Vec<f64> = z.iter().map(|z| z * z / 10.0 + normal(&mut rng)).collect();
        let y: Vec<f64> = z.iter().map(|z| -z * z / 10.0 + normal(&mut rng)).collect();
        assert!(pearson(&x, &y) < -0.8);
        let (rx, ry) = (residual_by_bins(&x, &z, 0.5), residual_by_bins(&y, &z, 0.5));
        assert!(pearson(&rx, &ry).abs() < 0.06);
        // The linear formula agrees with residuals when the dependence is linear.
        let lx: Vec<f64> = z.iter().map(|z| z + normal(&mut rng)).collect();
        let ly: Vec<f64> = z.iter().map(|z| z + normal(&mut rng)).collect();
        let p = partial_from(pearson(&lx, &ly), pearson(&lx, &z), pearson(&ly, &z));
        assert!(p.abs() < 0.06, "{p}");
    }

    #[test]
    fn ranks_skip_non_finite_values() {
        let r = finite_ranks(&[3.0, f64::NAN, 1.0, 2.0]);
        assert_eq!(r[0], 3.0);
        assert!(r[1].is_nan());
        assert_eq!((r[2], r[3]), (1.0, 2.0));
    }

    #[test]
    fn correlation_length_of_a_smoothed_field_grows_with_the_width() {
        use crate::analysis::coarse::coarse_grain;
        let len = DVec3::new(16.0, 16.0, 16.0);
        let g = Geometry {
            lo: DVec3::ZERO,
            len,
            periodic: [true, true, false],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let pts: Vec<DVec3> = (0..4000)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..16.0),
                    rng.gen_range(0.0..16.0),
                    rng.gen_range(0.0..16.0),
                )
            })
            .collect();
        let noise: Vec<f64> = (0..pts.len()).map(|_| normal(&mut rng)).collect();
        let white = correlation_length(&pts, &noise, &g, 0.25, 7.0, 20);
        assert!(white < 0.5, "{white}");
        let mut prev = white;
        for sigma in [1.0, 2.0] {
            let cg = coarse_grain(&pts, &[&noise], &g, sigma);
            let xi = correlation_length(&pts, &cg[0], &g, 0.25, 7.0, 20);
            // White noise smoothed by a Gaussian of width σ: C(r) = exp(−r²/4σ²), 1/e at 2σ.
            assert!((xi - 2.0 * sigma).abs() < 0.6 * sigma, "σ {sigma}: ξ {xi}");
            assert!(xi > prev);
            prev = xi;
        }
        let grid = BlockGrid::new(&g, 0.0, 16.0, 5.0);
        assert_eq!(grid.n, [3, 3, 3]);
        assert!(grid.min_side() >= 5.0);
        assert_eq!(
            grid.block_of(&g, DVec3::new(15.9, 0.1, 8.0)),
            (2 * 3) * 3 + 1
        );
        assert_eq!(
            grid.block_of(&g, DVec3::new(-0.1, 16.1, 8.0)),
            (2 * 3) * 3 + 1
        );
    }
}
