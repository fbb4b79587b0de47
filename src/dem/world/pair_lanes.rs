//! The pair loop's fast path: one block's pairs, the touching ones evaluated [`LANES`] at a
//! time by [`contact_lanes`], for frictional scenes with the energy ledger off.
//!
//! A block is walked in chunks of [`CHUNK`] listed pairs, each in four passes: a branch-free
//! screen that keeps the touching pairs (and forgets the springs of pairs that opened), a
//! gather of their inputs into lanes, the lane-wise law on every full batch of lanes, and a
//! scalar pass that adds those results into the block's slots in pair order, row sums flushed
//! where the row changes. A chunk's last, partial batch is filled by the next chunk's contacts.
//! The sums are thus done in the order of the scalar loop, so forces, springs and trajectories
//! are bitwise those of the scalar path.

use super::forces::{ChunkStats, PairContext};
use super::kinds::ParamSource;
use crate::dem::contact_lanes::{LANES, LaneOut, PairLanes, contact_lanes};
use crate::dem::neighbor::{NO_SHIFT, Pair};
use glam::DVec3;

/// What one block's fast path reads: the spheres' state (the scalar loop's context), the pair
/// list and each pair's slot for j, and the contact constants.
pub(super) struct LaneInputs<'a> {
    pub ctx: &'a PairContext<'a>,
    pub pairs: &'a [Pair],
    pub local_j: &'a [u32],
    pub params: ParamSource<'a>,
    /// Whether each contact's force is stored for readers of the state (`pf`).
    pub store: bool,
}

/// What one block's fast path writes: its slots, and its pairs' force, touch flag and spring
/// (indexed from the block's first pair).
pub(super) struct LaneOutputs<'a> {
    pub acc: &'a mut [[DVec3; 2]],
    pub pf: &'a mut [DVec3],
    pub touch: &'a mut [u8],
    pub spr: &'a mut [DVec3],
}

/// Pairs screened at a time.
const CHUNK: usize = 64;
/// The contact ring: a chunk's contacts, and up to `LANES - 1` held over from the chunks before
/// (a power of two, so that a masked index needs no bounds check).
const RING: usize = 128;
const BATCHES: usize = RING / LANES;
const _: () = assert!(
    RING.is_power_of_two()
        && RING >= CHUNK + LANES - 1
        && RING.is_multiple_of(LANES)
        && BATCHES.is_power_of_two()
);

/// The running row sum and the block's statistics, carried across chunks.
struct Adder {
    /// Slot of the row being summed (the block's scratch slot before the first contact).
    slot: usize,
    row: u32,
    fi: DVec3,
    ti: DVec3,
    st: ChunkStats,
}

impl Adder {
    /// Adds the ring's contacts `from..to` (running counts) in the scalar loop's order. The
    /// row sum goes into its slot where the row changes; elsewhere +0 is added, which leaves a
    /// slot bitwise as it is (a slot starts at +0 and sums never make −0 from it), so the loop
    /// needs no branch.
    #[inline(always)]
    fn add(
        &mut self,
        out: &mut LaneOutputs,
        (first_row, k0): (usize, usize),
        c: &Contacts,
        (from, to): (usize, usize),
        store: bool,
    ) {
        for n in from..to {
            let m = n & (RING - 1);
            let (res, l) = (&c.results[m / LANES], m % LANES);
            let row = c.row[m];
            let change = row != self.row;
            out.acc[self.slot][0] += kept(self.fi, change);
            out.acc[self.slot][1] += kept(self.ti, change);
            let (base_f, base_t) = (kept(self.fi, !change), kept(self.ti, !change));
            self.row = row;
            self.slot = row as usize - first_row;
            let f = res.f.lane(l);
            let overlap = res.overlap.0[l];
            let b = &c.lanes[m / LANES];
            let r_min = b.ri.0[l].min(b.rj.0[l]);
            if overlap > self.st.max_ratio * r_min {
                self.st.max_ratio = overlap / r_min;
                self.st.worst_pair = c.g[m] as usize;
            }
            self.fi = base_f + f;
            self.ti = base_t + res.ti.lane(l);
            let (lj, k) = (c.lj[m] as usize, c.g[m] as usize - k0);
            out.acc[lj][0] -= f;
            out.acc[lj][1] += res.tj.lane(l);
            if store {
                out.pf[k] = f;
            }
            out.spr[k] = res.spring.lane(l);
        }
        self.st.contacts += to - from;
    }
}

