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
//! `grid.rs` for how it is scaled):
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

use super::FaceSource;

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

#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// A convex polyhedron plus the scratch buffers needed to clip it. One
/// instance is reused for all cells computed by a thread (no per-cell heap
/// churn once the buffers have grown).
#[derive(Default)]
pub(crate) struct Poly {
    pub verts: Vec<[f64; 3]>,
    pub faces: Vec<FaceRec>,
    pub loops: Vec<u32>,
    /// candidate buffer of the neighbour search (kept here for reuse)
    pub(crate) cands: Vec<super::grid::Cand>,
    pub(crate) keys: Vec<u64>,
    // scratch
    s: Vec<f64>,
    map: Vec<u32>,
    crossings: Vec<(u32, u32, u32)>,
    segs: Vec<(u32, u32)>,
    next: Vec<u32>,
    nverts: Vec<[f64; 3]>,
    nfaces: Vec<FaceRec>,
    nloops: Vec<u32>,
}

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
    }

    #[inline]
    pub fn face_loop(&self, f: &FaceRec) -> &[u32] {
        &self.loops[f.start as usize..(f.start + f.len) as usize]
    }

    /// Largest squared vertex distance from the origin (the sphere centre).
    pub fn max_r2(&self) -> f64 {
        self.verts.iter().map(|v| dot(*v, *v)).fold(0.0, f64::max)
    }

    /// Axis-aligned bounding box of the vertices.
    pub fn aabb(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in &self.verts {
            for a in 0..3 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        (lo, hi)
    }

    /// Keep the half-space `n·v <= rhs`; see the module docs.
    pub fn clip(&mut self, n: [f64; 3], rhs: f64, tol: f64, src: FaceSource) -> Clip {
        let nv = self.verts.len();
        self.s.clear();
        let mut any_out = false;
        let mut any_in = false;
        for v in &self.verts {
            let s = dot(n, *v) - rhs;
            self.s.push(s);
            any_out |= s > tol;
            any_in |= s < -tol;
        }
        if !any_out {
            return Clip::Unchanged;
        }
        if !any_in {
            // Everything is outside or within `tol` of the plane: the cell
            // has (numerically) zero volume.
            return Clip::Empty;
        }
        let Poly {
            verts,
            faces,
            loops,
            s,
            map,
            crossings,
            segs,
            next,
            nverts,
            nfaces,
            nloops,
            ..
        } = self;
        let r = clip_faces(
            &verts[..nv],
            faces,
            loops,
            &s[..nv],
            tol,
            src,
            Work {
                map,
                crossings,
                segs,
                next,
                nverts,
                nfaces,
                nloops,
            },
        );
        if r == Clip::Cut {
            std::mem::swap(&mut self.verts, &mut self.nverts);
            std::mem::swap(&mut self.faces, &mut self.nfaces);
            std::mem::swap(&mut self.loops, &mut self.nloops);
        }
        r
    }
}

/// Output buffers of [`clip_faces`] (separate `&mut` arguments so the
/// optimiser knows they do not alias).
struct Work<'a> {
    map: &'a mut Vec<u32>,
    crossings: &'a mut Vec<(u32, u32, u32)>,
    segs: &'a mut Vec<(u32, u32)>,
    next: &'a mut Vec<u32>,
    nverts: &'a mut Vec<[f64; 3]>,
    nfaces: &'a mut Vec<FaceRec>,
    nloops: &'a mut Vec<u32>,
}

