//! Radical (Laguerre / power) tessellation of polydisperse spheres.
//!
//! The cell of sphere `i` is the set of points whose power distance
//! `|x − x_i|² − R_i²` is smallest for `i`. The domain is the axis-aligned box
//! `[lo, hi]`, periodic on the axes flagged in `periodic` and bounded by the
//! box planes on the others. Cells are computed independently (in parallel
//! with rayon, results in index order) by clipping a box with the radical
//! planes of neighbours found nearest-first on a grid.
//!
//! The parts, each using only those listed before it: `vector.rs` (cross, dot…),
//! `cell.rs` (one convex cell and its plane cut, kept as face loops), `dual.rs` (the
//! cell as vertex triples while it is cut), `grid.rs` (the spheres binned into
//! blocks), `search.rs` (the nearest-first search that cuts a cell, with its
//! workspace; its far phase in `search/far.rs`); this file validates the input and
//! measures the cells.
//!
//! Heavily overlapping spheres may have an empty power cell; such cells are
//! reported (`CellStats::empty`, `Tessellation::empty_cells`), never dropped.

// Per-axis loops (`for a in 0..3`) index several arrays at once.
#![allow(clippy::needless_range_loop)]

mod cell;
mod dual;
mod grid;
mod search;
#[cfg(test)]
mod tests;
mod vector;

pub use cell::{Cell, CellFace, FaceSource};
pub use grid::TessInput;

use crate::io::atomic_write;
use crate::io::decimal::Formatter;
use cell::{Poly, area_vector};
use grid::Grid;
use rayon::prelude::*;
use search::{CellOutcome, SearchWorkspace};
use std::path::Path;
use vector::{dot, norm, sub};

/// Small-feature filters applied before counting faces and edges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filters {
    /// Faces with area below this fraction of the cell's total face area are
    /// dropped.
    pub min_face_area_fraction: f64,
    /// Edges shorter than this fraction of the cell's mean edge length are
    /// merged (not counted).
    pub min_edge_length_fraction: f64,
}

impl Filters {
    /// No filtering: raw topology.
    pub const NONE: Filters = Filters {
        min_face_area_fraction: 0.0,
        min_edge_length_fraction: 0.0,
    };
}

impl Default for Filters {
    fn default() -> Self {
        Filters {
            min_face_area_fraction: 0.01,
            min_edge_length_fraction: 0.05,
        }
    }
}

/// Per-cell results.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CellStats {
    pub volume: f64,
    /// Total face area (raw faces).
    pub area: f64,
    /// Number of faces after filters (= sum of `index`).
    pub faces: u32,
    /// n3..n10 after filters; faces with more than 10 edges are counted in
    /// the last slot. Kept faces with fewer than 3 long edges (slivers) are
    /// not counted.
    pub index: [u32; 8],
    /// n5 / faces (0 when there are no faces).
    pub lffs: f64,
    /// (4/3 π R³) / volume (+∞ for empty cells).
    pub packing_fraction: f64,
    /// Grain neighbours of the kept faces, one entry per kept grain face, in
    /// face order (a grain may repeat only in boxes smaller than about two
    /// cell diameters, through distinct periodic images).
    pub neighbours: Vec<u32>,
    /// Whether any (raw) face lies on a box plane.
    pub touches_boundary: bool,
    pub empty: bool,
    /// Number of raw (unfiltered) faces.
    pub raw_faces: u32,
    /// Sum over raw faces of their edge counts.
    pub raw_edges_per_face_sum: u32,
}

