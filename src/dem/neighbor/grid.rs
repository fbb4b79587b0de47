//! The cell grid of a neighbour build: cells at least a cutoff wide, and each cell's stencil of
//! neighbour cells with the periodic image a sphere in it is seen at.

use crate::dem::domain::Domain;
use glam::DVec3;

/// Uniform grid over the domain with cells at least `cell_min` wide.
#[derive(Clone, Debug, Default)]
pub(super) struct Grid {
    dims: [usize; 3],
    lo: DVec3,
    inv: DVec3,
    /// Unique neighbour cells of each cell (deduplicated when a periodic axis has < 3 cells),
    /// each as `cell | image << IMAGE_SHIFT`: the periodic image of a sphere in that cell
    /// relative to one in this cell (see [`Pair::image`]).
    pub(super) stencil: Vec<Vec<u32>>,
    /// Whether each stencil entry's image is the only one it stands for (every periodic axis
    /// has at least 3 cells), so that it is the image of every pair within a cell's reach.
    pub(super) images: bool,
    periodic: [bool; 3],
    cell_min: f64,
}

/// Where a stencil entry, or a candidate partner in a row, keeps its image code.
pub(super) const IMAGE_SHIFT: u32 = 27;
pub(super) const INDEX_MASK: u32 = (1 << IMAGE_SHIFT) - 1;

impl Grid {
    pub(super) fn new(
        domain: &Domain,
        lo: DVec3,
        hi: DVec3,
        cell_min: f64,
        max_cells: usize,
    ) -> Grid {
        let lens = (hi - lo).max(DVec3::splat(cell_min));
        let dims = crate::dem::domain::grid_dims(lens, cell_min, max_cells);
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
                                // The image: 0, 1 or 2 per axis for a shift of −1, 0 or +1
                                // box lengths (a neighbour past the top wraps to the bottom,
                                // and is seen one box length up).
                                let (mut image, mut mul) = (0u32, 1u32);
                                for k in 0..3 {
                                    let mut v = c[k] + d[k];
                                    let n = dims[k] as isize;
                                    let mut s = 1;
                                    if v < 0 || v >= n {
                                        if domain.periodic[k] {
                                            s = if v < 0 { 0 } else { 2 };
                                            v = v.rem_euclid(n);
                                        } else {
                                            ok = false;
                                        }
                                    }
                                    idx[k] = v as usize;
                                    image += s * mul;
                                    mul *= 3;
                                }
                                if ok {
                                    let id =
                                        (idx[0] + dims[0] * (idx[1] + dims[1] * idx[2])) as u32;
                                    if !list.iter().any(|&e| e & INDEX_MASK == id) {
                                        list.push(id | image << IMAGE_SHIFT);
                                    }
                                }
                            }
                        }
                    }
                    list.sort_unstable_by_key(|&e| e & INDEX_MASK);
                    stencil.push(list);
                }
            }
        }
        Grid {
            dims,
            lo,
            inv,
            stencil,
            images: (0..3).all(|k| !domain.periodic[k] || dims[k] >= 3),
            periodic: domain.periodic,
            cell_min,
        }
    }

    /// Whether the same cell counts still give cells of at least `cell_min` over [lo, hi].
    pub(super) fn fits(
        &self,
        domain: &Domain,
        lo: DVec3,
        hi: DVec3,
        cell_min: f64,
        max_cells: usize,
    ) -> bool {
        let lens = (hi - lo).max(DVec3::splat(cell_min));
        crate::dem::domain::grid_dims(lens, cell_min, max_cells) == self.dims
            && domain.periodic == self.periodic
    }

    pub(super) fn moved_to(mut self, lo: DVec3, hi: DVec3) -> Grid {
        self.lo = lo;
        for k in 0..3 {
            self.inv[k] = self.dims[k] as f64 / (hi[k] - lo[k]).max(self.cell_min);
        }
        self
    }

    #[inline]
    pub(super) fn cell_of(&self, p: DVec3) -> usize {
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let v = ((p[k] - self.lo[k]) * self.inv[k]).floor();
            idx[k] = (v.max(0.0) as usize).min(self.dims[k] - 1);
        }
        idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2])
    }
}