/// `v` where `keep`, else +0, by a bit mask: the compiler would turn a select of vectors
/// into a branch, and whether a contact starts a new row is as unpredictable as a coin.
#[inline(always)]
fn kept(v: DVec3, keep: bool) -> DVec3 {
    let m = (keep as u64).wrapping_neg();
    let f = |x: f64| f64::from_bits(x.to_bits() & m);
    DVec3::new(f(v.x), f(v.y), f(v.z))
}

/// The block's touching pairs, in list order, on a ring indexed by their running count: where
/// each sits, and their lanes. Contacts are evaluated a whole batch of lanes at a time, so a
/// chunk's last, partial batch waits for the next chunk's contacts (only the block's last
/// batch runs partly filled).
struct Contacts {
    g: [u32; RING],
    row: [u32; RING],
    lj: [u32; RING],
    /// The chunk's pairs that touched at the last evaluation and no longer do.
    opened: [u32; CHUNK],
    lanes: [PairLanes; BATCHES],
    results: [LaneOut; BATCHES],
}

/// One block: its pairs `g_lo..g_hi` of the list, its first row `a` (its first own slot).
///
/// A build for a generic x86-64 CPU (the portable binary) still runs the loop with 256-bit
/// vectors where the CPU has AVX2. The same operations in the same order give the same bits:
/// Rust never fuses a multiply and an add.
pub(super) fn block_lanes(
    inp: &LaneInputs,
    out: &mut LaneOutputs,
    a: usize,
    range: (usize, usize),
) -> ChunkStats {
    #[cfg(all(target_arch = "x86_64", not(target_feature = "avx2")))]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { block_lanes_avx2(inp, out, a, range) };
    }
    block_lanes_here(inp, out, a, range)
}

/// The instruction set the lane loop runs with in this process, for benchmark figures.
pub fn lane_instructions() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "a build with AVX-512F enabled"
    } else if cfg!(target_feature = "avx2") {
        "a build with AVX2 enabled"
    } else if avx2_at_run_time() {
        "AVX2, found at run time"
    } else if cfg!(target_arch = "x86_64") {
        "x86-64 without AVX2"
    } else {
        "the build target's"
    }
}

fn avx2_at_run_time() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// [`block_lanes`] compiled for AVX2.
#[cfg(all(target_arch = "x86_64", not(target_feature = "avx2")))]
#[target_feature(enable = "avx2")]
fn block_lanes_avx2(
    inp: &LaneInputs,
    out: &mut LaneOutputs,
    a: usize,
    range: (usize, usize),
) -> ChunkStats {
    block_lanes_here(inp, out, a, range)
}

