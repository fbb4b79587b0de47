//! Cell-list Verlet neighbour list with skin: a half list (i < j) stored row by row (CSR).

use super::domain::Domain;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One neighbour pair; contact constants live beside it (see `World::pair_params`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pair {
    pub i: u32,
    pub j: u32,
    /// Periodic image of j relative to i, frozen at build time: index into
    /// [`NeighborList::shifts`] (13 = no shift). Positions are not wrapped between builds, so
    /// the image stays right and the force loop needs no minimum-image branches.
    pub image: u8,
}

/// The image code of a pair with shift (sx, sy, sz) ∈ {−1, 0, 1}³ box lengths.
pub const NO_SHIFT: u8 = 13;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct NeighborList {
    pub skin: f64,
    /// Pairs sorted by (i, j).
    pub pairs: Vec<Pair>,
    /// `pairs[row_start[i]..row_start[i+1]]` have first index i.
    pub row_start: Vec<u32>,
    /// Positions when the list was built (displacement test).
    pub reference: Vec<DVec3>,
    pub builds: u64,
    /// The 27 image shifts (box lengths times {−1, 0, 1} per periodic axis).
    pub shifts: Vec<DVec3>,
    /// The cell grid of the last build, reused while its shape fits (the stencil is costly).
    #[serde(skip)]
    grid: Option<Grid>,
}

/// Uniform grid over the domain with cells at least `cell_min` wide.
#[derive(Clone, Debug, Default)]
struct Grid {
    dims: [usize; 3],
    lo: DVec3,
    inv: DVec3,
    /// Unique neighbour cells of each cell (deduplicated when a periodic axis has < 3 cells).
    stencil: Vec<Vec<u32>>,
    periodic: [bool; 3],
    cell_min: f64,
}

impl Grid {
    fn new(domain: &Domain, lo: DVec3, hi: DVec3, cell_min: f64, max_cells: usize) -> Grid {
        let lens = (hi - lo).max(DVec3::splat(cell_min));
        let dims = super::domain::grid_dims(lens, cell_min, max_cells);
        let inv = DVec3::new(
            dims[0] as f64 / lens.x,
            dims[1] as f64 / lens.y,
            dims[2] as f64 / lens.z,
        );
        let ncell = dims[0] * dims[1] * dims[2];
        let mut stencil = Vec::with_capacity(ncell);
        for cz in 0..dims[2] {
            for cy in 0..dims[1] {
                for cx in 0..dims[0] {
                    let c = [cx as isize, cy as isize, cz as isize];
                    let mut list = Vec::with_capacity(27);
                    for dz in -1..=1isize {
                        for dy in -1..=1isize {
                            for dx in -1..=1isize {
                                let d = [dx, dy, dz];
                                let mut idx = [0usize; 3];
                                let mut ok = true;
                                for k in 0..3 {
                                    let mut v = c[k] + d[k];
                                    let n = dims[k] as isize;
                                    if v < 0 || v >= n {
                                        if domain.periodic[k] {
                                            v = v.rem_euclid(n);
                                        } else {
                                            ok = false;
                                        }
                                    }
                                    idx[k] = v as usize;
                                }
                                if ok {
                                    let id =
                                        (idx[0] + dims[0] * (idx[1] + dims[1] * idx[2])) as u32;
                                    if !list.contains(&id) {
                                        list.push(id);
                                    }
                                }
                            }
                        }
                    }
                    list.sort_unstable();
                    stencil.push(list);
                }
            }
        }
        Grid {
            dims,
            lo,
            inv,
            stencil,
            periodic: domain.periodic,
            cell_min,
        }
    }

    /// Whether the same cell counts still give cells of at least `cell_min` over [lo, hi].
    fn fits(&self, domain: &Domain, lo: DVec3, hi: DVec3, cell_min: f64, max_cells: usize) -> bool {
        let lens = (hi - lo).max(DVec3::splat(cell_min));
        super::domain::grid_dims(lens, cell_min, max_cells) == self.dims
            && domain.periodic == self.periodic
    }

    fn moved_to(mut self, lo: DVec3, hi: DVec3) -> Grid {
        self.lo = lo;
        for k in 0..3 {
            self.inv[k] = self.dims[k] as f64 / (hi[k] - lo[k]).max(self.cell_min);
        }
        self
    }

    #[inline]
    fn cell_of(&self, p: DVec3) -> usize {
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let v = ((p[k] - self.lo[k]) * self.inv[k]).floor();
            idx[k] = (v.max(0.0) as usize).min(self.dims[k] - 1);
        }
        idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2])
    }
}

