//! Gaussian coarse-graining of per-grain fields: the value of a field at a point is the
//! kernel-weighted mean of the grains' values, with the kernel
//! K(r) = exp(−r² / 2σ²), σ = the coarse-graining width (the convention of Weinhart et al.,
//! where "width" is the Gaussian's standard deviation), cut at 3σ.
//!
//! Periodic axes sum over every periodic image within the cutoff (so widths of the order of
//! the box are treated right, not by minimum image); bounded axes (z between the plates)
//! have no images, and the normalisation Σ K v / Σ K makes the average near a plate one over
//! the grains that exist. Non-finite values are skipped (they count in neither sum), field by
//! field. Neighbours are found with a cell list, so the cost is N × (grains within 3σ).
//! Targets are independent of each other and summed in a fixed order: the result does not
//! depend on the thread count.

use glam::DVec3;
use rayon::prelude::*;

/// Kernel cutoff in widths.
pub const CUTOFF: f64 = 3.0;

/// The box the grains live in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    pub lo: DVec3,
    /// Lengths of the periodic axes (ignored on bounded axes).
    pub len: DVec3,
    pub periodic: [bool; 3],
}

impl Geometry {
    pub fn of_domain(d: &crate::dem::Domain) -> Geometry {
        Geometry {
            lo: d.lo,
            len: d.length(),
            periodic: d.periodic,
        }
    }

    /// `p` with its periodic coordinates put into [lo, lo + len).
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        for k in 0..3 {
            if self.periodic[k] && self.len[k] > 0.0 {
                p[k] = self.lo[k] + (p[k] - self.lo[k]).rem_euclid(self.len[k]);
                if p[k] >= self.lo[k] + self.len[k] {
                    p[k] = self.lo[k];
                }
            }
        }
        p
    }

    /// Minimum-image difference b − a.
    pub fn delta(&self, a: DVec3, b: DVec3) -> DVec3 {
        let mut d = b - a;
        for k in 0..3 {
            if self.periodic[k] && self.len[k] > 0.0 {
                d[k] -= self.len[k] * (d[k] / self.len[k]).round();
            }
        }
        d
    }
}

/// Cell list of source points: cells at least `cell` wide (periodic axes tile their length).
struct CellList {
    origin: DVec3,
    side: DVec3,
    n: [usize; 3],
    /// Source indices sorted by cell; `start[c]..start[c + 1]` are cell c's.
    order: Vec<usize>,
    start: Vec<usize>,
    pos: Vec<DVec3>,
}