/// [`block_lanes`] compiled for the build's target.
#[inline(always)]
fn block_lanes_here(
    inp: &LaneInputs,
    out: &mut LaneOutputs,
    a: usize,
    (g_lo, g_hi): (usize, usize),
) -> ChunkStats {
    out.acc.fill([DVec3::ZERO; 2]);
    let k0 = g_lo;
    if g_lo == g_hi {
        return ChunkStats::default();
    }
    // The scratch slot: the block's first own slot, which receives only +0 through it.
    let mut adder = Adder {
        slot: 0,
        row: u32::MAX,
        fi: DVec3::ZERO,
        ti: DVec3::ZERO,
        st: ChunkStats::default(),
    };
    let mut c = Contacts {
        g: [0; RING],
        row: [0; RING],
        lj: [0; RING],
        opened: [0; CHUNK],
        lanes: [PairLanes::default(); BATCHES],
        results: [LaneOut::default(); BATCHES],
    };
    // Running counts of contacts found, and of contacts evaluated and added.
    let (mut n, mut done) = (0usize, 0usize);
    let mut g0 = g_lo;
    while g0 < g_hi {
        let g1 = (g0 + CHUNK).min(g_hi);
        // Screen: keep the touching pairs, and note the pairs that opened, without a branch
        // (whether a pair touched before is as unpredictable as whether it touches now). Each
        // pair's offset is written into the next free lane, which only a touching pair keeps.
        let (found, mut opened) = (n, 0);
        let touch = &mut out.touch[g0 - k0..g1 - k0];
        for ((g, pair), t) in (g0..g1).zip(&inp.pairs[g0..g1]).zip(touch) {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let near = inp.ctx.pos[j] - inp.ctx.pos[i];
            let d = if pair.image == NO_SHIFT {
                near
            } else {
                near + inp.ctx.shifts[pair.image as usize]
            };
            let rsum = inp.ctx.radius[i] + inp.ctx.radius[j];
            let dist2 = d.length_squared();
            let touching = dist2 < rsum * rsum;
            c.opened[opened & (CHUNK - 1)] = (g - k0) as u32;
            opened += ((*t != 0) & !touching) as usize;
            *t = touching as u8;
            let m = n & (RING - 1);
            let (b, l) = (&mut c.lanes[m / LANES], m % LANES);
            c.g[m] = g as u32;
            b.d.set_lane(l, d);
            b.dist2.0[l] = dist2;
            n += touching as usize;
        }
        // An open contact forgets its tangential history.
        for &k in &c.opened[..opened] {
            out.spr[k as usize] = DVec3::ZERO;
        }
        // Gather the new contacts' other inputs into their lanes.
        for q in found..n {
            let m = q & (RING - 1);
            let (b, l) = (&mut c.lanes[m / LANES], m % LANES);
            let g = c.g[m] as usize;
            let pair = inp.pairs[g];
            let (i, j) = (pair.i as usize, pair.j as usize);
            c.row[m] = pair.i;
            c.lj[m] = inp.local_j[g];
            b.ri.0[l] = inp.ctx.radius[i];
            b.rj.0[l] = inp.ctx.radius[j];
            b.vi.set_lane(l, inp.ctx.vel[i]);
            b.vj.set_lane(l, inp.ctx.vel[j]);
            b.wi.set_lane(l, inp.ctx.omega[i]);
            b.wj.set_lane(l, inp.ctx.omega[j]);
            b.spring.set_lane(l, out.spr[g - k0]);
            let p = inp.params.get(i, j, g);
            b.kn.0[l] = p.kn;
            b.kt.0[l] = p.kt;
            b.eta_n.0[l] = p.eta_n;
            b.eta_t.0[l] = p.eta_t;
            b.mu.0[l] = p.mu;
        }
        // Evaluate and add the full batches; the block's last pairs end the last batch.
        let ready = if g1 == g_hi { n } else { n - n % LANES };
        evaluate(&mut c, (done, ready), inp.ctx.dt);
        adder.add(out, (a, k0), &c, (done, ready), inp.store);
        done = ready;
        g0 = g1;
    }
    // The last row's sum.
    out.acc[adder.slot][0] += adder.fi;
    out.acc[adder.slot][1] += adder.ti;
    adder.st
}

/// The contact law on the batches that hold the ring's contacts `from..to` (`from` starts a
/// batch). Lanes past `to` hold a mix of stale inputs or zeros: evaluated, never added.
#[inline(always)]
fn evaluate(c: &mut Contacts, (from, to): (usize, usize), dt: f64) {
    for b in (from / LANES)..to.div_ceil(LANES) {
        let k = b & (BATCHES - 1);
        c.results[k] = contact_lanes(&c.lanes[k], dt);
    }
}
