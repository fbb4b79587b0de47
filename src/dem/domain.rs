//! The simulation box: bounds and which axes wrap.

use glam::DVec3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Domain {
    pub lo: DVec3,
    pub hi: DVec3,
    pub periodic: [bool; 3],
}

impl Domain {
    pub fn length(&self) -> DVec3 {
        self.hi - self.lo
    }

    /// Minimum-image difference b − a (valid while the cutoff is below half a periodic length).
    #[inline]
    pub fn delta(&self, a: DVec3, b: DVec3) -> DVec3 {
        let mut d = b - a;
        let l = self.hi - self.lo;
        for k in 0..3 {
            if self.periodic[k] {
                let half = 0.5 * l[k];
                if d[k] > half {
                    d[k] -= l[k];
                } else if d[k] < -half {
                    d[k] += l[k];
                }
            }
        }
        d
    }

    /// Puts a point back into the box on the periodic axes.
    #[inline]
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        for k in 0..3 {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                if p[k] >= self.hi[k] {
                    p[k] -= l;
                    if p[k] >= self.hi[k] {
                        p[k] = self.lo[k] + (p[k] - self.lo[k]).rem_euclid(l);
                    }
                } else if p[k] < self.lo[k] {
                    p[k] += l;
                    if p[k] < self.lo[k] {
                        p[k] = self.lo[k] + (p[k] - self.lo[k]).rem_euclid(l);
                    }
                }
            }
        }
        p
    }

    pub fn area_normal_to(&self, axis: usize) -> f64 {
        let l = self.length();
        match axis {
            0 => l.y * l.z,
            1 => l.x * l.z,
            _ => l.x * l.y,
        }
    }
}

/// Cell counts of a uniform grid with cells at least `cell` wide over `len`, coarsened until the
/// grid has at most `max_cells` cells (a huge sparse box must not ask for a huge grid).
pub fn grid_dims(len: DVec3, cell: f64, max_cells: usize) -> [usize; 3] {
    let mut c = cell.max(1e-300);
    loop {
        let dims: [usize; 3] =
            std::array::from_fn(|k| ((len[k] / c).floor().min(1e9) as usize).max(1));
        if dims.iter().product::<usize>() <= max_cells.max(1) {
            return dims;
        }
        c *= 1.25;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_coarsened_for_sparse_boxes() {
        let d = grid_dims(DVec3::splat(10.0), 1e-4, 1 << 20);
        assert!(d.iter().product::<usize>() <= 1 << 20);
        assert_eq!(grid_dims(DVec3::new(1.0, 2.0, 3.0), 0.5, 1000), [2, 4, 6]);
    }

    #[test]
    fn minimum_image_and_wrap() {
        let d = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(1.0, 2.0, 3.0),
            periodic: [true, true, false],
        };
        let a = DVec3::new(0.05, 0.1, 0.5);
        let b = DVec3::new(0.95, 1.9, 2.5);
        let dl = d.delta(a, b);
        assert!((dl - DVec3::new(-0.1, -0.2, 2.0)).length() < 1e-12);
        let w = d.wrap(DVec3::new(1.25, -0.5, 7.0));
        assert!((w - DVec3::new(0.25, 1.5, 7.0)).length() < 1e-12);
        let far = d.wrap(DVec3::new(5.5, 0.0, 0.0));
        assert!((far.x - 0.5).abs() < 1e-12);
    }
}
