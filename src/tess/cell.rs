//! Convex polyhedron ("cell") representation and plane clipping.
//!
//! A cell is stored as a vertex array (coordinates *relative to the sphere
//! centre*, which keeps rounding errors proportional to the cell size) plus a
//! list of faces, each an ordered vertex loop (counter-clockwise seen from
//! outside, i.e. the right-hand rule gives the outward normal) and the source
//! of the face (neighbouring grain or box plane).
//!
//! Clipping by a half-space `n·v <= rhs` classifies every vertex by its signed
//! value `s = n·v - rhs` with a tolerance `tol` (in the units of `s`, see
//! `search.rs` for how it is scaled):
//! * `s >  tol`: outside, removed;
//! * `|s| <= tol`: "on" the plane, kept and reused as the crossing point of its
//!   edges to outside vertices (no near-duplicate vertex is created; this is
//!   what makes exact lattices with 4-valent vertices come out right);
//! * `s < -tol`: inside, kept; an edge to an outside vertex gets a new vertex.
//!
//! Every clipped face yields one segment (entry point -> exit point) of the new
//! face per outside run; the segments are chained into the new face loop. A
//! chaining inconsistency (only possible for numerically garbled input) is
//! reported as [`Clip::Failed`]; the caller then recomputes the cell with a
//! larger tolerance.

// The in-place face-loop clip below is the reference used by the tests (brute
// force); production cells are cut in the dual representation (`dual.rs`).
#![cfg_attr(not(test), allow(dead_code))]

use super::vector::{cross, dot, norm, sub};

/// Where a face of a cell comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaceSource {
    /// Radical plane with another sphere (or with a periodic image of the
    /// same sphere, in very small periodic boxes).
    Grain(u32),
    /// A box plane on a non-periodic axis.
    Boundary { axis: u8, upper: bool },
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct FaceRec {
    pub start: u32,
    pub len: u32,
    pub src: FaceSource,
}

/// Outcome of one clip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Clip {
    Unchanged,
    Cut,
    Empty,
    Failed,
}

/// A convex polyhedron plus the scratch buffers needed to clip it. One
/// instance is reused for all cells computed by a thread (no per-cell heap
/// churn once the buffers have grown).
///
/// Clipping works in place: kept vertices keep their indices, removed ones
/// are marked dead (NaN coordinates, which every vertex test treats as
/// neither inside nor outside) and their slots are reused by the vertices of
/// later cuts; only the faces that the plane touches are rewritten (appended
/// to `loops`, which is compacted when its garbage grows).
#[derive(Default)]
pub(crate) struct Poly {
    pub verts: Vec<[f64; 3]>,
    pub faces: Vec<FaceRec>,
    pub loops: Vec<u32>,
    /// largest squared distance of a live vertex from the origin (kept up to
    /// date by [`Poly::clip`])
    pub rmax2: f64,
    // scratch
    s: Vec<f64>,
    out: Vec<bool>,
    /// dead vertex slots
    free: Vec<u32>,
    /// per inside vertex: (generation, outside vertex, crossing vertex)
    cross: Vec<[u32; 3]>,
    /// further crossings of the same inside vertex: (a, b, crossing)
    extra: Vec<[u32; 3]>,
    /// per vertex: (generation, successor on the new face)
    next: Vec<[u32; 2]>,
    segs: Vec<(u32, u32)>,
    /// pending face updates (face, start, len; len 0 = removed)
    upd: Vec<(u32, u32, u32)>,
    remap: Vec<u32>,
    tmp_loops: Vec<u32>,
    stamp: u32,
    live_loops: usize,
}

const DEAD: [f64; 3] = [f64::NAN; 3];

impl Poly {
    /// Reset to the axis-aligned box `[lo, hi]` (relative coordinates) with
    /// the given face sources (order: -x, +x, -y, +y, -z, +z).
    pub fn reset_box(&mut self, lo: [f64; 3], hi: [f64; 3], src: [FaceSource; 6]) {
        self.verts.clear();
        for k in 0..8 {
            self.verts.push([
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            ]);
        }
        const LOOPS: [[u32; 4]; 6] = [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ];
        self.loops.clear();
        self.faces.clear();
        for (f, lp) in LOOPS.iter().enumerate() {
            self.faces.push(FaceRec {
                start: self.loops.len() as u32,
                len: 4,
                src: src[f],
            });
            self.loops.extend_from_slice(lp);
        }
        self.live_loops = 24;
        self.free.clear();
        self.rmax2 = self.max_r2();
    }