impl CellList {
    fn new(pos: &[DVec3], geom: &Geometry, cell: f64) -> CellList {
        let wrapped: Vec<DVec3> = pos.iter().map(|p| geom.wrap(*p)).collect();
        let mut origin = geom.lo;
        let mut extent = geom.len;
        for k in 0..3 {
            if !geom.periodic[k] {
                let lo = wrapped.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
                let hi = wrapped
                    .iter()
                    .map(|p| p[k])
                    .fold(f64::NEG_INFINITY, f64::max);
                origin[k] = if lo.is_finite() { lo } else { 0.0 };
                extent[k] = if hi > lo { hi - lo } else { 0.0 };
            }
        }
        let mut n = [1usize; 3];
        let mut side = DVec3::ONE;
        for k in 0..3 {
            // At most 256 cells per axis: a tiny width must not ask for a huge grid.
            let c = if cell > 0.0 && extent[k] > 0.0 {
                ((extent[k] / cell).floor() as usize).clamp(1, 256)
            } else {
                1
            };
            n[k] = c;
            side[k] = if extent[k] > 0.0 {
                extent[k] / c as f64
            } else {
                cell.max(f64::MIN_POSITIVE)
            };
        }
        let ncell = n[0] * n[1] * n[2];
        let cell_of = |p: DVec3| -> usize {
            let mut c = [0usize; 3];
            for k in 0..3 {
                let f = ((p[k] - origin[k]) / side[k]).floor();
                c[k] = (f.max(0.0) as usize).min(n[k] - 1);
            }
            (c[0] * n[1] + c[1]) * n[2] + c[2]
        };
        let cells: Vec<usize> = wrapped.iter().map(|p| cell_of(*p)).collect();
        let mut start = vec![0usize; ncell + 1];
        for &c in &cells {
            start[c + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order = vec![0usize; pos.len()];
        for (i, &c) in cells.iter().enumerate() {
            order[fill[c]] = i;
            fill[c] += 1;
        }
        CellList {
            origin,
            side,
            n,
            order,
            start,
            pos: wrapped,
        }
    }

    /// Calls `f(j, r²)` for every source j (every periodic image of it) within `cutoff` of `p`,
    /// in a fixed order.
    fn for_each_within(
        &self,
        p: DVec3,
        geom: &Geometry,
        cutoff: f64,
        mut f: impl FnMut(usize, f64),
    ) {
        let c2 = cutoff * cutoff;
        let mut lo = [0i64; 3];
        let mut hi = [0i64; 3];
        for k in 0..3 {
            let reach = (cutoff / self.side[k]).ceil() as i64;
            let own = ((p[k] - self.origin[k]) / self.side[k]).floor() as i64;
            let own = if geom.periodic[k] {
                own.clamp(0, self.n[k] as i64 - 1)
            } else {
                own
            };
            lo[k] = own - reach;
            hi[k] = own + reach;
            if !geom.periodic[k] {
                lo[k] = lo[k].max(0);
                hi[k] = hi[k].min(self.n[k] as i64 - 1);
            }
        }
        for cx in lo[0]..=hi[0] {
            let (ix, sx) = wrap_cell(cx, self.n[0]);
            let shift_x = sx as f64 * geom.len.x;
            for cy in lo[1]..=hi[1] {
                let (iy, sy) = wrap_cell(cy, self.n[1]);
                let shift_y = sy as f64 * geom.len.y;
                for cz in lo[2]..=hi[2] {
                    let (iz, sz) = wrap_cell(cz, self.n[2]);
                    let shift_z = if geom.periodic[2] {
                        sz as f64 * geom.len.z
                    } else {
                        0.0
                    };
                    let c = (ix * self.n[1] + iy) * self.n[2] + iz;
                    let shift = DVec3::new(
                        if geom.periodic[0] { shift_x } else { 0.0 },
                        if geom.periodic[1] { shift_y } else { 0.0 },
                        shift_z,
                    );
                    for &j in &self.order[self.start[c]..self.start[c + 1]] {
                        let d = self.pos[j] + shift - p;
                        let r2 = d.length_squared();
                        if r2 <= c2 {
                            f(j, r2);
                        }
                    }
                }
            }
        }
    }
}

/// How many periodic images of the box a coarse-graining of width `sigma` sums over, all
/// periodic axes together: the product of 2⌈3σ / L⌉ + 1 over them. Its cost grows with this.
pub fn images(geom: &Geometry, sigma: f64) -> f64 {
    (0..3)
        .filter(|&k| geom.periodic[k])
        .map(|k| 2.0 * (CUTOFF * sigma / geom.len[k]).ceil() + 1.0)
        .product()
}

/// Cell index in 0..n and the number of periodic lengths it was shifted by.
fn wrap_cell(c: i64, n: usize) -> (usize, i64) {
    let n = n as i64;
    let s = c.div_euclid(n);
    ((c - s * n) as usize, s)
}

/// Coarse-grained values of each field in `fields` (one value per source point, NaN to skip)
/// at each of `targets`, with Gaussian width `sigma` (m). Returns one vector per field, one
/// value per target (NaN where no source with a finite value lies within 3σ).
pub fn coarse_grain_at(
    targets: &[DVec3],
    sources: &[DVec3],
    fields: &[&[f64]],
    geom: &Geometry,
    sigma: f64,
) -> Vec<Vec<f64>> {
    let nf = fields.len();
    for f in fields {
        assert_eq!(f.len(), sources.len(), "one value per source point");
    }
    if nf == 0 {
        return vec![];
    }
    if sigma.is_nan() || sigma <= 0.0 || sources.is_empty() {
        return vec![vec![f64::NAN; targets.len()]; nf];
    }
    let cutoff = CUTOFF * sigma;
    let cells = CellList::new(sources, geom, cutoff);
    let inv = 1.0 / (2.0 * sigma * sigma);
    let per_target: Vec<Vec<f64>> = targets
        .par_iter()
        .map(|t| {
            let p = geom.wrap(*t);
            let mut num = vec![0.0; nf];
            let mut den = vec![0.0; nf];
            cells.for_each_within(p, geom, cutoff, |j, r2| {
                let w = (-r2 * inv).exp();
                for k in 0..nf {
                    let v = fields[k][j];
                    if v.is_finite() {
                        num[k] += w * v;
                        den[k] += w;
                    }
                }
            });
            num.iter()
                .zip(&den)
                .map(|(n, d)| if *d > 0.0 { n / d } else { f64::NAN })
                .collect()
        })
        .collect();
    (0..nf)
        .map(|k| per_target.iter().map(|v| v[k]).collect())
        .collect()
}

/// Coarse-grained fields at the source points themselves.
pub fn coarse_grain(
    points: &[DVec3],
    fields: &[&[f64]],
    geom: &Geometry,
    sigma: f64,
) -> Vec<Vec<f64>> {
    coarse_grain_at(points, points, fields, geom, sigma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cloud(n: usize, len: DVec3, seed: u64) -> Vec<DVec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..1.0) * len.x,
                    rng.gen_range(0.0..1.0) * len.y,
                    rng.gen_range(0.0..1.0) * len.z,
                )
            })
            .collect()
    }

    fn slab(len: DVec3) -> Geometry {
        Geometry {
            lo: DVec3::ZERO,
            len,
            periodic: [true, true, false],
        }
    }

    /// Direct sum over all sources and all periodic images within the cutoff.
    fn brute(t: DVec3, src: &[DVec3], v: &[f64], g: &Geometry, sigma: f64) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        let c = CUTOFF * sigma;
        let m = |k: usize| {
            if g.periodic[k] {
                (c / g.len[k]).ceil() as i64 + 1
            } else {
                0
            }
        };
        for (p, x) in src.iter().zip(v) {
            for ix in -m(0)..=m(0) {
                for iy in -m(1)..=m(1) {
                    for iz in -m(2)..=m(2) {
                        let s = DVec3::new(ix as f64, iy as f64, iz as f64) * g.len;
                        let r2 = (*p + s - t).length_squared();
                        if r2 <= c * c {
                            let w = (-r2 / (2.0 * sigma * sigma)).exp();
                            num += w * x;
                            den += w;
                        }
                    }
                }
            }
        }
        num / den
    }

    #[test]
    fn matches_the_direct_sum_over_images_at_small_and_box_sized_widths() {
        let len = DVec3::new(10.0, 8.0, 12.0);
        let g = slab(len);
        let pts = cloud(400, len, 1);
        let v: Vec<f64> = pts.iter().map(|p| p.x.sin() + 0.1 * p.z).collect();
        for sigma in [0.7, 2.0, 5.0] {
            let cg = coarse_grain(&pts, &[&v], &g, sigma);
            for k in (0..pts.len()).step_by(37) {
                let b = brute(pts[k], &pts, &v, &g, sigma);
                assert!(
                    (cg[0][k] - b).abs() < 1e-10,
                    "σ {sigma}, point {k}: {} vs {b}",
                    cg[0][k]
                );
            }
        }
    }

    #[test]
    fn a_constant_stays_constant_and_non_finite_values_are_skipped() {
        let len = DVec3::new(6.0, 6.0, 6.0);
        let g = slab(len);
        let pts = cloud(300, len, 2);
        let mut v = vec![2.5; pts.len()];
        for k in (0..v.len()).step_by(3) {
            v[k] = f64::NAN;
        }
        let lin: Vec<f64> = pts.iter().map(|p| p.z).collect();
        let cg = coarse_grain(&pts, &[&v, &lin], &g, 1.0);
        assert!(cg[0].iter().all(|x| (x - 2.5).abs() < 1e-12));
        // A linear profile along the bounded axis is smoothed but keeps its trend.
        let (lo, hi): (Vec<usize>, Vec<usize>) =
            (0..pts.len()).partition(|&k| pts[k].z < 0.5 * len.z);
        let m = |idx: &[usize]| idx.iter().map(|&k| cg[1][k]).sum::<f64>() / idx.len() as f64;
        assert!(m(&hi) - m(&lo) > 2.0);
    }

    #[test]
    fn the_result_follows_the_source_not_the_wrap() {
        // Shifting every point by a whole box length on a periodic axis changes nothing.
        let len = DVec3::new(7.0, 7.0, 5.0);
        let g = slab(len);
        let pts = cloud(200, len, 3);
        let v: Vec<f64> = pts.iter().map(|p| p.y.cos()).collect();
        let shifted: Vec<DVec3> = pts
            .iter()
            .map(|p| *p + DVec3::new(7.0, -14.0, 0.0))
            .collect();
        let a = coarse_grain(&pts, &[&v], &g, 1.5);
        let b = coarse_grain(&shifted, &[&v], &g, 1.5);
        for (x, y) in a[0].iter().zip(&b[0]) {
            assert!((x - y).abs() < 1e-9);
        }
    }
}
