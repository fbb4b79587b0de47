//! The nearest-first neighbour search that cuts each cell, with its workspace.
//!
//! Search strategy (Voro++ style):
//! 1. Blocks within Chebyshev radius [`K0`] of the home block are visited in
//!    order of their minimal possible distance `D` from the home block.
//!    A neighbour at distance `d` has its radical plane at distance
//!    `(d² + R_i² − R_j²)/(2d) >= (d² + R_i² − R_max²)/(2d)` from the centre
//!    (increasing in `d`), so no sphere at distance `>= d_c` with
//!    `d_c = r + sqrt(r² + R_max² − R_i²)` can cut a cell whose farthest vertex
//!    is at distance `r`. The list is sorted by `D`, so the first block with
//!    `D >= d_c` ends the phase.
//! 2. If `d_c` exceeds the distance covered by phase 1 (large cells: dilute
//!    regions, cells reaching far walls), the remaining blocks are enumerated
//!    with a separable bound: a sphere at relative position `p` can cut only
//!    if `|p|²/2 − max_v p·v < (R_max² − R_i²)/2`, and `max_v p·v` is bounded
//!    using the cell's bounding box, which splits into one term per axis.
//!    This only visits blocks that can possibly contain a cutter, so cells
//!    that reach a distant wall stay cheap.
//!    It lives in `search/far.rs`, with the limits beyond which a cell is
//!    refused rather than searched for ever.

use super::cell::{Clip, FaceSource};
use super::dual::Dual;
use super::grid::{Grid, K0};
use super::vector::dot;

mod far;

use far::FarCell;
pub(crate) use far::{FAR_SPAN_MAX, FAR_VISITS_MAX};

/// Number of nearest candidate planes of phase 1a that are cut in sorted
/// order (the rest follows unsorted).
const SORTED: usize = 24;
/// Relative tolerance of the plane test. The signed value `s = n·v − rhs`
/// (with `|n| = d`, the centre distance) is compared to
/// `EPS_REL · d · max(r, d)` where `r` is the current cell radius: i.e. vertices
/// closer than ~`1e-11 · r` to the plane count as lying on it. Vertex
/// coordinates carry rounding errors of order `1e-16 · r`, so this is far above
/// noise, yet far below physical features (a `1e-9` relative perturbation of a
/// lattice is resolved, then removed by the filters).
const EPS_REL: f64 = 1e-11;

/// Per-cell lookup tables for the blocks within Chebyshev radius [`K0`] of
/// the home block (phases 1a and 1b), per axis and offset `o + K0`: the same
/// values [`Grid::block`] and the phase-1b distance test compute, without the
/// per-block wrapping logic.
struct Near {
    /// squared gap from the centre to the block along the axis
    gap2: [[f64; WA]; 3],
    /// block index contribution (`None` outside the grid on a bounded axis)
    idx: [[Option<usize>; WA]; 3],
    /// `shift − xi` along the axis
    off: [[f64; WA]; 3],
    /// whether the periodic shift is zero
    zs: [[bool; WA]; 3],
    /// lower edge of the (unwrapped) block along the axis, relative to the centre
    b0: [[f64; WA]; 3],
}

const W: usize = 2 * K0 as usize + 1;
/// table size: a power of two >= [`W`], indexed with `& (WA - 1)` (no bounds
/// checks in the search loops)
const WA: usize = 8;
const _: () = assert!(W <= WA && WA.is_power_of_two());

/// Table index of a block offset (`|o| <= K0`).
#[inline]
fn near_k(o: [i32; 3]) -> [usize; 3] {
    [0, 1, 2].map(|a| ((o[a] + K0) as usize) & (WA - 1))
}

/// Result of computing one cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum CellOutcome {
    Ok,
    Empty,
    /// Tolerance retries were exhausted; the cell is usable but some planes
    /// could not be applied.
    Degenerate,
    /// The far search would span or visit more than [`FAR_SPAN_MAX`] or [`FAR_VISITS_MAX`]
    /// blocks (at least this many): the cell is not computed.
    TooFar {
        blocks: f64,
    },
}