    #[inline]
    pub fn face_loop(&self, f: &FaceRec) -> &[u32] {
        &self.loops[f.start as usize..(f.start + f.len) as usize]
    }

    /// Largest squared vertex distance from the origin (the sphere centre).
    pub fn max_r2(&self) -> f64 {
        self.verts.iter().map(|v| dot(*v, *v)).fold(0.0, f64::max)
    }

    /// Keep the half-space `n·v <= rhs`; see the module docs. On
    /// [`Clip::Failed`] the polyhedron is left unchanged.
    pub fn clip(&mut self, n: [f64; 3], rhs: f64, tol: f64, src: FaceSource) -> Clip {
        let nv = self.verts.len();
        self.s.resize(nv, 0.0);
        self.out.resize(nv, false);
        let mut any_out = false;
        let mut any_in = false;
        for ((v, s), o) in self.verts.iter().zip(&mut self.s).zip(&mut self.out) {
            let sk = dot(n, *v) - rhs;
            *s = sk;
            *o = sk > tol;
            any_out |= sk > tol;
            any_in |= sk < -tol;
        }
        if !any_out {
            return Clip::Unchanged;
        }
        if !any_in {
            // Everything is outside or within `tol` of the plane: the cell
            // has (numerically) zero volume.
            return Clip::Empty;
        }
        self.cut(nv, tol, src)
    }

    #[inline(never)]
    fn cut(&mut self, nv: usize, tol: f64, src: FaceSource) -> Clip {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.cross.iter_mut().for_each(|c| c[0] = 0);
            self.next.iter_mut().for_each(|c| c[0] = 0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        if self.cross.len() < nv {
            self.cross.resize(nv, [0; 3]);
        }
        let loops0 = self.loops.len();
        self.extra.clear();
        self.segs.clear();
        self.upd.clear();
        let Poly {
            verts,
            faces,
            loops,
            s,
            out,
            cross,
            extra,
            segs,
            upd,
            ..
        } = self;
        let s = &s[..nv];
        let out = &out[..nv];
        let mut failed = false;
        'faces: for (fi, f) in faces.iter().enumerate() {
            let (f0, m) = (f.start as usize, f.len as usize);
            let mut nout = 0;
            for k in f0..f0 + m {
                nout += out[loops[k] as usize] as usize;
            }
            if nout == 0 {
                continue;
            }
            if nout == m {
                upd.push((fi as u32, 0, 0));
                continue;
            }
            let mut k0 = 0;
            while out[loops[f0 + k0] as usize] {
                k0 += 1;
            }
            let start = loops.len();
            let mut pending_exit = u32::MAX;
            let mut a = loops[f0 + k0] as usize;
            let mut a_out = false;
            for step in 0..m {
                let mut kb = k0 + step + 1;
                if kb >= m {
                    kb -= m;
                }
                let b = loops[f0 + kb] as usize;
                let b_out = out[b];
                if !a_out {
                    loops.push(a as u32);
                    if b_out {
                        // exit point
                        let p = if s[a] >= -tol {
                            a as u32
                        } else {
                            let p = crossing(cross, extra, verts, s, stamp, a, b);
                            loops.push(p);
                            p
                        };
                        pending_exit = p;
                    }
                } else if !b_out {
                    // entry point
                    let p = if s[b] >= -tol {
                        b as u32
                    } else {
                        let p = crossing(cross, extra, verts, s, stamp, b, a);
                        loops.push(p);
                        p
                    };
                    if pending_exit == u32::MAX {
                        failed = true;
                        break 'faces;
                    }
                    if p != pending_exit {
                        // new face runs entry -> exit (opposite to this face)
                        segs.push((p, pending_exit));
                    }
                    pending_exit = u32::MAX;
                }
                a = b;
                a_out = b_out;
            }
            let len = loops.len() - start;
            if len >= 3 {
                upd.push((fi as u32, start as u32, len as u32));
            } else {
                upd.push((fi as u32, 0, 0));
            }
        }
        // Chain the segments into the new face.
        let nseg = segs.len();
        let new_start = loops.len();
        if !failed && nseg >= 3 {
            let next = &mut self.next;
            if next.len() < verts.len() {
                next.resize(verts.len(), [0; 2]);
            }
            for &(from, to) in segs.iter() {
                let slot = &mut next[from as usize];
                if slot[0] == stamp {
                    failed = true;
                    break;
                }
                *slot = [stamp, to];
            }
            if !failed {
                let first = segs[0].0;
                let mut cur = first;
                let mut count = 0;
                loop {
                    loops.push(cur);
                    count += 1;
                    let e = next[cur as usize];
                    if e[0] != stamp || count > nseg {
                        failed = true;
                        break;
                    }
                    cur = e[1];
                    if cur == first {
                        break;
                    }
                }
                if count != nseg {
                    failed = true;
                }
            }
        } else {
            failed = true;
        }
        if failed {
            verts.truncate(nv);
            loops.truncate(loops0);
            return Clip::Failed;
        }
        let new_len = loops.len() - new_start;
        // apply the face updates
        let mut removed_any = false;
        let mut live = self.live_loops;
        for &(fi, st, len) in upd.iter() {
            let f = &mut faces[fi as usize];
            live -= f.len as usize;
            live += len as usize;
            f.start = st;
            f.len = len;
            removed_any |= len == 0;
        }
        if removed_any {
            faces.retain(|f| f.len != 0);
        }
        faces.push(FaceRec {
            start: new_start as u32,
            len: new_len as u32,
            src,
        });
        live += new_len;
        self.live_loops = live;
        // kill the outside vertices, move the new ones into free slots
        for (k, &o) in out.iter().enumerate() {
            if o {
                verts[k] = DEAD;
                self.free.push(k as u32);
            }
        }
        let nnew = verts.len() - nv;
        let nmove = nnew.min(self.free.len());
        if nmove > 0 {
            let remap = &mut self.remap;
            remap.clear();
            remap.resize(nnew, u32::MAX);
            for id in (verts.len() - nmove..verts.len()).rev() {
                let slot = self.free.pop().unwrap();
                verts[slot as usize] = verts[id];
                remap[id - nv] = slot;
            }
            verts.truncate(verts.len() - nmove);
            for v in &mut loops[loops0..] {
                if *v as usize >= nv {
                    let r = remap[*v as usize - nv];
                    if r != u32::MAX {
                        *v = r;
                    }
                }
            }
        }
        // rmax2 over the live vertices
        self.rmax2 = verts.iter().map(|v| dot(*v, *v)).fold(0.0, f64::max);
        if loops.len() > 2 * live + 64 {
            self.compact_loops();
        }
        Clip::Cut
    }

