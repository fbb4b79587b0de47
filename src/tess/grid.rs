//! The search grid: the spheres binned into blocks of about [`PER_BLOCK`] spheres (positions
//! wrapped on periodic axes), with the block offsets near a home block sorted by distance.
//! It answers where a block's spheres are stored; the search that cuts cells with them is
//! `search.rs` (as Voro++ keeps `container` and `v_compute` apart).

/// Input of the tessellation. Positions on periodic axes are wrapped into the
/// box; on bounded axes they must lie inside `[lo, hi]`.
#[derive(Clone, Copy, Debug)]
pub struct TessInput<'a> {
    pub positions: &'a [[f64; 3]],
    pub radii: &'a [f64],
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub periodic: [bool; 3],
}

/// Chebyshev radius (in blocks) of the sorted, precomputed offset list.
pub(crate) const K0: i32 = 2;
/// Target mean number of spheres per grid block.
const PER_BLOCK: f64 = 2.0;

pub(crate) struct Grid {
    pub(crate) pos: Vec<[f64; 3]>,
    pub(crate) radii: Vec<f64>,
    pub(crate) periodic: [bool; 3],
    pub(crate) lo: [f64; 3],
    pub(crate) hi: [f64; 3],
    pub(crate) len: [f64; 3],
    pub(crate) glo: [f64; 3],
    pub(crate) bs: [f64; 3],
    pub(crate) nb: [i32; 3],
    pub(crate) start: Vec<u32>,
    /// x, y, z, R² in block order
    pub(crate) pts: Vec<[f64; 4]>,
    pub(crate) ids: Vec<u32>,
    pub(crate) offsets: Vec<([i32; 3], f64)>,
    /// distance covered by phase 1 (lower bound of D for blocks outside it)
    pub(crate) phase1_reach: f64,
    pub(crate) r2max: f64,
}

impl Grid {
    /// `input` must be validated already; positions are wrapped here.
    pub fn new(input: &TessInput) -> Grid {
        let n = input.positions.len();
        let mut pos = Vec::with_capacity(n);
        for p in input.positions {
            let mut q = *p;
            for a in 0..3 {
                if input.periodic[a] {
                    let l = input.hi[a] - input.lo[a];
                    let mut x = input.lo[a] + (q[a] - input.lo[a]).rem_euclid(l);
                    if x >= input.hi[a] || x < input.lo[a] {
                        x = input.lo[a];
                    }
                    q[a] = x;
                }
            }
            pos.push(q);
        }
        let len = [0, 1, 2].map(|a| input.hi[a] - input.lo[a]);
        // grid extent: whole box on periodic axes, particle extent otherwise
        let mut glo = input.lo;
        let mut ghi = input.hi;
        for a in 0..3 {
            if !input.periodic[a] && n > 0 {
                let mn = pos.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
                let mx = pos.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max);
                let pad = 1e-9 * len[a].max(f64::MIN_POSITIVE);
                glo[a] = mn - pad;
                ghi[a] = mx + pad;
            }
        }
        let glen = [0, 1, 2].map(|a| ghi[a] - glo[a]);
        let vol: f64 = glen.iter().product();
        let mut target = (vol * PER_BLOCK / n.max(1) as f64).cbrt();
        let mut nb = [1i32; 3];
        // thin axes clamp to one block, which can inflate the block count in
        // quasi-2D boxes: enlarge the blocks until there are at most ~n/2
        for _ in 0..200 {
            for a in 0..3 {
                let k = (glen[a] / target).floor();
                nb[a] = if k.is_finite() {
                    k.clamp(1.0, 2048.0) as i32
                } else {
                    1
                };
            }
            let total = nb.iter().map(|&k| k as u64).product::<u64>();
            if total <= n as u64 / 2 + 64 {
                break;
            }
            target *= 1.25;
        }
        let bs = [0, 1, 2].map(|a| glen[a] / nb[a] as f64);
        let nblocks = (nb[0] * nb[1] * nb[2]) as usize;
        let block_of = |p: &[f64; 3]| -> usize {
            let mut b = [0i32; 3];
            for a in 0..3 {
                let k = ((p[a] - glo[a]) / bs[a]).floor();
                b[a] = if k.is_finite() {
                    (k as i64).clamp(0, nb[a] as i64 - 1) as i32
                } else {
                    0
                };
            }
            ((b[2] * nb[1] + b[1]) * nb[0] + b[0]) as usize
        };
        let mut count = vec![0u32; nblocks + 1];
        let blk: Vec<usize> = pos.iter().map(block_of).collect();
        for &b in &blk {
            count[b + 1] += 1;
        }
        for k in 0..nblocks {
            count[k + 1] += count[k];
        }
        let start = count.clone();
        let mut fill = count;
        let mut pts = vec![[0.0; 4]; n];
        let mut ids = vec![0u32; n];
        for (i, &b) in blk.iter().enumerate() {
            let k = fill[b] as usize;
            fill[b] += 1;
            let p = pos[i];
            let r = input.radii[i];
            pts[k] = [p[0], p[1], p[2], r * r];
            ids[k] = i as u32;
        }
        let mut offsets = Vec::new();
        for oz in -K0..=K0 {
            for oy in -K0..=K0 {
                for ox in -K0..=K0 {
                    let o = [ox, oy, oz];
                    let mut d2 = 0.0;
                    for a in 0..3 {
                        let g = (o[a].abs() - 1).max(0) as f64 * bs[a];
                        d2 += g * g;
                    }
                    offsets.push((o, d2));
                }
            }
        }
        offsets.sort_by(|a, b| a.1.total_cmp(&b.1));
        let phase1_reach = K0 as f64 * bs[0].min(bs[1]).min(bs[2]);
        let r2max = input.radii.iter().map(|r| r * r).fold(0.0, f64::max);
        Grid {
            pos,
            radii: input.radii.to_vec(),
            periodic: input.periodic,
            lo: input.lo,
            hi: input.hi,
            len,
            glo,
            bs,
            nb,
            start,
            pts,
            ids,
            offsets,
            phase1_reach,
            r2max,
        }
    }

    #[inline]
    pub(crate) fn home(&self, p: [f64; 3]) -> [i32; 3] {
        let mut b = [0i32; 3];
        for a in 0..3 {
            let k = ((p[a] - self.glo[a]) / self.bs[a]).floor();
            b[a] = if k.is_finite() {
                (k as i64).clamp(0, self.nb[a] as i64 - 1) as i32
            } else {
                0
            };
        }
        b
    }

    /// Storage range, position offset and zero-shift flag of the (unwrapped)
    /// block `u`; `None` outside the grid on a bounded axis.
    #[inline]
    pub(crate) fn block(
        &self,
        xi: [f64; 3],
        u: [i32; 3],
    ) -> Option<(usize, usize, [f64; 3], bool)> {
        let mut b = [0i32; 3];
        let mut shift = [0.0; 3];
        for a in 0..3 {
            let n = self.nb[a];
            if u[a] >= 0 && u[a] < n {
                b[a] = u[a];
            } else if self.periodic[a] {
                let q = u[a].div_euclid(n);
                b[a] = u[a] - q * n;
                shift[a] = q as f64 * self.len[a];
            } else {
                return None;
            }
        }
        let zero_shift = shift == [0.0; 3];
        let bi = ((b[2] * self.nb[1] + b[1]) * self.nb[0] + b[0]) as usize;
        let off = [shift[0] - xi[0], shift[1] - xi[1], shift[2] - xi[2]];
        Some((
            self.start[bi] as usize,
            self.start[bi + 1] as usize,
            off,
            zero_shift,
        ))
    }
}