/// Result of [`tessellate`].
#[derive(Clone, Debug, Default)]
pub struct Tessellation {
    /// One entry per sphere, in input order.
    pub cells: Vec<CellStats>,
    /// Indices of spheres whose power cell is empty.
    pub empty_cells: Vec<u32>,
    /// Indices of cells where a plane could not be applied even with the
    /// largest tolerance (numerically degenerate input; expected empty).
    pub degenerate_cells: Vec<u32>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TessError {
    #[error("{positions} positions but {radii} radii")]
    LengthMismatch { positions: usize, radii: usize },
    #[error("box is empty or not finite on axis {axis}: lo {lo}, hi {hi}")]
    BadBox { axis: usize, lo: f64, hi: f64 },
    #[error("sphere {index}: position is not finite")]
    NonFinitePosition { index: usize },
    #[error("sphere {index}: radius {radius} is negative or not finite")]
    BadRadius { index: usize, radius: f64 },
    #[error("sphere {index}: coordinate {value} on bounded axis {axis} is outside [{lo}, {hi}]")]
    OutsideBox {
        index: usize,
        axis: usize,
        value: f64,
        lo: f64,
        hi: f64,
    },
    #[error("too many spheres ({0}); at most u32::MAX - 1 are supported")]
    TooMany(usize),
    #[error(
        "sphere {index}: its cell would need at least {blocks:.3e} grid blocks considered (at most {} along an axis and {} in all); a cell far longer than a periodic length of the box, or reaching far beyond the spheres on a bounded axis, does this",
        search::FAR_SPAN_MAX,
        search::FAR_VISITS_MAX
    )]
    TooFar { index: usize, blocks: f64 },
}

impl TessError {
    /// The sphere (its index in the input, from 0) that the error is about, if any.
    pub fn sphere(&self) -> Option<usize> {
        match *self {
            TessError::NonFinitePosition { index }
            | TessError::BadRadius { index, .. }
            | TessError::OutsideBox { index, .. }
            | TessError::TooFar { index, .. } => Some(index),
            _ => None,
        }
    }
}

fn validate(input: &TessInput) -> Result<(), TessError> {
    let n = input.positions.len();
    if n != input.radii.len() {
        return Err(TessError::LengthMismatch {
            positions: n,
            radii: input.radii.len(),
        });
    }
    if n >= u32::MAX as usize {
        return Err(TessError::TooMany(n));
    }
    for a in 0..3 {
        let (lo, hi) = (input.lo[a], input.hi[a]);
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(TessError::BadBox { axis: a, lo, hi });
        }
    }
    for (i, (p, &r)) in input.positions.iter().zip(input.radii).enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(TessError::NonFinitePosition { index: i });
        }
        if !(r.is_finite() && r >= 0.0) {
            return Err(TessError::BadRadius {
                index: i,
                radius: r,
            });
        }
        for a in 0..3 {
            let inside = p[a] >= input.lo[a] && p[a] <= input.hi[a];
            if !input.periodic[a] && !inside {
                return Err(TessError::OutsideBox {
                    index: i,
                    axis: a,
                    value: p[a],
                    lo: input.lo[a],
                    hi: input.hi[a],
                });
            }
        }
    }
    Ok(())
}

/// A validated input with its search grid, for computing many cells.
pub struct Tessellator {
    grid: Grid,
}

/// Per-thread scratch (search workspace, face loops, per-face work arrays).
#[derive(Default)]
struct Scratch {
    search: SearchWorkspace,
    /// The cell as face loops, when they are needed.
    poly: Poly,
    /// per raw face: (edge count, source, area)
    faces: Vec<(u32, FaceSource, f64)>,
    edge_len: Vec<f64>,
}

impl Tessellator {
    pub fn new(input: &TessInput) -> Result<Tessellator, TessError> {
        validate(input)?;
        Ok(Tessellator {
            grid: Grid::new(input),
        })
    }

    pub fn len(&self) -> usize {
        self.grid.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.grid.pos.is_empty()
    }

    /// Full geometry of cell `i` (`None` when the cell is empty, when [`Tessellator::run`]
    /// would refuse it as [`TessError::TooFar`], or when `i` is out of range).
    pub fn cell(&self, i: usize) -> Option<Cell> {
        if i >= self.len() {
            return None;
        }
        let mut ws = SearchWorkspace::default();
        match self.grid.compute(i, &mut ws) {
            CellOutcome::Empty | CellOutcome::TooFar { .. } => None,
            _ => Some({
                let mut poly = Poly::default();
                ws.dual.write_poly(&mut poly);
                Cell::from_poly(i, self.grid.pos[i], self.grid.radii[i], &poly)
            }),
        }
    }