/// The displacement test of a list whose spheres are carried by one moving plate.
///
/// A grain in plane shear drifts with the flow, so "no sphere moved half the skin" trips every
/// few steps near the driven plate although neighbours move together. The test here subtracts
/// from each sphere's displacement the share `f(z₀)` of the plate's displacement `d` that an
/// affine flow would give it, with f = clamp((z₀ − z_lo)/(z_hi − z_lo), 0, 1) of the build-time
/// height z₀ (z bounded). For any two spheres, |Δx_i − Δx_j| ≤ |u_i| + |u_j| + |d|·|z₀_i − z₀_j|/H
/// with u = Δx − f·d, H = z_hi − z_lo. A pair left out of the list was s₀ ≥ r_i + r_j + skin
/// apart, so it is now at least s₀(1 − |d|/H) − 2·max|u| apart, which grows with s₀ (the test
/// below implies |d| < H): at s₀ = r_i + r_j + skin it cannot touch while
/// 2·max|u| + |d|·(2 r_max + skin)/H < skin, nor at any larger s₀.
/// With d = 0 this is the usual max|Δx| < skin/2.
#[derive(Clone, Debug, Default)]
pub struct Carry {
    /// f of each sphere (empty: no carrying plate, the plain test).
    pub share: Vec<f64>,
    /// A sphere of the carrying plate; its displacement is the plate's.
    pub anchor: usize,
    /// (2 r_max + skin) / H.
    pub reach_over_height: f64,
    /// The build (`NeighborList::builds`) this was fitted to.
    pub build: u64,
}

impl Carry {
    /// Fits the shares to the list's reference positions. `carrier` is the moving plate's
    /// sphere range, `others` the spheres of fixed plates below it.
    pub fn fit(
        list: &NeighborList,
        radius: &[f64],
        carrier: std::ops::Range<usize>,
        others: &[std::ops::Range<usize>],
        n_free: usize,
    ) -> Carry {
        let reference = &list.reference;
        let empty = Carry {
            build: list.builds,
            ..Default::default()
        };
        if carrier.is_empty() || reference.len() != radius.len() || n_free == 0 {
            return empty;
        }
        let z_hi = reference[carrier.clone()]
            .iter()
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min);
        let z_lo = if others.iter().all(|r| r.is_empty()) {
            reference[..n_free]
                .iter()
                .map(|p| p.z)
                .fold(f64::INFINITY, f64::min)
        } else {
            others
                .iter()
                .flat_map(|r| reference[r.clone()].iter().map(|p| p.z))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let height = z_hi - z_lo;
        if height <= 0.0 || !height.is_finite() {
            return empty;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        Carry {
            share: reference
                .iter()
                .map(|p| ((p.z - z_lo) / height).clamp(0.0, 1.0))
                .collect(),
            anchor: carrier.start,
            reach_over_height: (2.0 * r_max + list.skin) / height,
            build: list.builds,
        }
    }

    pub fn is_current(&self, list: &NeighborList, n: usize) -> bool {
        self.build == list.builds && (self.share.is_empty() || self.share.len() == n)
    }

    /// The carried displacement of sphere i when the plate has moved by d.
    #[inline]
    pub fn of(&self, i: usize, d: DVec3) -> DVec3 {
        match self.share.get(i) {
            Some(&f) => f * d,
            None => DVec3::ZERO,
        }
    }

    /// Squared displacement of grain i, at `p`, from its reference `r`, less what the plate
    /// displaced by `d` gives it: the grains' term of the rebuild test (no minimum image, as
    /// grains are not wrapped between rebuilds).
    #[inline(always)]
    pub fn off2(&self, p: DVec3, r: DVec3, i: usize, d: DVec3) -> f64 {
        (p - r - self.of(i, d)).length_squared()
    }

    /// Squared bound on max|u| below which the list stays valid (negative: rebuild now).
    pub fn limit2(&self, skin: f64, d: DVec3) -> f64 {
        let limit = 0.5 * (skin - d.length() * self.reach_over_height);
        if limit <= 0.0 { -1.0 } else { limit * limit }
    }
}

impl NeighborList {
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// True when some sphere moved more than half the skin since the last build.
    pub fn needs_rebuild(&self, domain: &Domain, pos: &[DVec3]) -> bool {
        if self.reference.len() != pos.len() {
            return true;
        }
        let limit2 = (0.5 * self.skin).powi(2);
        pos.par_iter()
            .zip(self.reference.par_iter())
            .any(|(p, r)| domain.delta(*r, *p).length_squared() > limit2)
    }