    fn compact_loops(&mut self) {
        let t = &mut self.tmp_loops;
        t.clear();
        for f in &mut self.faces {
            let st = t.len() as u32;
            t.extend_from_slice(&self.loops[f.start as usize..(f.start + f.len) as usize]);
            f.start = st;
        }
        std::mem::swap(&mut self.loops, &mut self.tmp_loops);
    }
}

/// New vertex on edge (inside vertex `a`, outside vertex `b`), shared by the
/// two faces of the edge (same canonical key, same arithmetic).
#[inline]
fn crossing(
    cache: &mut [[u32; 3]],
    extra: &mut Vec<[u32; 3]>,
    verts: &mut Vec<[f64; 3]>,
    s: &[f64],
    stamp: u32,
    a: usize,
    b: usize,
) -> u32 {
    // `cache[a]` holds the first crossing created from inside vertex `a`
    // (the usual case: one outside neighbour); further ones go to `extra`
    // and are searched linearly.
    let first = cache[a];
    let have = first[0] == stamp;
    if have {
        if first[1] == b as u32 {
            return first[2];
        }
        for e in extra.iter() {
            if e[0] as usize == a && e[1] as usize == b {
                return e[2];
            }
        }
    }
    let t = s[a] / (s[a] - s[b]);
    let va = verts[a];
    let vb = verts[b];
    let p = [
        va[0] + t * (vb[0] - va[0]),
        va[1] + t * (vb[1] - va[1]),
        va[2] + t * (vb[2] - va[2]),
    ];
    let id = verts.len() as u32;
    verts.push(p);
    if !have {
        cache[a] = [stamp, b as u32, id];
    } else {
        extra.push([a as u32, b as u32, id]);
    }
    id
}

