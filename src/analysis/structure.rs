//! Conventional descriptors: the pair distribution function g(r) of the flowing grains and the
//! coordination-number distribution; and the cell list used to find pairs.
//!
//! g(r) is periodic-aware on the periodic axes and normalised for a slab bounded in z: the
//! ideal-gas count around grain i is ρ ∫ 2π r L_i(r) dr, where L_i(r) is the length of
//! [z_i − r, z_i + r] ∩ [z_min, z_max] (Archimedes: the part of a sphere between two planes has
//! area 2π r × their distance), ρ = N / (A (z_max − z_min)) and [z_min, z_max] the extent of
//! the grain centres. So a uniform gas gives g = 1 at every r, walls or not.

use crate::dem::Domain;
use glam::DVec3;

/// A uniform cell list over points, periodic where the domain is.
pub struct CellList {
    n: [usize; 3],
    lo: DVec3,
    size: DVec3,
    periodic: [bool; 3],
    cells: Vec<Vec<u32>>,
}

impl CellList {
    /// Cells of at least `reach` on each axis.
    pub fn new(domain: &Domain, pos: &[DVec3], reach: f64) -> CellList {
        let mut lo = domain.lo;
        let mut hi = domain.hi;
        for k in 0..3 {
            if !domain.periodic[k] {
                for p in pos {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        let ext = hi - lo;
        let mut n = [1usize; 3];
        let mut size = DVec3::ZERO;
        for k in 0..3 {
            let cells = if reach > 0.0 && ext[k] > 0.0 {
                (ext[k] / reach).floor().clamp(1.0, 256.0) as usize
            } else {
                1
            };
            n[k] = cells;
            size[k] = if ext[k] > 0.0 {
                ext[k] / cells as f64
            } else {
                1.0
            };
        }
        let mut cl = CellList {
            n,
            lo,
            size,
            periodic: domain.periodic,
            cells: vec![Vec::new(); n[0] * n[1] * n[2]],
        };
        for (i, p) in pos.iter().enumerate() {
            let c = cl.cell_of(domain.wrap(*p));
            cl.cells[c].push(i as u32);
        }
        cl
    }

    fn coord(&self, p: DVec3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let x = ((p[k] - self.lo[k]) / self.size[k]).floor();
            c[k] = (x.max(0.0) as usize).min(self.n[k] - 1);
        }
        c
    }

    fn cell_of(&self, p: DVec3) -> usize {
        let c = self.coord(p);
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }

    /// Distinct cells adjacent to (and including) cell `c`.
    fn around(&self, c: [usize; 3]) -> Vec<usize> {
        let mut out = Vec::with_capacity(27);
        for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let d = [dx, dy, dz];
                    let mut q = [0usize; 3];
                    let mut ok = true;
                    for k in 0..3 {
                        let m = self.n[k] as i64;
                        let v = c[k] as i64 + d[k];
                        if self.periodic[k] {
                            q[k] = v.rem_euclid(m) as usize;
                        } else if v < 0 || v >= m {
                            ok = false;
                        } else {
                            q[k] = v as usize;
                        }
                    }
                    if ok {
                        out.push((q[2] * self.n[1] + q[1]) * self.n[0] + q[0]);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Calls `f(i, j, delta)` once for every unordered pair i < j closer than the reach the
    /// list was built with (delta = minimum-image x_j − x_i).
    pub fn for_each_pair(
        &self,
        domain: &Domain,
        pos: &[DVec3],
        reach: f64,
        mut f: impl FnMut(usize, usize, DVec3),
    ) {
        let r2 = reach * reach;
        for z in 0..self.n[2] {
            for y in 0..self.n[1] {
                for x in 0..self.n[0] {
                    let c = (z * self.n[1] + y) * self.n[0] + x;
                    if self.cells[c].is_empty() {
                        continue;
                    }
                    let near = self.around([x, y, z]);
                    for &i in &self.cells[c] {
                        for &nc in &near {
                            for &j in &self.cells[nc] {
                                if j <= i {
                                    continue;
                                }
                                let d = domain.delta(pos[i as usize], pos[j as usize]);
                                if d.length_squared() < r2 {
                                    f(i as usize, j as usize, d);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairDistribution {
    /// Bin centres, mean grain diameters.
    pub r: Vec<f64>,
    pub g: Vec<f64>,
}

/// g(r) of points `pos` (r in units of `unit`), bins of `dr` units up to `r_max` units (capped
/// below half the shortest periodic length).
pub fn pair_distribution(
    domain: &Domain,
    pos: &[DVec3],
    unit: f64,
    r_max: f64,
    dr: f64,
) -> PairDistribution {
    let n = pos.len();
    if n < 2 || unit.is_nan() || unit <= 0.0 || dr.is_nan() || dr <= 0.0 {
        return PairDistribution::default();
    }
    let mut rmax = r_max * unit;
    let l = domain.length();
    for k in 0..3 {
        if domain.periodic[k] {
            rmax = rmax.min(0.5 * l[k] * (1.0 - 1e-9));
        }
    }
    let nb = ((rmax / (dr * unit)).floor() as usize).max(1);
    let w = rmax / nb as f64;
    let mut counts = vec![0.0f64; nb];
    let cl = CellList::new(domain, pos, rmax);
    cl.for_each_pair(domain, pos, rmax, |_, _, d| {
        let b = (d.length() / w) as usize;
        if b < nb {
            counts[b] += 2.0;
        }
    });
    // Bounded axes: only z is expected bounded; treat every bounded axis the same way would
    // need the general slab formula, so use z when bounded and the full shell otherwise.
    let zmin = pos.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let zmax = pos.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
    let bounded_z = !domain.periodic[2];
    let height = if bounded_z { zmax - zmin } else { l.z };
    let volume = l.x * l.y * height;
    let rho = n as f64 / volume;
    let mut out = PairDistribution::default();
    for (b, c) in counts.iter().enumerate() {
        let r = (b as f64 + 0.5) * w;
        let ideal: f64 = if bounded_z && height > 0.0 {
            pos.iter()
                .map(|p| {
                    let len = (p.z + r).min(zmax) - (p.z - r).max(zmin);
                    2.0 * std::f64::consts::PI * r * len.max(0.0) * w
                })
                .sum::<f64>()
                * rho
        } else {
            n as f64 * rho * 4.0 * std::f64::consts::PI * r * r * w
        };
        out.r.push(r / unit);
        out.g.push(if ideal > 0.0 { c / ideal } else { 0.0 });
    }
    out
}

/// Share of grains with Z = 0, 1, 2, … contacts.
pub fn coordination_distribution(z: &[u32]) -> Vec<f64> {
    let max = z.iter().copied().max().unwrap_or(0) as usize;
    let mut h = vec![0.0; max + 1];
    for &k in z {
        h[k as usize] += 1.0;
    }
    let n = z.len().max(1) as f64;
    h.iter().map(|c| c / n).collect()
}
