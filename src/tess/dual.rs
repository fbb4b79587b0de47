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

use super::cell::{Clip, FaceRec, FaceSource, Poly};
use super::vector::{cross, dot, norm, sub};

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
    pub has_copies: bool,
    // scratch
    /// signed plane values of the current cut; `s > tol` marks the vertices
    /// outside (removed) while the cut is applied
    s: Vec<f64>,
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
            self.outl.resize(nt, 0);
        }
        let tris = &self.tris[..nt];
        let s = &mut self.s[..nt];
        // most planes that reach this far still miss the cell: find that out first,
        // without the bookkeeping of a cut
        let mut any_out = false;
        for (sk, tr) in s.iter_mut().zip(tris) {
            *sk = n[0] * tr.v[0] + n[1] * tr.v[1] + n[2] * tr.v[2] - rhs;
            any_out |= *sk > tol;
        }
        if !any_out {
            return Clip::Unchanged;
        }
        let outl = &mut self.outl[..nt];
        let mut nout = 0usize;
        // smallest plane value (some vertex is inside iff it is below -tol)
        let mut smin = f64::INFINITY;
        // largest squared radius of the kept vertices
        let mut kept_r2 = 0.0f64;
        for t in 0..nt {
            let sk = s[t];
            let o = sk > tol;
            outl[nout] = t as u16;
            nout += o as usize;
            smin = if sk < smin { sk } else { smin };
            let r2 = if o { 0.0 } else { tris[t].r2 };
            kept_r2 = if r2 > kept_r2 { r2 } else { kept_r2 };
        }
        if smin >= -tol {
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
            let s = &self.s[..nt];
            let edge = &self.edge[..];
            for &t in &self.outl[..nout] {
                let t = t as usize;
                let tp = tris[t].p;
                for k in 0..3 {
                    let (x, y) = (tp[k], tp[if k == 2 { 0 } else { k + 1 }]);
                    let u = edge[y as usize * cap + x as usize] as usize;
                    if u >= nt || s[u] > tol {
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
        {
            let bnd = &self.bnd[..nb];
            let nxt = &mut self.nxt[..np];
            for &(x, _, _) in bnd {
                nxt[x as usize] = NONE;
            }
            for &(x, y, _) in bnd {
                let slot = &mut nxt[x as usize];
                if *slot != NONE {
                    return Clip::Failed;
                }
                *slot = y;
            }
            let first = bnd[0].0;
            let mut cur = first;
            let mut count = 0;
            loop {
                count += 1;
                let nx = nxt[cur as usize];
                if nx == NONE || count > nb {
                    return Clip::Failed;
                }
                cur = nx;
                if cur == first {
                    break;
                }
            }
            if count != nb {
                return Clip::Failed;
            }
        }
        // commit: overwrite removed vertices by new ones, append the rest,
        // then fill the remaining removed slots from the end
        self.planes.push(src);
        self.has_copies |= copies;
        let mut r2 = kept_r2;
        let nin = nb.min(nout);
        if nb > nout {
            self.tris.resize(nt + nb - nout, Tri::default());
        }
        {
            let tris = &mut self.tris[..];
            let sv = &mut self.s[..nt];
            let outl = &self.outl[..nout];
            let edge = &mut self.edge[..cap * cap];
            let bnd = &self.bnd[..nb];
            let row = np * cap;
            for (b, &(x, y, v)) in bnd.iter().enumerate() {
                let vr2 = dot(v, v);
                if vr2 > r2 {
                    r2 = vr2;
                }
                let id = if b < nin {
                    let slot = outl[b] as usize;
                    sv[slot] = f64::NEG_INFINITY;
                    slot
                } else {
                    nt + b - nin
                };
                tris[id] = Tri {
                    p: [x, y, pn],
                    v,
                    r2: vr2,
                };
                let (x, y) = (x as usize, y as usize);
                edge[x * cap + y] = id as u16;
                edge[y * cap + np] = id as u16;
                edge[row + x] = id as u16;
            }
        }
        if nout > nb {
            // holes outl[nb..nout] (ascending); move live tail vertices in
            let mut end = nt;
            for hi in nb..nout {
                let h = self.outl[hi] as usize;
                while end > h && self.s[end - 1] > tol {
                    end -= 1;
                }
                if end <= h {
                    break;
                }
                end -= 1;
                self.tris[h] = self.tris[end];
                self.s[end] = f64::INFINITY;
                self.s[h] = f64::NEG_INFINITY;
                self.link(h);
            }
            // strip any remaining dead tail entries
            while end > 0 && self.s[end - 1] > tol {
                end -= 1;
            }
            self.tris.truncate(end);
        }
        self.rmax2 = r2;
        Clip::Cut
    }

    /// Raw face measures straight from the dual representation, for a cell
    /// without copied vertices: the faces, their vertex loops and all
    /// arithmetic are exactly those of [`Dual::write_poly`] followed by the
    /// face-loop formulas (same order, same operations), so the results are
    /// bitwise identical. Per face: `(edge count, source, area)`, pushed to
    /// `faces`; per face edge (in loop order): its length, pushed to
    /// `edge_len`. Returns `Some([6·volume, area, Σ edge length])`, or `None`
    /// (nothing usable pushed) when the cell has copies or a face walk does
    /// not close (then use [`Dual::write_poly`]).
    pub fn measure(
        &mut self,
        faces: &mut Vec<(u32, FaceSource, f64)>,
        edge_len: &mut Vec<f64>,
    ) -> Option<[f64; 3]> {
        if self.has_copies {
            return None;
        }
        let nt = self.tris.len();
        let cap = self.cap;
        let np = self.planes.len();
        let mut seen = std::mem::take(&mut self.seen);
        seen.clear();
        seen.resize(np, false);
        let tris = &self.tris[..nt];
        let edge = &self.edge[..];
        let planes = &self.planes[..np];
        // without copies every vertex is on exactly 3 faces: 3·nt face edges
        edge_len.clear();
        edge_len.resize(3 * nt, 0.0);
        let el = &mut edge_len[..];
        let mut ne = 0usize;
        let mut volume = 0.0;
        let mut area = 0.0;
        let mut edge_sum = 0.0;
        let mut ok = true;
        'all: for t in 0..nt {
            for k in 0..3 {
                let a = tris[t].p[k] as usize;
                if seen[a] {
                    continue;
                }
                seen[a] = true;
                let e0 = ne;
                let sum0 = edge_sum;
                let tp = tris[t].p;
                // the plane before `a` in the triple
                let mut c = tp[if k == 0 { 2 } else { k - 1 }] as usize;
                let row = &edge[a * cap..a * cap + cap];
                let v0 = tris[t].v;
                let mut prev = v0;
                // prev − v0
                let mut dp = [0.0f64; 3];
                let mut acc = [0.0f64; 3];
                let mut m = 1usize;
                let mut cur = row[c] as usize;
                while cur != t {
                    if cur >= nt || m >= nt || ne + 1 >= el.len() {
                        ok = false;
                        break 'all;
                    }
                    let tr = &tris[cur];
                    let tp = tr.p;
                    // `cur` holds a → c; the plane before `a` is the third one
                    c ^= (tp[0] ^ tp[1] ^ tp[2]) as usize ^ a;
                    if c >= cap {
                        ok = false;
                        break 'all;
                    }
                    let v = tr.v;
                    let l = norm(sub(v, prev));
                    el[ne] = l;
                    ne += 1;
                    edge_sum += l;
                    let d = sub(v, v0);
                    if m >= 2 {
                        let cr = cross(dp, d);
                        acc[0] += cr[0];
                        acc[1] += cr[1];
                        acc[2] += cr[2];
                    }
                    dp = d;
                    prev = v;
                    m += 1;
                    cur = row[c] as usize;
                }
                if m >= 3 {
                    let l = norm(sub(v0, prev));
                    el[ne] = l;
                    ne += 1;
                    edge_sum += l;
                    volume += dot(v0, acc);
                    let fa = 0.5 * norm(acc);
                    area += fa;
                    faces.push((m as u32, planes[a], fa));
                } else {
                    ne = e0;
                    edge_sum = sum0;
                }
            }
        }
        edge_len.truncate(ne);
        self.seen = seen;
        if ok {
            Some([volume, area, edge_sum])
        } else {
            faces.clear();
            edge_len.clear();
            None
        }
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
