//! Cell-list Verlet neighbour list with skin: a half list (i < j) stored row by row (CSR).

mod carry;
mod grid;

use super::domain::Domain;
pub use carry::Carry;
use glam::DVec3;
use grid::{Grid, IMAGE_SHIFT, INDEX_MASK};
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
/// Grain rows a task of the neighbour build searches and writes.
const ROWS: usize = 512;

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
        assert!(n < (1 << IMAGE_SHIFT), "more than 2^27 spheres");
        self.shifts = (0..27)
            .map(|c: i32| {
                DVec3::new(
                    ((c % 3) - 1) as f64 * len.x,
                    ((c / 3 % 3) - 1) as f64 * len.y,
                    ((c / 9) - 1) as f64 * len.z,
                )
            })
            .collect();
        // Each pair's image from its cells, when the grid gives one image a cell and every
        // sphere lies in the box (the world wraps positions before it builds).
        let by_cell = grid.images
            && pos.iter().all(|p| {
                (0..3).all(|k| !domain.periodic[k] || (p[k] >= domain.lo[k] && p[k] < domain.hi[k]))
            });
        let shifts = &self.shifts;
        // Chunks of grains, each a flat list of partners plus row lengths: no allocation per grain.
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
                    for &entry in &grid.stencil[cell_of[i] as usize] {
                        let c = (entry & INDEX_MASK) as usize;
                        let s = cell_start[c] as usize;
                        let e = cell_start[c + 1] as usize;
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
                        if by_cell {
                            // The cell's image is the pair's: no minimum-image test per pair.
                            let image = entry >> IMAGE_SHIFT;
                            let shift = shifts[image as usize];
                            for &j in &sorted[s..e] {
                                let j = j as usize;
                                if !interacts(i, j) {
                                    continue;
                                }
                                let reach = ri + radius[j] + skin;
                                let d = (pos[j] - pi) + shift;
                                if d.length_squared() < reach * reach {
                                    row.push(j as u32 | image << IMAGE_SHIFT);
                                }
                            }
                            continue;
                        }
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
                                row.push(j as u32 | (code << IMAGE_SHIFT));
                            }
                        }
                    }
                    row.sort_unstable_by_key(|x| x & INDEX_MASK);
                    flat.extend_from_slice(&row);
                    lens.push(row.len() as u32);
                }
                (flat, lens)
            })
            .collect();
        // The rows in place, in parallel: each chunk writes its own run of pairs and row ends
        // (the vectors keep their capacity from build to build, so no fresh pages are faulted).
        let total: usize = chunks.iter().map(|(flat, _)| flat.len()).sum();
        let blank = Pair {
            i: 0,
            j: 0,
            image: NO_SHIFT,
        };
        self.pairs.clear();
        self.pairs.resize(total, blank);
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        let mut parts = Vec::with_capacity(chunks.len());
        let (mut pairs_left, mut rows_left) = (&mut self.pairs[..], &mut self.row_start[1..]);
        let mut first = 0usize;
        for (c, (flat, lens)) in chunks.iter().enumerate() {
            let (p, rest) = std::mem::take(&mut pairs_left).split_at_mut(flat.len());
            pairs_left = rest;
            let (r, rest) = std::mem::take(&mut rows_left).split_at_mut(lens.len());
            rows_left = rest;
            parts.push((c, first, p, r));
            first += flat.len();
        }
        parts.into_par_iter().for_each(|(c, first, p, r)| {
            let (flat, lens) = &chunks[c];
            let mut at = 0usize;
            for (k, &len) in lens.iter().enumerate() {
                let i = (c * ROWS + k) as u32;
                let end = at + len as usize;
                for (dst, &j) in p[at..end].iter_mut().zip(&flat[at..end]) {
                    *dst = Pair {
                        i,
                        j: j & INDEX_MASK,
                        image: (j >> IMAGE_SHIFT) as u8,
                    };
                }
                at = end;
                r[k] = (first + at) as u32;
            }
        });
        self.reference.clear();
        self.reference.extend_from_slice(pos);
        self.builds += 1;
        self.grid = Some(grid);
    }

    /// Index of pair (i, j), i < j, by binary search in row i.
    pub fn find(&self, i: usize, j: u32) -> Option<usize> {
        find_in_rows(&self.pairs, &self.row_start, i, j)
    }
}