/// What the search of one thread reuses from cell to cell: the cell being cut and the
/// candidate planes of the first phase (no per-cell heap churn once the buffers have grown).
#[derive(Default)]
pub(crate) struct SearchWorkspace {
    /// The cell while it is being cut (converted to face loops by [`Dual::write_poly`]).
    pub dual: Dual,
    cands: Vec<Cand>,
    keys: Vec<u64>,
}

impl Grid {
    /// Compute the cell of sphere `i` into `ws.dual` (convert with
    /// [`Dual::write_poly`] when face loops are needed). If a clip reports an
    /// inconsistent topology, the cell is recomputed with the tolerance
    /// multiplied by 100, then 10⁴; on the last try failing planes are
    /// skipped and the cell is reported as degenerate.
    pub fn compute(&self, i: usize, ws: &mut SearchWorkspace) -> CellOutcome {
        let mut mul = 1.0;
        for attempt in 0..3 {
            let last = attempt == 2;
            match self.compute_once(i, ws, mul, last) {
                Some(o) => return o,
                None => mul *= 100.0,
            }
        }
        CellOutcome::Degenerate
    }

    /// `None` = a clip failed (retry with a larger tolerance). With
    /// `skip_failures`, failing planes are skipped and `Degenerate` returned.
    fn compute_once(
        &self,
        i: usize,
        ws: &mut SearchWorkspace,
        tol_mul: f64,
        skip_failures: bool,
    ) -> Option<CellOutcome> {
        let xi = self.pos[i];
        let ri2 = self.radii[i] * self.radii[i];
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        let mut src = [FaceSource::Grain(i as u32); 6];
        for a in 0..3 {
            if self.periodic[a] {
                // the radical plane with the own periodic image is at L/2
                lo[a] = -0.5 * self.len[a];
                hi[a] = 0.5 * self.len[a];
            } else {
                lo[a] = self.lo[a] - xi[a];
                hi[a] = self.hi[a] - xi[a];
                src[2 * a] = FaceSource::Boundary {
                    axis: a as u8,
                    upper: false,
                };
                src[2 * a + 1] = FaceSource::Boundary {
                    axis: a as u8,
                    upper: true,
                };
            }
        }
        ws.dual.reset_box(lo, hi, src);
        let mut st = SearchState {
            rmax2: ws.dual.rmax2,
            dc2: 0.0,
            degenerate: false,
            big2: self.phase1_reach * self.phase1_reach,
            misses: 0,
            box_ok: false,
            vmin: [0.0; 3],
            vmax: [0.0; 3],
        };
        st.update_dc(ri2, self.r2max);
        let home = self.home(xi);
        let nr = self.near(xi, home);

        // phase 1a: the blocks adjacent to the home block (D = 0), cut in
        // order of increasing plane distance (far fewer cuts than block order)
        let mut cands = std::mem::take(&mut ws.cands);
        let mut keys = std::mem::take(&mut ws.keys);
        cands.clear();
        keys.clear();
        let mut first = 0;
        while first < self.offsets.len() && self.offsets[first].1 == 0.0 {
            let o = self.offsets[first].0;
            let blk = self.near_block(&nr, o);
            if let BlockResult::Empty = self.gather_block(i, ri2, blk, &mut cands, &mut keys) {
                ws.cands = cands;
                ws.keys = keys;
                return Some(CellOutcome::Empty);
            }
            first += 1;
        }
        // only the nearest planes need to come in order (they build the
        // cell); the rest is mostly rejected by the radius test anyway
        if keys.len() > SORTED {
            keys.select_nth_unstable(SORTED);
            keys[..SORTED].sort_unstable();
        } else {
            keys.sort_unstable();
        }
        for &key in &keys {
            let c = &cands[(key & 0xffff_ffff) as usize];
            match try_cut(
                c.p,
                c.rhs,
                c.d2,
                c.j,
                ws,
                &mut st,
                ri2,
                self.r2max,
                tol_mul,
                skip_failures,
            ) {
                BlockResult::Continue => {}
                BlockResult::Empty => {
                    ws.cands = cands;
                    ws.keys = keys;
                    return Some(CellOutcome::Empty);
                }
                BlockResult::Failed => {
                    ws.cands = cands;
                    ws.keys = keys;
                    return None;
                }
            }
        }
        ws.cands = cands;
        ws.keys = keys;
        // phase 1b: the rest of the sorted offsets
        let thr = 0.5 * (self.r2max - ri2) * (1.0 + 1e-12) + 1e-300;
        for &(o, d2) in &self.offsets[first..] {
            if d2 >= st.dc2 {
                break;
            }
            // exact distance from the centre to the (unwrapped) block
            let k = near_k(o);
            let e2 = 0.0 + nr.gap2[0][k[0]] + nr.gap2[1][k[1]] + nr.gap2[2][k[2]];
            if e2 >= st.dc2 {
                continue;
            }
            if st.dc2 > st.big2 {
                // a large cell: the phase-2 test, which bounds by the cell's box
                st.refresh_box(&ws.dual);
                let mut g = 0.0;
                for a in 0..3 {
                    let b0 = nr.b0[a][k[a]];
                    g += g_min(b0, b0 + self.bs[a], st.vmin[a], st.vmax[a]);
                }
                if g >= thr {
                    continue;
                }
            }
            let blk = self.near_block(&nr, o);
            match self.cut_range(i, ri2, blk, ws, &mut st, tol_mul, skip_failures) {
                BlockResult::Continue => {}
                BlockResult::Empty => return Some(CellOutcome::Empty),
                BlockResult::Failed => return None,
            }
        }
        // Blocks left in the list have D >= d_c (or the list was exhausted);
        // blocks outside it have D >= phase1_reach.
        if st.dc2.sqrt() > self.phase1_reach {
            let far = FarCell {
                i,
                xi,
                ri2,
                home,
                thr,
                tol_mul,
                skip_failures,
            };
            if let Err(v) = self.far_search(&far, ws, &mut st) {
                return v;
            }
        }
        Some(if st.degenerate {
            CellOutcome::Degenerate
        } else {
            CellOutcome::Ok
        })
    }