    /// Rebuilds the list. `interacts(i, j)` filters pairs that can never touch (two glued
    /// spheres). Pair order is fixed by grain index alone, never by thread scheduling.
    pub fn build(
        &mut self,
        domain: &Domain,
        pos: &[DVec3],
        radius: &[f64],
        interacts: impl Fn(usize, usize) -> bool + Sync,
    ) {
        let n = pos.len();
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let cutoff = 2.0 * r_max + self.skin;
        // Bounded axes: fit the grid to where the spheres are now.
        let mut lo = domain.lo;
        let mut hi = domain.hi;
        for k in 0..3 {
            if !domain.periodic[k] && n > 0 {
                lo[k] = pos.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
                hi[k] = pos.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) + 1e-12;
            }
        }
        // At most two cells per sphere: a sparse box gets coarser cells, not a huge grid.
        let max_cells = (2 * n).clamp(64, 1 << 21);
        let grid = match self.grid.take() {
            Some(g) if g.fits(domain, lo, hi, cutoff, max_cells) => g.moved_to(lo, hi),
            _ => Grid::new(domain, lo, hi, cutoff, max_cells),
        };
        let ncell = grid.stencil.len();
        // Counting sort of sphere indices by cell (stable: ascending index inside a cell).
        let cell_of: Vec<u32> = pos.iter().map(|p| grid.cell_of(*p) as u32).collect();
        let mut cell_start = vec![0u32; ncell + 1];
        for &c in &cell_of {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut sorted = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        let skin = self.skin;
        let len = domain.length();
        assert!(n < (1 << 27), "more than 2^27 spheres");
        self.shifts = (0..27)
            .map(|c: i32| {
                DVec3::new(
                    ((c % 3) - 1) as f64 * len.x,
                    ((c / 3 % 3) - 1) as f64 * len.y,
                    ((c / 9) - 1) as f64 * len.z,
                )
            })
            .collect();
        // Chunks of grains, each a flat list of partners plus row lengths: no allocation per grain.
        const ROWS: usize = 512;
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(ROWS))
            .into_par_iter()
            .map(|c| {
                let mut flat = Vec::new();
                let mut lens = Vec::with_capacity(ROWS);
                let mut row = Vec::new();
                for i in c * ROWS..((c + 1) * ROWS).min(n) {
                    row.clear();
                    let pi = pos[i];
                    let ri = radius[i];
                    for &c in &grid.stencil[cell_of[i] as usize] {
                        let s = cell_start[c as usize] as usize;
                        let e = cell_start[c as usize + 1] as usize;
                        // A cell holds its spheres in ascending order, so the partners j > i
                        // are a tail of it: a cell before i in the cell order (about half the
                        // stencil once the grains are renumbered by cell) is skipped whole.
                        if s == e || sorted[e - 1] as usize <= i {
                            continue;
                        }
                        let s = if sorted[s] as usize > i {
                            s
                        } else {
                            s + sorted[s..e].partition_point(|&j| j as usize <= i)
                        };
                        for &j in &sorted[s..e] {
                            let j = j as usize;
                            if !interacts(i, j) {
                                continue;
                            }
                            let reach = ri + radius[j] + skin;
                            let d = domain.delta(pi, pos[j]);
                            if d.length_squared() < reach * reach {
                                // Which image: the minimum-image vector minus the raw difference.
                                let off = d - (pos[j] - pi);
                                let mut code = 0u32;
                                let mut mul = 1u32;
                                for k in 0..3 {
                                    let s = if off[k] > 0.5 * len[k] {
                                        2
                                    } else if off[k] < -0.5 * len[k] {
                                        0
                                    } else {
                                        1
                                    };
                                    code += s * mul;
                                    mul *= 3;
                                }
                                row.push(j as u32 | (code << 27));
                            }
                        }
                    }
                    row.sort_unstable_by_key(|x| x & ((1 << 27) - 1));
                    flat.extend_from_slice(&row);
                    lens.push(row.len() as u32);
                }
                (flat, lens)
            })
            .collect();
        self.pairs.clear();
        self.row_start.clear();
        self.row_start.reserve(n + 1);
        self.row_start.push(0);
        let mut i = 0u32;
        for (flat, lens) in &chunks {
            let mut at = 0usize;
            for &len in lens {
                self.pairs
                    .extend(flat[at..at + len as usize].iter().map(|&j| Pair {
                        i,
                        j: j & ((1 << 27) - 1),
                        image: (j >> 27) as u8,
                    }));
                at += len as usize;
                self.row_start.push(self.pairs.len() as u32);
                i += 1;
            }
        }
        self.reference.clear();
        self.reference.extend_from_slice(pos);
        self.builds += 1;
        self.grid = Some(grid);
    }