    /// All cells' statistics, in parallel. Refuses ([`TessError::TooFar`], naming the first
    /// such sphere) when a cell's search would be unbounded in practice.
    pub fn run(&self, filters: &Filters) -> Result<Tessellation, TessError> {
        let n = self.len();
        let out: Vec<(CellStats, CellOutcome)> = (0..n)
            .into_par_iter()
            .with_min_len(64)
            .map_init(Scratch::default, |sc, i| self.stats(i, filters, sc, false))
            .collect();
        let mut t = Tessellation {
            cells: Vec::with_capacity(n),
            empty_cells: Vec::new(),
            degenerate_cells: Vec::new(),
        };
        let too_far = out.iter().enumerate().find_map(|(i, (_, o))| match *o {
            CellOutcome::TooFar { blocks } => Some((i, blocks)),
            _ => None,
        });
        if let Some((index, blocks)) = too_far {
            return Err(TessError::TooFar { index, blocks });
        }
        for (i, (c, outcome)) in out.into_iter().enumerate() {
            if c.empty {
                t.empty_cells.push(i as u32);
            }
            if outcome == CellOutcome::Degenerate {
                t.degenerate_cells.push(i as u32);
            }
            t.cells.push(c);
        }
        Ok(t)
    }

    /// Statistics of cell `i`, measured on the dual representation (or, with
    /// `via_loops` or when the cell has copied vertices, on the face loops;
    /// both give bitwise identical results).
    fn stats(
        &self,
        i: usize,
        filters: &Filters,
        sc: &mut Scratch,
        via_loops: bool,
    ) -> (CellStats, CellOutcome) {
        let outcome = self.grid.compute(i, &mut sc.search);
        let r = self.grid.radii[i];
        let sphere = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        match outcome {
            CellOutcome::Empty => {
                let empty = CellStats {
                    empty: true,
                    packing_fraction: f64::INFINITY,
                    ..CellStats::default()
                };
                return (empty, outcome);
            }
            CellOutcome::TooFar { .. } => return (CellStats::default(), outcome),
            CellOutcome::Ok | CellOutcome::Degenerate => {}
        }
        sc.faces.clear();
        sc.edge_len.clear();
        let measured = if via_loops {
            None
        } else {
            sc.search.dual.measure(&mut sc.faces, &mut sc.edge_len)
        };
        let [mut volume, area, edge_sum] = match measured {
            Some(m) => m,
            None => {
                // copied vertices: merge them in the face loops first
                sc.search.dual.write_poly(&mut sc.poly);
                let p = &sc.poly;
                let mut volume = 0.0;
                let mut area = 0.0;
                let mut edge_sum = 0.0;
                for f in &p.faces {
                    let lp = p.face_loop(f);
                    let av = area_vector(&p.verts, lp);
                    volume += dot(p.verts[lp[0] as usize], av);
                    let a = 0.5 * norm(av);
                    sc.faces.push((f.len, f.src, a));
                    area += a;
                    let m = lp.len();
                    for k in 0..m {
                        let l = norm(sub(
                            p.verts[lp[(k + 1) % m] as usize],
                            p.verts[lp[k] as usize],
                        ));
                        sc.edge_len.push(l);
                        edge_sum += l;
                    }
                }
                [volume, area, edge_sum]
            }
        };
        let touches = sc
            .faces
            .iter()
            .any(|f| matches!(f.1, FaceSource::Boundary { .. }));
        let raw_edges = sc.edge_len.len() as u32;
        volume /= 6.0;
        let mean_edge = if sc.edge_len.is_empty() {
            0.0
        } else {
            edge_sum / sc.edge_len.len() as f64
        };
        let area_thr = filters.min_face_area_fraction * area;
        let edge_thr = filters.min_edge_length_fraction * mean_edge;
        let mut index = [0u32; 8];
        let mut faces = 0u32;
        let mut neighbours = Vec::with_capacity(sc.faces.len());
        let mut e0 = 0usize;
        for &(m, src, fa) in &sc.faces {
            let m = m as usize;
            let edges = &sc.edge_len[e0..e0 + m];
            e0 += m;
            if fa < area_thr {
                continue;
            }
            let k = edges.iter().filter(|&&l| l >= edge_thr).count();
            if k < 3 {
                continue;
            }
            index[(k - 3).min(7)] += 1;
            faces += 1;
            if let FaceSource::Grain(j) = src {
                neighbours.push(j);
            }
        }
        let lffs = if faces > 0 {
            index[2] as f64 / faces as f64
        } else {
            0.0
        };
        (
            CellStats {
                volume,
                area,
                faces,
                index,
                lffs,
                packing_fraction: if volume > 0.0 {
                    sphere / volume
                } else {
                    f64::INFINITY
                },
                neighbours,
                touches_boundary: touches,
                empty: false,
                raw_faces: sc.faces.len() as u32,
                raw_edges_per_face_sum: raw_edges,
            },
            outcome,
        )
    }
}