    fn near(&self, xi: [f64; 3], home: [i32; 3]) -> Near {
        let mut nr = Near {
            gap2: [[0.0; WA]; 3],
            idx: [[None; WA]; 3],
            off: [[0.0; WA]; 3],
            zs: [[true; WA]; 3],
            b0: [[0.0; WA]; 3],
        };
        let stride = [
            1usize,
            self.nb[0] as usize,
            self.nb[0] as usize * self.nb[1] as usize,
        ];
        for a in 0..3 {
            for k in 0..W {
                let u = home[a] + k as i32 - K0;
                // as in phase 1b
                let b0 = self.glo[a] + u as f64 * self.bs[a] - xi[a];
                let g = if b0 > 0.0 {
                    b0
                } else {
                    (-(b0 + self.bs[a])).max(0.0)
                };
                nr.gap2[a][k] = g * g;
                nr.b0[a][k] = b0;
                // as in `block`
                let n = self.nb[a];
                let mut shift = 0.0;
                let b = if u >= 0 && u < n {
                    Some(u)
                } else if self.periodic[a] {
                    let q = u.div_euclid(n);
                    shift = q as f64 * self.len[a];
                    Some(u - q * n)
                } else {
                    None
                };
                nr.idx[a][k] = b.map(|b| b as usize * stride[a]);
                nr.off[a][k] = shift - xi[a];
                nr.zs[a][k] = shift == 0.0;
            }
        }
        nr
    }

