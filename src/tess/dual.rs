//! Dual ("triangle") representation of a convex cell, used while cutting.
//!
//! Every vertex of the cell is stored as the triple of planes that meet there
//! (counter-clockwise seen from outside), with its position. A directed-edge
//! table maps a plane pair `(a, b)` to the vertex that has `a → b` in its
//! triple, which is the vertex adjacent across the cell edge on planes `a`
//! and `b`. A cut removes the vertices outside the plane and replaces every
//! boundary edge (removed vertex, kept vertex) of the removed region by one
//! new vertex; nothing else is touched. Vertices within the tolerance of the
//! plane are kept, and a new vertex next to such a vertex is an exact copy of
//! it (the same "reuse" rule as [`super::cell::Poly::clip`]); copies are merged
//! again when the cell is converted to face loops, so 4-valent vertices of
//! exact lattices come out as single vertices.

use super::FaceSource;
use super::cell::{Clip, FaceRec, Poly, dot};

#[derive(Clone, Copy, Default)]
struct Tri {
    p: [u16; 3],
    v: [f64; 3],
    /// squared distance of `v` from the origin
    r2: f64,
}

#[derive(Default)]
pub(crate) struct Dual {
    planes: Vec<FaceSource>,
    tris: Vec<Tri>,
    /// `edge[a * cap + b]` = vertex with the directed edge `a → b`
    edge: Vec<u16>,
    cap: usize,
    /// largest squared vertex distance from the origin
    pub rmax2: f64,
    /// whether a cut reused an on-plane vertex (exact copies exist that
    /// [`Dual::write_poly`] must merge)
    has_copies: bool,
    // scratch
    s: Vec<f64>,
    out: Vec<bool>,
    /// indices of the vertices outside the current plane (ascending)
    outl: Vec<u16>,
    /// boundary edges: (x, y, new vertex position)
    bnd: Vec<(u16, u16, [f64; 3])>,
    /// successor along the new face, by plane
    nxt: Vec<u16>,
    rep: Vec<u32>,
    seen: Vec<bool>,
}

const NONE: u16 = u16::MAX;

impl Dual {
    /// Reset to the box `[lo, hi]` with the face sources in the order
    /// -x, +x, -y, +y, -z, +z.
    pub fn reset_box(&mut self, lo: [f64; 3], hi: [f64; 3], src: [FaceSource; 6]) {
        self.planes.clear();
        self.planes.extend_from_slice(&src);
        if self.cap < 64 {
            self.cap = 64;
            self.edge = vec![NONE; 64 * 64];
        }
        self.tris.clear();
        self.has_copies = false;
        let mut r2 = 0.0f64;
        for k in 0..8u16 {
            let (sx, sy, sz) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
            let v = [
                if sx == 0 { lo[0] } else { hi[0] },
                if sy == 0 { lo[1] } else { hi[1] },
                if sz == 0 { lo[2] } else { hi[2] },
            ];
            let (x, y, z) = (sx, 2 + sy, 4 + sz);
            // (x, y, z) is counter-clockwise iff the outward normals have a
            // positive determinant: sign = sx·sy·sz with ± for upper/lower
            let pos = (sx + sy + sz) % 2 == 1;
            let p = if pos { [x, y, z] } else { [x, z, y] };
            let vr2 = dot(v, v);
            r2 = r2.max(vr2);
            self.tris.push(Tri { p, v, r2: vr2 });
        }
        for t in 0..8 {
            self.link(t);
        }
        self.rmax2 = r2;
    }

    #[inline]
    fn link(&mut self, t: usize) {
        let p = self.tris[t].p;
        let cap = self.cap;
        for k in 0..3 {
            let (a, b) = (p[k] as usize, p[(k + 1) % 3] as usize);
            self.edge[a * cap + b] = t as u16;
        }
    }

    fn grow(&mut self, need: usize) {
        let mut cap = self.cap.max(64);
        while cap < need {
            cap *= 2;
        }
        self.cap = cap;
        self.edge.clear();
        self.edge.resize(cap * cap, NONE);
        for t in 0..self.tris.len() {
            self.link(t);
        }
    }

    /// Axis-aligned bounding box of the vertices.
    pub fn aabb(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &self.tris {
            for a in 0..3 {
                lo[a] = lo[a].min(t.v[a]);
                hi[a] = hi[a].max(t.v[a]);
            }
        }
        (lo, hi)
    }