/// Radical tessellation of all spheres.
pub fn tessellate(input: &TessInput, filters: &Filters) -> Result<Tessellation, TessError> {
    Tessellator::new(input)?.run(filters)
}

/// Full geometry of the cell of sphere `i` (builds the search grid, O(N)).
/// `None` when the cell is empty or refused as [`TessError::TooFar`], `i` is out of range or
/// the input is invalid (use [`Tessellator::new`] to get the error).
pub fn compute_cell(input: &TessInput, i: usize) -> Option<Cell> {
    Tessellator::new(input).ok()?.cell(i)
}

/// `"<n3,n4,n5,n6,...>"`, trailing zeros beyond n6 trimmed (the last slot
/// counts faces with 10 or more edges).
pub fn voronoi_index_string(c: &CellStats) -> String {
    let mut last = 3;
    for k in 4..8 {
        if c.index[k] != 0 {
            last = k;
        }
    }
    let parts: Vec<String> = c.index[..=last].iter().map(|v| v.to_string()).collect();
    format!("<{}>", parts.join(","))
}

/// Aggregate statistics over a subset of cells. Means are over the
/// non-empty included cells.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Included cells (empty ones too).
    pub cells: usize,
    pub empty: usize,
    pub touching_boundary: usize,
    /// Mean number of faces per cell (after filters).
    pub mean_faces: f64,
    /// Mean edges per face after filters (the >10 slot counts as 10).
    pub mean_edges_per_face: f64,
    /// Mean edges per face of the raw cells (exact).
    pub mean_raw_edges_per_face: f64,
    /// Share of faces with 3, 4, …, 9, ≥10 edges (after filters).
    pub face_order_fraction: [f64; 8],
    pub mean_lffs: f64,
    pub sd_lffs: f64,
    /// Mean local packing fraction (4/3 π R³ / V_cell).
    pub mean_phi_local: f64,
    /// Σ cell volumes of the included non-empty cells.
    pub total_volume: f64,
}