/// The body of [`Poly::clip`] once some vertices are known to be outside.
#[inline(never)]
fn clip_faces(
    verts: &[[f64; 3]],
    faces: &[FaceRec],
    loops: &[u32],
    s: &[f64],
    tol: f64,
    src: FaceSource,
    w: Work<'_>,
) -> Clip {
    let Work {
        map,
        crossings,
        segs,
        next,
        nverts,
        nfaces,
        nloops,
    } = w;
    map.clear();
    nverts.clear();
    let mut kept = 0u32;
    map.extend(s.iter().map(|&sk| {
        if sk <= tol {
            kept += 1;
            kept - 1
        } else {
            u32::MAX
        }
    }));
    nverts.reserve(verts.len() + 16);
    nverts.extend(
        verts
            .iter()
            .zip(s)
            .filter(|&(_, &sk)| sk <= tol)
            .map(|(v, _)| *v),
    );
    nloops.clear();
    nloops.reserve(loops.len() + 32);
    let map = &map[..];
    crossings.clear();
    crossings.resize(verts.len(), (u32::MAX, 0, 0));
    segs.clear();
    nfaces.clear();
    nloops.clear();

    for f in faces {
        let lp = &loops[f.start as usize..(f.start + f.len) as usize];
        let m = lp.len();
        let start = nloops.len();
        // fast paths: face entirely kept / entirely removed
        let nout = lp.iter().filter(|&&v| map[v as usize] == u32::MAX).count();
        if nout == 0 {
            nloops.extend(lp.iter().map(|&v| map[v as usize]));
            nfaces.push(FaceRec {
                start: start as u32,
                len: m as u32,
                src: f.src,
            });
            continue;
        }
        if nout == m {
            continue;
        }
        let k0 = lp
            .iter()
            .position(|&v| map[v as usize] != u32::MAX)
            .unwrap_or(0);
        let mut pending_exit = u32::MAX;
        let mut a = lp[k0] as usize;
        let mut a_out = false;
        for step in 0..m {
            let mut kb = k0 + step + 1;
            if kb >= m {
                kb -= m;
            }
            let b = lp[kb] as usize;
            let b_out = map[b] == u32::MAX;
            if !a_out {
                nloops.push(map[a]);
                if b_out {
                    // exit point
                    let p = if s[a] >= -tol {
                        map[a]
                    } else {
                        let p = crossing(crossings, nverts, verts, s, a, b);
                        nloops.push(p);
                        p
                    };
                    pending_exit = p;
                }
            } else if !b_out {
                // entry point
                let p = if s[b] >= -tol {
                    map[b]
                } else {
                    let p = crossing(crossings, nverts, verts, s, b, a);
                    nloops.push(p);
                    p
                };
                if pending_exit == u32::MAX {
                    return Clip::Failed;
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
        let len = nloops.len() - start;
        if len >= 3 {
            nfaces.push(FaceRec {
                start: start as u32,
                len: len as u32,
                src: f.src,
            });
        } else {
            nloops.truncate(start);
        }
    }

    // Chain the segments into the new face.
    let nseg = segs.len();
    if nseg < 3 {
        return Clip::Failed;
    }
    next.clear();
    next.resize(nverts.len(), u32::MAX);
    for &(from, to) in segs.iter() {
        let slot = &mut next[from as usize];
        if *slot != u32::MAX {
            return Clip::Failed;
        }
        *slot = to;
    }
    let start = nloops.len();
    let first = segs[0].0;
    let mut cur = first;
    let mut count = 0;
    loop {
        nloops.push(cur);
        count += 1;
        cur = next[cur as usize];
        if cur == u32::MAX || count > nseg {
            return Clip::Failed;
        }
        if cur == first {
            break;
        }
    }
    if count != nseg {
        return Clip::Failed;
    }
    nfaces.push(FaceRec {
        start: start as u32,
        len: count as u32,
        src,
    });
    Clip::Cut
}

/// New vertex on edge (inside vertex `a`, outside vertex `b`), shared by the
/// two faces of the edge (same canonical key, same arithmetic).
#[inline]
fn crossing(
    cache: &mut Vec<(u32, u32, u32)>,
    nverts: &mut Vec<[f64; 3]>,
    verts: &[[f64; 3]],
    s: &[f64],
    a: usize,
    b: usize,
) -> u32 {
    // `cache[a]` holds the first crossing created from inside vertex `a`
    // (the usual case: one outside neighbour); further ones are appended
    // after the first `verts.len()` slots and searched linearly.
    let first = cache[a];
    if first.0 == b as u32 {
        return first.1;
    }
    if first.0 != u32::MAX {
        for &(ca, cb, p) in &cache[verts.len()..] {
            if ca as usize == a && cb as usize == b {
                return p;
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
    let id = nverts.len() as u32;
    nverts.push(p);
    if first.0 == u32::MAX {
        cache[a] = (b as u32, id, 0);
    } else {
        cache.push((a as u32, b as u32, id));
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
        let vertices: Vec<[f64; 3]> = p
            .verts
            .iter()
            .map(|v| [v[0] + center[0], v[1] + center[1], v[2] + center[2]])
            .collect();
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
                let offset = dot(normal, vertices[lp[0] as usize]);
                CellFace {
                    vertices: lp.to_vec(),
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

#[cfg(test)]
mod tests {
    use super::*;

    const B: FaceSource = FaceSource::Boundary {
        axis: 0,
        upper: false,
    };

    fn vol(p: &Poly) -> f64 {
        Cell::from_poly(0, [0.0; 3], 0.0, p).volume()
    }

    #[test]
    fn cube_cut_in_half() {
        let mut p = Poly::default();
        p.reset_box([-1.0; 3], [1.0; 3], [B; 6]);
        assert!((vol(&p) - 8.0).abs() < 1e-12);
        assert_eq!(
            p.clip([0.0, 0.0, 1.0], 0.0, 1e-12, FaceSource::Grain(1)),
            Clip::Cut
        );
        assert!((vol(&p) - 4.0).abs() < 1e-12);
        let c = Cell::from_poly(0, [0.0; 3], 0.0, &p);
        assert_eq!(c.faces.len(), 6);
        assert_eq!(c.euler_characteristic(), 2);
        // the new face has outward normal +z
        let f = c
            .faces
            .iter()
            .find(|f| f.source == FaceSource::Grain(1))
            .unwrap();
        assert!((f.normal[2] - 1.0).abs() < 1e-12);
        assert!((f.area - 4.0).abs() < 1e-12);
    }

    #[test]
    fn cut_through_vertices_and_corner() {
        let mut p = Poly::default();
        p.reset_box([-1.0; 3], [1.0; 3], [B; 6]);
        // plane x + y = 0 goes through 4 vertices (on-plane reuse path)
        assert_eq!(
            p.clip([1.0, 1.0, 0.0], 0.0, 1e-12, FaceSource::Grain(1)),
            Clip::Cut
        );
        assert!((vol(&p) - 4.0).abs() < 1e-12);
        let c = Cell::from_poly(0, [0.0; 3], 0.0, &p);
        assert_eq!(c.faces.len(), 5);
        assert_eq!(c.vertices.len(), 6);
        assert_eq!(c.euler_characteristic(), 2);
        // cut off a corner tetrahedron
        assert_eq!(
            p.clip([-1.0, -1.0, -1.0], 2.0, 1e-12, FaceSource::Grain(2)),
            Clip::Cut
        );
        assert!((vol(&p) - (4.0 - 1.0 / 6.0)).abs() < 1e-12);
        assert_eq!(
            p.clip([1.0, 0.0, 0.0], 5.0, 1e-12, FaceSource::Grain(3)),
            Clip::Unchanged
        );
        assert_eq!(
            p.clip([1.0, 0.0, 0.0], -5.0, 1e-12, FaceSource::Grain(3)),
            Clip::Empty
        );
    }
}