    /// Keep the half-space `n·v <= rhs` (same classification as
    /// [`Poly::clip`]). On [`Clip::Failed`] the cell is unchanged.
    pub fn clip(&mut self, n: [f64; 3], rhs: f64, tol: f64, src: FaceSource) -> Clip {
        let nt = self.tris.len();
        if self.s.len() < nt {
            self.s.resize(nt, 0.0);
            self.out.resize(nt, false);
            self.outl.resize(nt, 0);
        }
        let tris = &self.tris[..nt];
        let s = &mut self.s[..nt];
        let out = &mut self.out[..nt];
        let outl = &mut self.outl[..nt];
        let mut nout = 0usize;
        let mut any_in = false;
        // largest squared radius of the kept vertices
        let mut kept_r2 = 0.0f64;
        for t in 0..nt {
            let tr = &tris[t];
            let sk = n[0] * tr.v[0] + n[1] * tr.v[1] + n[2] * tr.v[2] - rhs;
            s[t] = sk;
            let o = sk > tol;
            out[t] = o;
            outl[nout] = t as u16;
            nout += o as usize;
            any_in |= sk < -tol;
            let r2 = if o { 0.0 } else { tr.r2 };
            kept_r2 = if r2 > kept_r2 { r2 } else { kept_r2 };
        }
        if nout == 0 {
            return Clip::Unchanged;
        }
        if !any_in {
            return Clip::Empty;
        }
        self.cut(tol, src, nout, kept_r2)
    }

    #[inline(never)]
    fn cut(&mut self, tol: f64, src: FaceSource, nout: usize, kept_r2: f64) -> Clip {
        let np = self.planes.len();
        if np + 1 >= self.cap {
            if np + 1 >= NONE as usize {
                return Clip::Failed;
            }
            self.grow(np + 2);
        }
        let cap = self.cap;
        let pn = np as u16;
        let nt = self.tris.len();
        if self.bnd.len() < 3 * nout {
            self.bnd.resize(3 * nout, (0, 0, [0.0; 3]));
        }
        let mut nb = 0usize;
        let mut copies = false;
        {
            let bnd = &mut self.bnd[..3 * nout];
            let tris = &self.tris[..nt];
            let out = &self.out[..nt];
            let s = &self.s[..nt];
            let edge = &self.edge[..];
            for &t in &self.outl[..nout] {
                let t = t as usize;
                let tp = tris[t].p;
                for k in 0..3 {
                    let (x, y) = (tp[k], tp[if k == 2 { 0 } else { k + 1 }]);
                    let u = edge[y as usize * cap + x as usize] as usize;
                    if u >= nt || out[u] {
                        continue;
                    }
                    let su = s[u];
                    let vu = tris[u].v;
                    let v = if su >= -tol {
                        copies = true;
                        vu
                    } else {
                        let st = s[t];
                        let vt = tris[t].v;
                        let w = su / (su - st);
                        [
                            vu[0] + w * (vt[0] - vu[0]),
                            vu[1] + w * (vt[1] - vu[1]),
                            vu[2] + w * (vt[2] - vu[2]),
                        ]
                    };
                    bnd[nb] = (x, y, v);
                    nb += 1;
                }
            }
        }
        // the boundary edges x → y must form one cycle
        if nb < 3 {
            return Clip::Failed;
        }
        if self.nxt.len() < np {
            self.nxt.resize(np, NONE);
        }
        for &(x, _, _) in &self.bnd[..nb] {
            self.nxt[x as usize] = NONE;
        }
        let mut ok = true;
        for &(x, y, _) in &self.bnd[..nb] {
            let slot = &mut self.nxt[x as usize];
            if *slot != NONE {
                ok = false;
                break;
            }
            *slot = y;
        }
        if ok {
            let first = self.bnd[0].0;
            let mut cur = first;
            let mut count = 0;
            loop {
                count += 1;
                let nx = self.nxt[cur as usize];
                if nx == NONE || count > nb {
                    ok = false;
                    break;
                }
                cur = nx;
                if cur == first {
                    break;
                }
            }
            ok &= count == nb;
        }
        if !ok {
            return Clip::Failed;
        }
        // commit: overwrite removed vertices by new ones, append the rest,
        // then fill the remaining removed slots from the end
        self.planes.push(src);
        self.has_copies |= copies;
        let mut r2 = kept_r2;
        for b in 0..nb {
            let (x, y, v) = self.bnd[b];
            let vr2 = dot(v, v);
            r2 = r2.max(vr2);
            let tri = Tri {
                p: [x, y, pn],
                v,
                r2: vr2,
            };
            let id = if b < nout {
                let slot = self.outl[b] as usize;
                self.tris[slot] = tri;
                self.out[slot] = false;
                slot
            } else {
                self.tris.push(tri);
                self.tris.len() - 1
            };
            self.edge[x as usize * cap + y as usize] = id as u16;
            self.edge[y as usize * cap + np] = id as u16;
            self.edge[np * cap + x as usize] = id as u16;
        }
        if nout > nb {
            // holes outl[nb..nout] (ascending); move live tail vertices in
            let mut end = nt;
            for hi in nb..nout {
                let h = self.outl[hi] as usize;
                while end > h && self.out[end - 1] {
                    end -= 1;
                }
                if end <= h {
                    break;
                }
                end -= 1;
                self.tris[h] = self.tris[end];
                self.out[end] = true;
                self.out[h] = false;
                self.link(h);
            }
            // strip any remaining dead tail entries
            while end > 0 && self.out[end - 1] {
                end -= 1;
            }
            self.tris.truncate(end);
        }
        self.rmax2 = r2;
        Clip::Cut
    }