/// Summary over the cells `i` with `include(i)`.
pub fn summarize(t: &Tessellation, include: impl Fn(usize) -> bool) -> Summary {
    let mut s = Summary::default();
    let mut n = 0usize;
    let mut faces = 0u64;
    let mut edges = 0u64;
    let mut raw_faces = 0u64;
    let mut raw_edges = 0u64;
    let mut orders = [0u64; 8];
    let (mut l1, mut l2, mut phi) = (0.0, 0.0, 0.0);
    for (i, c) in t.cells.iter().enumerate() {
        if !include(i) {
            continue;
        }
        s.cells += 1;
        if c.touches_boundary {
            s.touching_boundary += 1;
        }
        if c.empty {
            s.empty += 1;
            continue;
        }
        n += 1;
        faces += c.faces as u64;
        for k in 0..8 {
            orders[k] += c.index[k] as u64;
            edges += (k as u64 + 3) * c.index[k] as u64;
        }
        raw_faces += c.raw_faces as u64;
        raw_edges += c.raw_edges_per_face_sum as u64;
        l1 += c.lffs;
        l2 += c.lffs * c.lffs;
        phi += c.packing_fraction;
        s.total_volume += c.volume;
    }
    if n > 0 {
        let nf = n as f64;
        s.mean_faces = faces as f64 / nf;
        s.mean_lffs = l1 / nf;
        s.sd_lffs = (l2 / nf - s.mean_lffs * s.mean_lffs).max(0.0).sqrt();
        s.mean_phi_local = phi / nf;
    }
    if faces > 0 {
        s.mean_edges_per_face = edges as f64 / faces as f64;
        for k in 0..8 {
            s.face_order_fraction[k] = orders[k] as f64 / faces as f64;
        }
    }
    if raw_faces > 0 {
        s.mean_raw_edges_per_face = raw_edges as f64 / raw_faces as f64;
    }
    s
}

/// Write one CSV line per grain:
/// `id,volume,phi_local,faces,n3,n4,n5,n6,n7,n8,lffs,neighbours,touches_boundary,empty`
/// (`neighbours` is the count; numbers as `Display` writes them). Built in memory, then
/// written atomically.
pub fn write_cells_csv(
    path: impl AsRef<Path>,
    ids: &[u64],
    t: &Tessellation,
) -> std::io::Result<()> {
    let path = path.as_ref();
    if ids.len() != t.cells.len() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} ids for {} cells", ids.len(), t.cells.len()),
        ));
    }
    // Rows are formatted in parallel chunks and joined in order: the bytes do not depend on
    // the thread count.
    let chunks: Vec<Vec<u8>> = ids
        .par_chunks(CSV_ROWS_PER_CHUNK)
        .zip(t.cells.par_chunks(CSV_ROWS_PER_CHUNK))
        .map(|(ids, cells)| cell_rows(ids, cells))
        .collect();
    let header: &[u8] =
        b"id,volume,phi_local,faces,n3,n4,n5,n6,n7,n8,lffs,neighbours,touches_boundary,empty\n";
    let mut out = Vec::with_capacity(header.len() + chunks.iter().map(Vec::len).sum::<usize>());
    out.extend_from_slice(header);
    for c in &chunks {
        out.extend_from_slice(c);
    }
    atomic_write(path, &out)
}

/// Rows of `cells.csv` a parallel task formats.
const CSV_ROWS_PER_CHUNK: usize = 2048;

/// The CSV rows of `cells`, whose ids are `ids`.
fn cell_rows(ids: &[u64], cells: &[CellStats]) -> Vec<u8> {
    let mut out = Vec::with_capacity(96 * ids.len());
    let mut f = Formatter::new();
    for (id, c) in ids.iter().zip(cells) {
        f.push_u64(&mut out, *id);
        out.push(b',');
        f.push_f64(&mut out, c.volume);
        out.push(b',');
        f.push_f64(&mut out, c.packing_fraction);
        for v in [c.faces].iter().chain(&c.index[..6]) {
            out.push(b',');
            f.push_u64(&mut out, *v as u64);
        }
        out.push(b',');
        f.push_f64(&mut out, c.lffs);
        out.push(b',');
        f.push_u64(&mut out, c.neighbours.len() as u64);
        out.extend_from_slice(match (c.touches_boundary, c.empty) {
            (false, false) => b",0,0\n",
            (false, true) => b",0,1\n",
            (true, false) => b",1,0\n",
            (true, true) => b",1,1\n",
        });
    }
    out
}