    /// Index of pair (i, j), i < j, by binary search in row i.
    pub fn find(&self, i: usize, j: u32) -> Option<usize> {
        if i + 1 >= self.row_start.len() {
            return None;
        }
        let s = self.row_start[i] as usize;
        let e = self.row_start[i + 1] as usize;
        self.pairs[s..e]
            .binary_search_by_key(&j, |p| p.j)
            .ok()
            .map(|k| s + k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn cell_list_matches_brute_force_with_periodic_axes() {
        let domain = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.05, 0.04, 0.1),
            periodic: [true, true, false],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 600;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..0.05),
                    rng.gen_range(0.0..0.04),
                    rng.gen_range(0.0..0.1),
                )
            })
            .collect();
        let radius: Vec<f64> = (0..n)
            .map(|k| if k % 2 == 0 { 0.003 } else { 0.0039 })
            .collect();
        let mut nl = NeighborList::new(0.0005);
        nl.build(&domain, &pos, &radius, |_, _| true);
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let reach = radius[i] + radius[j] + 0.0005;
                if domain.delta(pos[i], pos[j]).length_squared() < reach * reach {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        let got: Vec<(u32, u32)> = nl.pairs.iter().map(|p| (p.i, p.j)).collect();
        assert_eq!(got, brute);
        // The frozen image reproduces the minimum-image vector.
        for p in &nl.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            let d = pos[j] - pos[i] + nl.shifts[p.image as usize];
            assert!((d - domain.delta(pos[i], pos[j])).length() < 1e-12);
        }
        assert_eq!(nl.find(brute[3].0 as usize, brute[3].1), Some(3));
    }

    /// The carried test never lets a touching pair go unlisted, in a plug flow that is far
    /// from the affine one it assumes, and it keeps lists the plain test would have dropped.
    #[test]
    fn carried_displacement_test_never_misses_a_contact() {
        let domain = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.03, 0.03, 0.06),
            periodic: [true, true, false],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (n_free, n_plate) = (900, 100);
        let mut pos: Vec<DVec3> = (0..n_free)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..0.03),
                    rng.gen_range(0.0..0.03),
                    rng.gen_range(0.004..0.056),
                )
            })
            .collect();
        // Each grain drifts at its own velocity about the plug's, so grains close in on each
        // other and on both plates.
        let drift: Vec<DVec3> = (0..n_free)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ) * 3e-6
            })
            .collect();
        for k in 0..2 * n_plate {
            let z = if k < n_plate { 0.003 } else { 0.057 };
            pos.push(DVec3::new(
                rng.gen_range(0.0..0.03),
                rng.gen_range(0.0..0.03),
                z,
            ));
        }
        let radius: Vec<f64> = (0..pos.len())
            .map(|k| if k % 2 == 0 { 0.0015 } else { 0.002 })
            .collect();
        let bottom = n_free..n_free + n_plate;
        let top = n_free + n_plate..n_free + 2 * n_plate;
        let skin = 0.0005;
        let mut nl = NeighborList::new(skin);
        let (mut kept, mut checked) = (0, 0);
        let mut closest = f64::INFINITY;
        for _round in 0..10 {
            nl.build(&domain, &pos, &radius, |i, j| i < n_free || j < n_free);
            let carry = Carry::fit(
                &nl,
                &radius,
                top.clone(),
                std::slice::from_ref(&bottom),
                n_free,
            );
            assert_eq!(carry.share.len(), pos.len());
            let step = DVec3::new(0.0, 1e-5, -1e-6);
            let mut d = DVec3::ZERO;
            loop {
                d += step;
                for i in top.clone() {
                    pos[i] += step;
                }
                for i in 0..n_free {
                    // Slip at both plates (0.25 to 0.75 of the plate's speed), not the affine
                    // flow the test assumes.
                    let share = 0.25 + 0.5 * (pos[i].z / 0.06).clamp(0.0, 1.0);
                    pos[i] += share * step + drift[i];
                }
                let worst = (0..pos.len())
                    .map(|i| (pos[i] - nl.reference[i] - carry.of(i, d)).length_squared())
                    .fold(0.0, f64::max);
                if worst > carry.limit2(skin, d) {
                    break;
                }
                checked += 1;
                let plain = (0..pos.len())
                    .map(|i| (pos[i] - nl.reference[i]).length_squared())
                    .fold(0.0, f64::max);
                if plain > (0.5 * skin) * (0.5 * skin) {
                    kept += 1;
                }
                for i in 0..pos.len() {
                    for j in i + 1..pos.len() {
                        if (i >= n_free && j >= n_free) || nl.find(i, j as u32).is_some() {
                            continue;
                        }
                        let gap = domain.delta(pos[i], pos[j]).length() - radius[i] - radius[j];
                        assert!(gap > 0.0, "pair {i}–{j} touches unlisted");
                        closest = closest.min(gap);
                    }
                }
            }
            for p in &mut pos {
                *p = domain.wrap(*p);
            }
        }
        assert!(checked > 20, "{checked}");
        assert!(kept > 0, "the carried test never outlasted the plain one");
    }

    /// The bound is tight: in the two worst cases (two grains closing head-on; a vertical pair
    /// under affine compaction, where only the (2 r_max + skin)/H term sees it coming) the
    /// test trips within 2 % of the skin before the unlisted pair touches.
    #[test]
    fn carried_displacement_test_is_tight_in_its_worst_cases() {
        let domain = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.1, 0.1, 0.1),
            periodic: [true, true, false],
        };
        let (r, skin) = (0.002, 0.0005);
        let reach = 2.0 * r + skin;
        let height = 0.08;
        // Grains 0, 1; sphere 2 a fixed bottom plate, sphere 3 the moving top plate.
        let cases: [(DVec3, DVec3, DVec3, DVec3); 2] = [
            // Head-on along y at mid-height, the plate still.
            (
                DVec3::new(0.05, 0.05, 0.05),
                DVec3::new(0.05, 0.05 + reach * 1.000_001, 0.05),
                DVec3::new(0.0, 2e-7, 0.0),
                DVec3::ZERO,
            ),
            // Stacked on z, compacted affinely by the top plate: u = 0 for both.
            (
                DVec3::new(0.05, 0.05, 0.04),
                DVec3::new(0.05, 0.05, 0.04 + reach * 1.000_001),
                DVec3::ZERO,
                DVec3::new(0.0, 0.0, -2e-6),
            ),
        ];
        for (k, (a, b, closing, plate_step)) in cases.into_iter().enumerate() {
            let mut pos = vec![
                a,
                b,
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(0.0, 0.0, height),
            ];
            let radius = vec![r; 4];
            let mut nl = NeighborList::new(skin);
            nl.build(&domain, &pos, &radius, |i, j| i < 2 || j < 2);
            assert!(nl.find(0, 1).is_none());
            let carry = Carry::fit(&nl, &radius, 3..4, std::slice::from_ref(&(2..3)), 2);
            let mut d = DVec3::ZERO;
            let gap = |pos: &[DVec3]| (pos[1] - pos[0]).length() - 2.0 * r;
            let mut last_gap = gap(&pos);
            for _ in 0..100_000 {
                let mut next = pos.clone();
                let nd = d + plate_step;
                next[3] += plate_step;
                for (g, p) in next.iter_mut().take(2).enumerate() {
                    let sign = if g == 0 { 1.0 } else { -1.0 };
                    *p += carry.of(g, plate_step) + sign * closing;
                }
                let worst = (0..4)
                    .map(|i| (next[i] - nl.reference[i] - carry.of(i, nd)).length_squared())
                    .fold(0.0, f64::max);
                if worst > carry.limit2(skin, nd) {
                    break;
                }
                pos = next;
                d = nd;
                last_gap = gap(&pos);
                assert!(last_gap > 0.0, "case {k}: the unlisted pair touches");
            }
            assert!(
                last_gap < 0.02 * skin,
                "case {k}: tripped {:.1} % of the skin early",
                100.0 * last_gap / skin
            );
        }
    }
}