    /// Convert to face loops in `poly` (merging copied vertices).
    pub fn write_poly(&mut self, poly: &mut Poly) {
        let nt = self.tris.len();
        let cap = self.cap;
        // union-find over zero-length edges
        let mut rep = std::mem::take(&mut self.rep);
        rep.clear();
        let merge = self.has_copies;
        if merge {
            rep.extend(0..nt as u32);
        }
        fn find(rep: &mut [u32], mut a: u32) -> u32 {
            while rep[a as usize] != a {
                let p = rep[rep[a as usize] as usize];
                rep[a as usize] = p;
                a = p;
            }
            a
        }
        for t in 0..if merge { nt } else { 0 } {
            let tp = self.tris[t].p;
            for k in 0..3 {
                let (x, y) = (tp[k], tp[(k + 1) % 3]);
                let u = self.edge[y as usize * cap + x as usize] as usize;
                if u > t && self.tris[u].v == self.tris[t].v {
                    let (a, b) = (find(&mut rep, t as u32), find(&mut rep, u as u32));
                    if a != b {
                        rep[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
        poly.verts.clear();
        poly.verts.extend(self.tris.iter().map(|t| t.v));
        poly.faces.clear();
        poly.loops.clear();
        let np = self.planes.len();
        let mut seen = std::mem::take(&mut self.seen);
        seen.clear();
        seen.resize(np, false);
        for t in 0..nt {
            for k in 0..3 {
                let a = self.tris[t].p[k] as usize;
                if seen[a] {
                    continue;
                }
                seen[a] = true;
                let start = poly.loops.len();
                let mut cur = t;
                let mut guard = 0;
                loop {
                    let tp = self.tris[cur].p;
                    // the plane before `a` in the triple
                    let c = if tp[0] as usize == a {
                        tp[2]
                    } else if tp[1] as usize == a {
                        tp[0]
                    } else {
                        tp[1]
                    } as usize;
                    let r = if merge {
                        find(&mut rep, cur as u32)
                    } else {
                        cur as u32
                    };
                    if poly.loops.len() == start || *poly.loops.last().unwrap() != r {
                        poly.loops.push(r);
                    }
                    cur = self.edge[a * cap + c] as usize;
                    guard += 1;
                    if cur == t || guard > nt {
                        break;
                    }
                }
                while poly.loops.len() > start + 1
                    && poly.loops[start] == *poly.loops.last().unwrap()
                {
                    poly.loops.pop();
                }
                let len = poly.loops.len() - start;
                if len >= 3 {
                    poly.faces.push(FaceRec {
                        start: start as u32,
                        len: len as u32,
                        src: self.planes[a],
                    });
                } else {
                    poly.loops.truncate(start);
                }
            }
        }
        self.rep = rep;
        self.seen = seen;
    }
}