    /// [`Grid::block`] for an offset `o` within [`K0`] of the home block.
    #[inline]
    fn near_block(&self, nr: &Near, o: [i32; 3]) -> Option<(usize, usize, [f64; 3], bool)> {
        let k = near_k(o);
        let bi = nr.idx[0][k[0]]? + nr.idx[1][k[1]]? + nr.idx[2][k[2]]?;
        Some((
            self.start[bi] as usize,
            self.start[bi + 1] as usize,
            [nr.off[0][k[0]], nr.off[1][k[1]], nr.off[2][k[2]]],
            nr.zs[0][k[0]] && nr.zs[1][k[1]] && nr.zs[2][k[2]],
        ))
    }

    /// Cut the cell by all spheres of a block (as returned by
    /// [`Grid::block`]).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn cut_range(
        &self,
        i: usize,
        ri2: f64,
        blk: Option<(usize, usize, [f64; 3], bool)>,
        ws: &mut SearchWorkspace,
        st: &mut SearchState,
        tol_mul: f64,
        skip_failures: bool,
    ) -> BlockResult {
        let Some((s0, s1, off, zero_shift)) = blk else {
            return BlockResult::Continue;
        };
        for k in s0..s1 {
            let q = self.pts[k];
            let p = [q[0] + off[0], q[1] + off[1], q[2] + off[2]];
            let d2 = dot(p, p);
            if d2 >= st.dc2 {
                continue;
            }
            let rhs = 0.5 * (d2 + ri2 - q[3]);
            let j = self.ids[k];
            if d2 == 0.0 {
                match coincident(i, j, zero_shift, ri2, q[3]) {
                    BlockResult::Continue => continue,
                    r => return r,
                }
            }
            match try_cut(
                p,
                rhs,
                d2,
                j,
                ws,
                st,
                ri2,
                self.r2max,
                tol_mul,
                skip_failures,
            ) {
                BlockResult::Continue => {}
                r => return r,
            }
        }
        BlockResult::Continue
    }

    /// Gather the spheres of block `u` as candidates (sorted later).
    #[inline]
    fn gather_block(
        &self,
        i: usize,
        ri2: f64,
        blk: Option<(usize, usize, [f64; 3], bool)>,
        cands: &mut Vec<Cand>,
        keys: &mut Vec<u64>,
    ) -> BlockResult {
        let Some((s0, s1, off, zero_shift)) = blk else {
            return BlockResult::Continue;
        };
        for k in s0..s1 {
            let q = self.pts[k];
            let p = [q[0] + off[0], q[1] + off[1], q[2] + off[2]];
            let d2 = dot(p, p);
            let rhs = 0.5 * (d2 + ri2 - q[3]);
            let j = self.ids[k];
            if d2 == 0.0 {
                match coincident(i, j, zero_shift, ri2, q[3]) {
                    BlockResult::Continue => continue,
                    r => return r,
                }
            }
            // sort key: signed squared plane distance h·|h|, h = rhs / d
            let key = rhs * rhs.abs() / d2;
            // sorted by plane distance: key = order-preserving bits of the
            // f32 plane distance (upper 32 bits) | candidate index
            let h = (key as f32).to_bits();
            let h = if h >> 31 == 1 { !h } else { h | 0x8000_0000 };
            keys.push(((h as u64) << 32) | cands.len() as u64);
            cands.push(Cand { p, rhs, d2, j });
        }
        BlockResult::Continue
    }
}

/// Candidate plane of phase 1's first group.
#[derive(Clone, Copy)]
struct Cand {
    p: [f64; 3],
    rhs: f64,
    d2: f64,
    j: u32,
}

/// Coincident centres: the larger sphere (ties: lower index) takes
/// everything; the own centre is skipped.
#[inline]
fn coincident(i: usize, j: u32, zero_shift: bool, ri2: f64, rj2: f64) -> BlockResult {
    if zero_shift && j as usize == i {
        return BlockResult::Continue;
    }
    if rj2 > ri2 || (rj2 == ri2 && (j as usize) < i) {
        return BlockResult::Empty;
    }
    BlockResult::Continue
}