/// Full geometry of one cell, in absolute coordinates (on periodic axes the
/// cell is the one around the wrapped sphere centre `center` and may extend
/// beyond the box).
#[derive(Clone, Debug)]
pub struct Cell {
    /// Index of the sphere.
    pub index: usize,
    /// Sphere centre (wrapped into the box on periodic axes).
    pub center: [f64; 3],
    pub radius: f64,
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<CellFace>,
}

/// One face of a [`Cell`].
#[derive(Clone, Debug)]
pub struct CellFace {
    /// Vertex loop (indices into [`Cell::vertices`]), counter-clockwise seen
    /// from outside the cell.
    pub vertices: Vec<u32>,
    pub source: FaceSource,
    pub area: f64,
    /// Unit outward normal.
    pub normal: [f64; 3],
    /// Plane offset: points `x` on the face satisfy `normal·x = offset`.
    pub offset: f64,
}

impl Cell {
    pub(crate) fn from_poly(index: usize, center: [f64; 3], radius: f64, p: &Poly) -> Cell {
        // live vertices only (dead slots are not referenced by any face)
        let mut map = vec![u32::MAX; p.verts.len()];
        let mut vertices: Vec<[f64; 3]> = Vec::new();
        for f in &p.faces {
            for &k in p.face_loop(f) {
                if map[k as usize] == u32::MAX {
                    map[k as usize] = vertices.len() as u32;
                    let v = p.verts[k as usize];
                    vertices.push([v[0] + center[0], v[1] + center[1], v[2] + center[2]]);
                }
            }
        }
        let faces = p
            .faces
            .iter()
            .map(|f| {
                let lp = p.face_loop(f);
                let av = area_vector(&p.verts, lp);
                let area = norm(av);
                let normal = if area > 0.0 {
                    [av[0] / area, av[1] / area, av[2] / area]
                } else {
                    [0.0; 3]
                };
                let offset = dot(normal, vertices[map[lp[0] as usize] as usize]);
                CellFace {
                    vertices: lp.iter().map(|&k| map[k as usize]).collect(),
                    source: f.src,
                    area: area * 0.5,
                    normal,
                    offset,
                }
            })
            .collect();
        Cell {
            index,
            center,
            radius,
            vertices,
            faces,
        }
    }

    pub fn volume(&self) -> f64 {
        let c = self.center;
        let mut v = 0.0;
        for f in &self.faces {
            let lp: Vec<[f64; 3]> = f
                .vertices
                .iter()
                .map(|&k| sub(self.vertices[k as usize], c))
                .collect();
            let idx: Vec<u32> = (0..lp.len() as u32).collect();
            v += dot(lp[0], area_vector(&lp, &idx));
        }
        v / 6.0
    }

    pub fn area(&self) -> f64 {
        self.faces.iter().map(|f| f.area).sum()
    }

    /// Number of distinct edges.
    pub fn num_edges(&self) -> usize {
        self.faces.iter().map(|f| f.vertices.len()).sum::<usize>() / 2
    }

    /// V − E + F (2 for a valid closed polyhedron).
    pub fn euler_characteristic(&self) -> i64 {
        let mut used = vec![false; self.vertices.len()];
        for f in &self.faces {
            for &k in &f.vertices {
                used[k as usize] = true;
            }
        }
        let v = used.iter().filter(|&&u| u).count() as i64;
        v - self.num_edges() as i64 + self.faces.len() as i64
    }

    /// Number of faces meeting at each vertex.
    pub fn vertex_degrees(&self) -> Vec<u32> {
        let mut d = vec![0u32; self.vertices.len()];
        for f in &self.faces {
            for &k in &f.vertices {
                d[k as usize] += 1;
            }
        }
        d
    }

    /// Whether `x` lies inside the cell (within `tol`, a length).
    pub fn contains(&self, x: [f64; 3], tol: f64) -> bool {
        self.faces
            .iter()
            .filter(|f| f.area > 0.0)
            .all(|f| dot(f.normal, x) - f.offset <= tol)
    }
}

/// Twice the vector area of the polygon `lp` (indices into `v`).
#[inline]
pub(crate) fn area_vector(v: &[[f64; 3]], lp: &[u32]) -> [f64; 3] {
    let v0 = v[lp[0] as usize];
    let mut acc = [0.0; 3];
    for w in lp[1..].windows(2) {
        let c = cross(sub(v[w[0] as usize], v0), sub(v[w[1] as usize], v0));
        acc[0] += c[0];
        acc[1] += c[1];
        acc[2] += c[2];
    }
    acc
}
