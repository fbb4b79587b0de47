//! Phase 2 of the search: the blocks beyond phase 1's reach, for cells that reach further
//! (dilute regions, plate cells up to a far box plane). A sphere at relative position `p` can
//! cut only if `|p|²/2 − max_v p·v < (R_max² − R_i²)/2`, and `max_v p·v` is bounded with the
//! cell's bounding box, which splits into one term per axis, so only blocks that can hold a
//! cutter are visited.

use super::{BlockResult, CellOutcome, SearchState, SearchWorkspace, g_min};
use crate::tess::grid::{Grid, K0};

/// Most grid blocks the far search (phase 2) of one cell may span along an axis, and most it
/// may visit in all. The plate cells of a LAMMPS dump whose box reaches 50 m above the packing
/// visit 32 at most. A cell far longer than a periodic length (a periodic axis of 1e-300 m under
/// a bounded one of 0.5 m) would span ~1e299 blocks of images along it and never end, so such a
/// cell is refused.
pub(crate) const FAR_SPAN_MAX: u64 = 1 << 20;
pub(crate) const FAR_VISITS_MAX: u64 = 1 << 24;

/// The cell being searched, as phase 2 needs it.
pub(super) struct FarCell {
    pub i: usize,
    pub xi: [f64; 3],
    pub ri2: f64,
    pub home: [i32; 3],
    /// the phase-2 threshold `(R_max² − R_i²)/2`, slightly enlarged
    pub thr: f64,
    pub tol_mul: f64,
    pub skip_failures: bool,
}

impl Grid {
    /// Cuts the cell by every sphere beyond phase 1 that can still cut it. `Err` holds
    /// what the cell's computation returns at once (`None`: a clip failed, retry).
    pub(super) fn far_search(
        &self,
        cell: &FarCell,
        ws: &mut SearchWorkspace,
        st: &mut SearchState,
    ) -> Result<(), Option<CellOutcome>> {
        let FarCell { xi, home, thr, .. } = *cell;
        let (vmin, vmax) = ws.dual.aabb();
        let mut gmin = [0.0; 3];
        let mut m = [0.0; 3];
        for a in 0..3 {
            let up = vmax[a].max(0.0);
            let dn = (-vmin[a]).max(0.0);
            gmin[a] = -0.5 * up.max(dn).powi(2);
            m[a] = vmax[a].abs().max(vmin[a].abs());
        }
        let mut lists: [Vec<(i32, f64)>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        for a in 0..3 {
            let c = thr - (gmin[0] + gmin[1] + gmin[2] - gmin[a]);
            let t = m[a] + (m[a] * m[a] + 2.0 * c).max(0.0).sqrt();
            let mut f0 = ((xi[a] - t - self.glo[a]) / self.bs[a]).floor();
            let mut f1 = ((xi[a] + t - self.glo[a]) / self.bs[a]).floor();
            if !self.periodic[a] {
                f0 = f0.max(0.0);
                f1 = f1.min(self.nb[a] as f64 - 1.0);
            }
            // checked in floating point: the block numbers may not fit an integer
            let span = f1 - f0 + 1.0;
            if span > FAR_SPAN_MAX as f64 {
                return Err(Some(CellOutcome::TooFar { blocks: span }));
            }
            let (u0, u1) = (f0 as i64, f1 as i64);
            for u in u0..=u1 {
                let b0 = self.glo[a] + u as f64 * self.bs[a] - xi[a];
                let b1 = b0 + self.bs[a];
                let g = g_min(b0, b1, vmin[a], vmax[a]);
                if g < c {
                    lists[a].push((u as i32, g));
                }
            }
        }
        let gz_min = lists[2].iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
        let gy_min = lists[1].iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
        let mut visits = 0u64;
        for &(ux, gx) in &lists[0] {
            if gx + gy_min + gz_min >= thr {
                continue;
            }
            for &(uy, gy) in &lists[1] {
                if gx + gy + gz_min >= thr {
                    continue;
                }
                visits += lists[2].len() as u64;
                if visits > FAR_VISITS_MAX {
                    return Err(Some(CellOutcome::TooFar {
                        blocks: visits as f64,
                    }));
                }
                for &(uz, gz) in &lists[2] {
                    if gx + gy + gz >= thr {
                        continue;
                    }
                    let u = [ux, uy, uz];
                    let cheb = (0..3).map(|a| (u[a] - home[a]).abs()).max().unwrap();
                    if cheb <= K0 {
                        continue;
                    }
                    match self.cut_block(cell, u, ws, st) {
                        BlockResult::Continue => {}
                        BlockResult::Empty => return Err(Some(CellOutcome::Empty)),
                        BlockResult::Failed => return Err(None),
                    }
                }
            }
        }
        Ok(())
    }

    /// Cut the cell by all spheres of the (unwrapped) block `u`.
    #[inline]
    fn cut_block(
        &self,
        cell: &FarCell,
        u: [i32; 3],
        ws: &mut SearchWorkspace,
        st: &mut SearchState,
    ) -> BlockResult {
        let blk = self.block(cell.xi, u);
        self.cut_range(
            cell.i,
            cell.ri2,
            blk,
            ws,
            st,
            cell.tol_mul,
            cell.skip_failures,
        )
    }
}