#[inline]
#[allow(clippy::too_many_arguments)]
fn try_cut(
    p: [f64; 3],
    rhs: f64,
    d2: f64,
    j: u32,
    ws: &mut SearchWorkspace,
    st: &mut SearchState,
    ri2: f64,
    r2max: f64,
    tol_mul: f64,
    skip_failures: bool,
) -> BlockResult {
    // quick reject: plane beyond the farthest vertex
    if rhs > 0.0 && rhs * rhs >= d2 * st.rmax2 {
        return BlockResult::Continue;
    }
    // Large cells (a column up to a far wall) have a loose radius: test the plane against
    // the bounding box too once planes start to miss. The sum is taken in the order of
    // the plane test in `Dual::clip`, and rounding is monotonic, so `h <= rhs` proves
    // that no vertex can be found outside.
    if st.dc2 > st.big2 && st.misses >= 2 {
        st.refresh_box(&ws.dual);
        let h = (p[0] * st.vmin[0]).max(p[0] * st.vmax[0])
            + (p[1] * st.vmin[1]).max(p[1] * st.vmax[1])
            + (p[2] * st.vmin[2]).max(p[2] * st.vmax[2]);
        if h <= rhs {
            return BlockResult::Continue;
        }
    }
    let tol = EPS_REL * tol_mul * (d2 * st.rmax2.max(d2)).sqrt();
    match ws.dual.clip(p, rhs, tol, FaceSource::Grain(j)) {
        Clip::Unchanged => st.misses += 1,
        Clip::Cut => {
            st.rmax2 = ws.dual.rmax2;
            st.update_dc(ri2, r2max);
            st.misses = 0;
            st.box_ok = false;
        }
        Clip::Empty => return BlockResult::Empty,
        Clip::Failed => {
            if skip_failures {
                st.degenerate = true;
            } else {
                return BlockResult::Failed;
            }
        }
    }
    BlockResult::Continue
}

enum BlockResult {
    Continue,
    Empty,
    Failed,
}

struct SearchState {
    rmax2: f64,
    dc2: f64,
    degenerate: bool,
    /// `dc2` above which a cell counts as large (it reaches beyond phase 1)
    big2: f64,
    /// planes clipped without effect since the last cut
    misses: u32,
    /// whether `vmin`, `vmax` bound the cell as it is now
    box_ok: bool,
    vmin: [f64; 3],
    vmax: [f64; 3],
}

impl SearchState {
    /// Brings `vmin`, `vmax` up to date with the cell, computing the box again only when a cut
    /// has changed the cell since.
    #[inline]
    fn refresh_box(&mut self, dual: &Dual) {
        if !self.box_ok {
            (self.vmin, self.vmax) = dual.aabb();
            self.box_ok = true;
        }
    }

    #[inline]
    fn update_dc(&mut self, ri2: f64, r2max: f64) {
        // d_c = r + sqrt(r² + R_max² − R_i²), slightly enlarged for safety
        let r = self.rmax2.sqrt();
        let dc = r + (self.rmax2 + r2max - ri2).max(0.0).sqrt();
        let dc = dc * (1.0 + 1e-9);
        self.dc2 = dc * dc;
    }
}

/// min over t in [b0, b1] of t²/2 − max(t·vmax, t·vmin).
#[inline]
fn g_min(b0: f64, b1: f64, vmin: f64, vmax: f64) -> f64 {
    let g = |t: f64| 0.5 * t * t - (t * vmax).max(t * vmin);
    let mut best = g(b0).min(g(b1));
    // interior stationary points: t = vmax (t ≥ 0 branch), t = vmin (t < 0)
    if vmax >= 0.0 && vmax > b0 && vmax < b1 {
        best = best.min(g(vmax));
    }
    if vmin < 0.0 && vmin > b0 && vmin < b1 {
        best = best.min(g(vmin));
    }
    if b0 < 0.0 && b1 > 0.0 {
        best = best.min(0.0);
    }
    best
}