/// Index of pair (i, j), i < j, in the rows `pairs`, `row_start` of a list (also one taken out
/// of its [`NeighborList`], as a rebuild does with the old list).
pub fn find_in_rows(pairs: &[Pair], row_start: &[u32], i: usize, j: u32) -> Option<usize> {
    if i + 1 >= row_start.len() {
        return None;
    }
    let (s, e) = (row_start[i] as usize, row_start[i + 1] as usize);
    pairs[s..e]
        .binary_search_by_key(&j, |p| p.j)
        .ok()
        .map(|k| s + k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The pairs (i < j) within reach by the minimum image, by brute force.
    fn brute_force(domain: &Domain, pos: &[DVec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
        let mut brute = Vec::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let reach = radius[i] + radius[j] + skin;
                if domain.delta(pos[i], pos[j]).length_squared() < reach * reach {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        brute
    }

    /// Builds the list (skin 0.5 mm) and checks it against brute force: the same pairs, each
    /// with its minimum image, in rows that hold them. Returns the list and the brute pairs.
    fn build_and_check(
        domain: &Domain,
        pos: &[DVec3],
        radius: &[f64],
        case: &str,
    ) -> (NeighborList, Vec<(u32, u32)>) {
        let mut nl = NeighborList::new(0.0005);
        nl.build(domain, pos, radius, |_, _| true);
        let brute = brute_force(domain, pos, radius, 0.0005);
        let got: Vec<(u32, u32)> = nl.pairs.iter().map(|p| (p.i, p.j)).collect();
        assert_eq!(got, brute, "{case}");
        assert_images_are_minimum(&nl, domain, pos);
        assert_rows_hold_their_pairs(&nl, pos.len());
        (nl, brute)
    }

    /// Row i of the list holds exactly the pairs whose first sphere is i, and the rows cover
    /// the list (the rows are assembled by chunks of `ROWS` grains, in parallel).
    fn assert_rows_hold_their_pairs(nl: &NeighborList, n: usize) {
        assert_eq!(nl.row_start.len(), n + 1);
        assert_eq!(
            (nl.row_start[0], nl.row_start[n] as usize),
            (0, nl.pairs.len())
        );
        for i in 0..n {
            let (s, e) = (nl.row_start[i] as usize, nl.row_start[i + 1] as usize);
            assert!(nl.pairs[s..e].iter().all(|p| p.i as usize == i), "row {i}");
        }
    }

    /// Each listed pair's frozen image reproduces its minimum-image vector.
    fn assert_images_are_minimum(nl: &NeighborList, domain: &Domain, pos: &[DVec3]) {
        for p in &nl.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            let d = pos[j] - pos[i] + nl.shifts[p.image as usize];
            assert!((d - domain.delta(pos[i], pos[j])).length() < 1e-12);
        }
    }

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
        assert!(n > ROWS, "the rows span more than one chunk");
        let (nl, brute) = build_and_check(&domain, &pos, &radius, "");
        assert_eq!(nl.find(brute[3].0 as usize, brute[3].1), Some(3));
    }

    /// Images from the cells (every periodic axis with 3 or more cells, spheres in the box) and
    /// from the minimum-image test (fewer cells, or a sphere outside the box) give the pairs of
    /// a brute-force search, each with the image that reproduces its minimum-image vector.
    #[test]
    fn lists_match_brute_force_whichever_way_images_are_found() {
        let reach_max = 2.0 * 0.004 + 0.0005;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        // Periodic lengths of 3 cells exactly, of 2 cells and of 1; then spheres pushed out.
        for (lx, ly, outside) in [
            (3.0 * reach_max * 1.001, 0.05, false),
            (2.5 * reach_max, 0.05, false),
            (1.5 * reach_max, 3.2 * reach_max, false),
            (0.05, 0.04, true),
        ] {
            let domain = Domain {
                lo: DVec3::new(-0.01, 0.02, 0.0),
                hi: DVec3::new(-0.01 + lx, 0.02 + ly, 0.06),
                periodic: [true, true, false],
            };
            let n = 400;
            let mut pos: Vec<DVec3> = (0..n)
                .map(|_| {
                    domain.lo
                        + DVec3::new(
                            rng.gen_range(0.0..lx),
                            rng.gen_range(0.0..ly),
                            rng.gen_range(0.0..0.06),
                        )
                })
                .collect();
            if outside {
                pos[5].x += lx;
                pos[9].y -= ly;
            }
            let radius: Vec<f64> = (0..n)
                .map(|k| if k % 3 == 0 { 0.004 } else { 0.0031 })
                .collect();
            let case = format!("box {lx} × {ly}, spheres outside: {outside}");
            let (_, brute) = build_and_check(&domain, &pos, &radius, &case);
            assert!(brute.len() > 100);
        }
    }
}
