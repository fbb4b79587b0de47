//! Forces: the pair loop (the contact law of [`crate::dem::contact`] on every neighbour pair),
//! the gather of each sphere's forces, and the grain–plane walls.
//!
//! The pair list is cut into blocks ([`PairBlocks`]) that scatter into their own accumulator
//! slots, so the parallel loop writes nothing shared; each sphere then sums its slots in
//! ascending block order, so the forces are bitwise the same whatever the thread count.

use super::integrate::Ahead;
use super::kinds::ParamSource;
use super::pair_lanes::{LaneInputs, LaneOutputs, block_lanes};
use super::{PairKernel, World};
use crate::dem::blocks::{MERGE_CHUNK, PairBlocks};
use crate::dem::contact::{
    ContactForce, PairParams, contact_arm, contact_force, normal_elastic_force, pair_params,
    tangential_elastic_energy,
};
use crate::dem::ledger::LedgerPair;
use crate::dem::neighbor::{NO_SHIFT, Pair};
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// Per-pair output of the force stage, gathered per grain afterwards.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairOut {
    /// Force on i (j gets −f).
    pub f: DVec3,
    /// Torques on i and j.
    pub ti: DVec3,
    pub tj: DVec3,
}

/// What the force stage measured over some pairs.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ChunkStats {
    /// Deepest overlap relative to the smaller radius, and the pair where it is.
    pub max_ratio: f64,
    pub worst_pair: usize,
    /// Number of touching pairs.
    pub contacts: usize,
    /// Σ F_n over them (summed only while the energy ledger is on).
    pub normal_sum: f64,
}

impl ChunkStats {
    /// Associative and commutative (ties go to the lower pair index), so a parallel reduce
    /// gives the same result whatever the thread count.
    fn merge(a: ChunkStats, b: ChunkStats) -> ChunkStats {
        let (max_ratio, worst_pair) = match a.max_ratio.total_cmp(&b.max_ratio) {
            std::cmp::Ordering::Greater => (a.max_ratio, a.worst_pair),
            std::cmp::Ordering::Less => (b.max_ratio, b.worst_pair),
            std::cmp::Ordering::Equal => (a.max_ratio, a.worst_pair.min(b.worst_pair)),
        };
        ChunkStats {
            max_ratio,
            worst_pair,
            contacts: a.contacts + b.contacts,
            normal_sum: a.normal_sum + b.normal_sum,
        }
    }
}

impl World {
    /// The force stage alone (pairs, planes, gather, plate totals), for tests and tools: it also
    /// advances tangential springs by one step of the current velocities.
    pub fn evaluate_forces(&mut self) {
        self.force_stage(false);
    }

    /// The force stage: pair forces, their gather per sphere (with the grains' second half kick
    /// when `kick`), then the walls (plane forces, plate totals).
    pub(super) fn force_stage(&mut self, kick: bool) -> ChunkStats {
        self.force_stage_quiet(kick, false)
    }

    /// [`force_stage`](Self::force_stage); with `quiet` (another step follows at once, and
    /// nothing reads this one's state), the pairs' forces are not stored and the gather may
    /// give the grains the next step's first half kick and drift (see `integrate.rs`).
    pub(super) fn force_stage_quiet(&mut self, kick: bool, quiet: bool) -> ChunkStats {
        self.fit_workspace();
        let t0 = Instant::now();
        let store = !quiet;
        let stats = match self.ledger.as_ref().map(|l| l.threshold) {
            None => self.pair_forces::<false>(0.0, store),
            Some(threshold) => self.pair_forces::<true>(threshold, true),
        };
        if let Some(l) = self.ledger.as_mut()
            && stats.contacts > 0
        {
            l.threshold = stats.normal_sum / stats.contacts as f64;
        }
        self.last_contacts = stats.contacts;
        let t1 = Instant::now();
        self.stage_times.pairs += t1 - t0;
        let assumed = (kick
            && quiet
            && self.ledger.is_none()
            && self.ws.carry.is_current(&self.nlist, self.pos.len()))
        .then(|| self.carried_ahead());
        self.ws.ahead = self
            .gather_forces(kick, assumed)
            .zip(assumed)
            .map(|(worst, carried)| Ahead { worst, carried });
        self.wall_forces();
        self.stage_times.merge += t1.elapsed();
        stats
    }

    /// Pair forces, each block scattering into its own slots (the workspace must fit the list,
    /// see [`World::fit_workspace`]): records each pair's force and contact, advances the
    /// springs, and returns the deepest overlap and the number of contacts. With `LEDGER`, each
    /// contact's force is also recorded for the energy ledger (strong: F_n > `threshold`).
    pub(super) fn pair_forces<const LEDGER: bool>(
        &mut self,
        threshold: f64,
        store: bool,
    ) -> ChunkStats {
        let ctx = PairContext {
            shifts: &self.nlist.shifts,
            pos: &self.pos,
            vel: &self.vel,
            omega: &self.omega,
            radius: &self.radius,
            dt: self.dt,
        };
        let pairs = &self.nlist.pairs;
        let rows = &self.nlist.row_start;
        let params = self.ws.params.source();
        let plan = &self.ws.blocks;
        let local_j = &plan.local_j;
        let lanes =
            (!LEDGER && self.tangential && self.kernel == PairKernel::Lanes).then(|| LaneInputs {
                ctx: &ctx,
                pairs,
                local_j,
                params,
                store,
            });
        let all = BlockSpan {
            blocks: 0..plan.blocks(),
            acc: &mut self.ws.acc,
            pf: &mut self.ws.pair_f,
            touch: &mut self.ws.pair_touch,
            spr: self.tangential.then_some(&mut self.springs[..]),
            rec: LEDGER.then_some(&mut self.ws.ledger_pairs[..]),
        };
        all.run(plan, rows, &|b, v: BlockSpan| {
            let (a, e) = plan.rows(b);
            let k0 = rows[a] as usize;
            let BlockSpan {
                acc,
                pf,
                touch,
                mut spr,
                mut rec,
                ..
            } = v;
            if let (Some(inp), Some(spr)) = (lanes.as_ref(), spr.as_deref_mut()) {
                let mut out = LaneOutputs {
                    acc,
                    pf,
                    touch,
                    spr,
                };
                return block_lanes(inp, &mut out, a, (k0, rows[e] as usize));
            }
            acc.fill([DVec3::ZERO; 2]);
            let mut st = ChunkStats::default();
            // Row by row: grain i's state is loaded once and its own sum kept in registers.
            for i in a..e {
                let (r0, r1) = (rows[i] as usize, rows[i + 1] as usize);
                if r0 == r1 {
                    continue;
                }
                let me = ctx.side(i);
                let (mut fi, mut ti) = (DVec3::ZERO, DVec3::ZERO);
                for g in r0..r1 {
                    let k = g - k0;
                    let pair = pairs[g];
                    let spring = spr.as_deref_mut().map(|s| &mut s[k]);
                    let record = rec.as_deref_mut().map(|r| (&mut r[k], threshold));
                    match ctx.eval::<LEDGER>(
                        &me,
                        pair,
                        &params,
                        spring,
                        touch[k] != 0,
                        g,
                        record,
                        &mut st,
                    ) {
                        Some(o) => {
                            let lj = local_j[g] as usize;
                            fi += o.f;
                            ti += o.ti;
                            acc[lj][0] -= o.f;
                            acc[lj][1] += o.tj;
                            if store {
                                pf[k] = o.f;
                            }
                            touch[k] = 1;
                        }
                        None => touch[k] = 0,
                    }
                }
                acc[i - a][0] += fi;
                acc[i - a][1] += ti;
            }
            st
        })
    }

    /// Each sphere sums its slots in ascending block order, whatever the threads. With `kick`,
    /// the grains' second half kick is applied as each grain's force is merged; with
    /// `ahead` too (the plate's assumed displacement), the next step's first half kick and
    /// drift follow, the grains' displacement measure is returned, and the grains' forces and
    /// torques are not stored (the next step's merge is the first to need them).
    pub(super) fn gather_forces(&mut self, kick: bool, ahead: Option<DVec3>) -> Option<f64> {
        let plan = &self.ws.blocks;
        let acc = &self.ws.acc;
        let n_free = self.n_free;
        let step_kick = self.kick_of_step();
        let (inv_mass, inv_inertia) = (&self.inv_mass, &self.inv_inertia);
        let reference = &self.nlist.reference;
        let have_ref = reference.len() == self.pos.len();
        let carry = &self.ws.carry;
        let worst = self
            .force
            .par_chunks_mut(MERGE_CHUNK)
            .zip(self.torque.par_chunks_mut(MERGE_CHUNK))
            .zip(self.vel.par_chunks_mut(MERGE_CHUNK))
            .zip(self.omega.par_chunks_mut(MERGE_CHUNK))
            .zip(self.pos.par_chunks_mut(MERGE_CHUNK))
            .enumerate()
            .map(|(c, ((((fs, ts), vs), ws), ps))| {
                let base = c * MERGE_CHUNK;
                // Grains whose next drift is done here: nothing reads their forces before the
                // next merge, so these are summed in scratch that stays in cache.
                let mut scratch;
                let (fs, ts) = if ahead.is_some() && base + fs.len() <= n_free {
                    scratch = [[DVec3::ZERO; MERGE_CHUNK]; 2];
                    let [f, t] = &mut scratch;
                    let n = fs.len();
                    (&mut f[..n], &mut t[..n])
                } else {
                    fs.fill(DVec3::ZERO);
                    ts.fill(DVec3::ZERO);
                    (fs, ts)
                };
                plan.merge_chunk(c, acc, |i, [f, t]| {
                    fs[i - base] += f;
                    ts[i - base] += t;
                });
                let mut worst = 0.0f64;
                if !kick {
                    return worst;
                }
                for k in 0..fs.len().min(n_free.saturating_sub(base)) {
                    let i = base + k;
                    let (ft, mass) = ((fs[k], ts[k]), (inv_mass[i], inv_inertia[i]));
                    step_kick.half(&mut vs[k], &mut ws[k], ft, mass);
                    let Some(carried) = ahead else { continue };
                    step_kick.half_then_drift((&mut ps[k], &mut vs[k], &mut ws[k]), ft, mass);
                    if have_ref {
                        worst = worst.max(carry.off2(ps[k], reference[i], i, carried));
                    }
                }
                worst
            })
            .reduce(|| 0.0, f64::max);
        ahead.map(|_| worst)
    }

    /// The walls' forces on the grains (plane walls), then each plate's total force.
    pub(super) fn wall_forces(&mut self) {
        if !self.planes.is_empty() {
            self.plane_forces();
        }
        for plate in &mut self.plates {
            plate.force = self.force[plate.first..plate.first + plate.count]
                .iter()
                .copied()
                .sum();
        }
    }

    /// Grain–plane contacts (a plane is an infinitely heavy, infinitely large sphere). With the
    /// ledger on, each contact is recorded for its pass (planes belong to neither network).
    fn plane_forces(&mut self) {
        let n = self.n_free;
        let np = self.planes.len();
        let m = self.material;
        let dt = self.dt;
        let planes = &self.planes;
        let (pos, vel, omega, radius, mass) =
            (&self.pos, &self.vel, &self.omega, &self.radius, &self.mass);
        let one = |i: usize,
                   f: &mut DVec3,
                   t: &mut DVec3,
                   mut spr: Option<&mut [DVec3]>,
                   mut rec: Option<&mut [LedgerPair]>| {
            for (w, plane) in planes.iter().enumerate() {
                let (overlap, nrm) = plane.overlap(pos[i], radius[i]);
                if overlap <= 0.0 {
                    if let Some(s) = spr.as_deref_mut() {
                        s[w] = DVec3::ZERO;
                    }
                    if let Some(r) = rec.as_deref_mut() {
                        r[w] = LedgerPair::default();
                    }
                    continue;
                }
                let wall_material = plane.material(&m);
                let p = pair_params(
                    radius[i],
                    f64::INFINITY,
                    mass[i],
                    f64::INFINITY,
                    &m,
                    &wall_material,
                );
                let arm = contact_arm(radius[i], overlap);
                let v_rel = vel[i] + arm * omega[i].cross(nrm);
                let old = spr.as_deref().map(|s| s[w]);
                let c = contact_force(
                    &p,
                    nrm,
                    overlap,
                    v_rel,
                    spr.as_deref_mut().map(|s| &mut s[w]),
                    dt,
                );
                *f += c.force;
                *t += arm * nrm.cross(c.tangential);
                if let Some(r) = rec.as_deref_mut() {
                    let springs = old.zip(spr.as_deref().map(|s| s[w]));
                    let rate = v_rel.dot(nrm);
                    r[w] = ledger_record(
                        &p,
                        (nrm, arm, 0.0),
                        overlap,
                        rate,
                        dt,
                        &c,
                        springs,
                        f64::INFINITY,
                    );
                }
            }
        };
        let force = &mut self.force[..n];
        let torque = &mut self.torque[..n];
        let springs = &mut self.plane_springs;
        let recs = &mut self.ws.plane_ledger;
        match (self.tangential, self.ledger.is_some()) {
            (true, false) => force
                .par_iter_mut()
                .zip(torque.par_iter_mut())
                .zip(springs.par_chunks_mut(np))
                .enumerate()
                .for_each(|(i, ((f, t), s))| one(i, f, t, Some(s), None)),
            (false, false) => force
                .par_iter_mut()
                .zip(torque.par_iter_mut())
                .enumerate()
                .for_each(|(i, (f, t))| one(i, f, t, None, None)),
            (true, true) => force
                .par_iter_mut()
                .zip(torque.par_iter_mut())
                .zip(springs.par_chunks_mut(np))
                .zip(recs.par_chunks_mut(np))
                .enumerate()
                .for_each(|(i, (((f, t), s), r))| one(i, f, t, Some(s), Some(r))),
            (false, true) => force
                .par_iter_mut()
                .zip(torque.par_iter_mut())
                .zip(recs.par_chunks_mut(np))
                .enumerate()
                .for_each(|(i, ((f, t), r))| one(i, f, t, None, Some(r))),
        }
    }
}

/// The per-pair and per-slot arrays of a run of blocks (contiguous in every array).
struct BlockSpan<'a> {
    blocks: std::ops::Range<usize>,
    acc: &'a mut [[DVec3; 2]],
    pf: &'a mut [DVec3],
    touch: &'a mut [u8],
    spr: Option<&'a mut [DVec3]>,
    rec: Option<&'a mut [LedgerPair]>,
}

impl BlockSpan<'_> {
    /// Runs `f` on every block, halving the span in parallel down to single blocks (no list of
    /// views is built, so nothing is allocated); the merge of the results is order-independent.
    fn run(
        self,
        plan: &PairBlocks,
        rows: &[u32],
        f: &(impl Fn(usize, BlockSpan) -> ChunkStats + Sync),
    ) -> ChunkStats {
        let (b0, b1) = (self.blocks.start, self.blocks.end);
        match b1 - b0 {
            0 => ChunkStats::default(),
            1 => f(b0, self),
            _ => {
                let mid = (b0 + b1) / 2;
                let first_pair = |b: usize| rows[plan.rows(b).0] as usize;
                let k = first_pair(mid) - first_pair(b0);
                let s = plan.slot_range(mid).0 - plan.slot_range(b0).0;
                let (acc_l, acc_r) = self.acc.split_at_mut(s);
                let (pf_l, pf_r) = self.pf.split_at_mut(k);
                let (touch_l, touch_r) = self.touch.split_at_mut(k);
                let (spr_l, spr_r) = split_opt(self.spr, k);
                let (rec_l, rec_r) = split_opt(self.rec, k);
                let left = BlockSpan {
                    blocks: b0..mid,
                    acc: acc_l,
                    pf: pf_l,
                    touch: touch_l,
                    spr: spr_l,
                    rec: rec_l,
                };
                let right = BlockSpan {
                    blocks: mid..b1,
                    acc: acc_r,
                    pf: pf_r,
                    touch: touch_r,
                    spr: spr_r,
                    rec: rec_r,
                };
                let (a, b) = rayon::join(|| left.run(plan, rows, f), || right.run(plan, rows, f));
                ChunkStats::merge(a, b)
            }
        }
    }
}

/// An optional slice cut at `k`.
fn split_opt<T>(x: Option<&mut [T]>, k: usize) -> (Option<&mut [T]>, Option<&mut [T]>) {
    match x {
        Some(x) => {
            let (l, r) = x.split_at_mut(k);
            (Some(l), Some(r))
        }
        None => (None, None),
    }
}

/// What the pair loop keeps of a row's first grain.
struct Side {
    i: usize,
    pos: DVec3,
    vel: DVec3,
    omega: DVec3,
    radius: f64,
}

/// The spheres' state the pair loops read.
pub(super) struct PairContext<'a> {
    pub shifts: &'a [DVec3],
    pub pos: &'a [DVec3],
    pub vel: &'a [DVec3],
    pub omega: &'a [DVec3],
    pub radius: &'a [f64],
    pub dt: f64,
}

impl PairContext<'_> {
    /// The first grain's state, loaded once for its whole row.
    #[inline(always)]
    fn side(&self, i: usize) -> Side {
        Side {
            i,
            pos: self.pos[i],
            vel: self.vel[i],
            omega: self.omega[i],
            radius: self.radius[i],
        }
    }

    /// One pair's force; with `LEDGER`, `record` (the pair's ledger slot and the network
    /// threshold) receives what the ledger's pass needs.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn eval<const LEDGER: bool>(
        &self,
        me: &Side,
        pair: Pair,
        params: &ParamSource,
        spring: Option<&mut DVec3>,
        was_touching: bool,
        index: usize,
        record: Option<(&mut LedgerPair, f64)>,
        st: &mut ChunkStats,
    ) -> Option<PairOut> {
        let (i, j) = (me.i, pair.j as usize);
        let d = if pair.image == NO_SHIFT {
            self.pos[j] - me.pos
        } else {
            self.pos[j] - me.pos + self.shifts[pair.image as usize]
        };
        let (ri, rj) = (me.radius, self.radius[j]);
        let rsum = ri + rj;
        let dist2 = d.length_squared();
        if dist2 >= rsum * rsum {
            // Contact open: forget the tangential history. Only a pair that touched at the last
            // evaluation can hold one, so the others never load their spring.
            if was_touching && let Some(s) = spring {
                *s = DVec3::ZERO;
            }
            return None;
        }
        let dist = dist2.sqrt();
        let n = d * (1.0 / dist);
        let overlap = rsum - dist;
        // Track the deepest overlap relative to the smaller radius without a division per pair.
        let r_min = ri.min(rj);
        if overlap > st.max_ratio * r_min {
            st.max_ratio = overlap / r_min;
            st.worst_pair = index;
        }
        st.contacts += 1;
        let ai = contact_arm(ri, overlap);
        let aj = contact_arm(rj, overlap);
        let v_rel = me.vel - self.vel[j] + (ai * me.omega + aj * self.omega[j]).cross(n);
        let p = params.get(i, j, index);
        if LEDGER && let Some((rec, threshold)) = record {
            let mut spring = spring;
            let old = spring.as_deref().copied();
            let c = contact_force(&p, n, overlap, v_rel, spring.as_deref_mut(), self.dt);
            let springs = old.zip(spring.as_deref().copied());
            let rate = v_rel.dot(n);
            *rec = ledger_record(
                &p,
                (n, ai, aj),
                overlap,
                rate,
                self.dt,
                &c,
                springs,
                threshold,
            );
            st.normal_sum += c.normal;
            return Some(self.out(c, ai, aj, n));
        }
        let c = contact_force(&p, n, overlap, v_rel, spring, self.dt);
        Some(self.out(c, ai, aj, n))
    }

    #[inline(always)]
    fn out(&self, c: ContactForce, ai: f64, aj: f64, n: DVec3) -> PairOut {
        let g = n.cross(c.tangential);
        PairOut {
            f: c.force,
            ti: ai * g,
            tj: aj * g,
        }
    }
}

/// What the ledger keeps of a contact evaluation at `geometry` (normal, arms of i and j) whose
/// spring went from `.0` to `.1`, the overlap growing at `rate` over the step. What the spring stored is priced at this overlap;
/// what the overlap's change did to the old spring's energy (k_t ∝ δ^{1/2}: neither work nor
/// dissipation) is the stiffening, with the last overlap taken as δ − δ̇ dt.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn ledger_record(
    p: &PairParams,
    (n, arm_i, arm_j): (DVec3, f64, f64),
    overlap: f64,
    rate: f64,
    dt: f64,
    c: &ContactForce,
    springs: Option<(DVec3, DVec3)>,
    threshold: f64,
) -> LedgerPair {
    let (spring_stored, stiffening) = springs.map_or((0.0, 0.0), |(old, new)| {
        let now = tangential_elastic_energy(p, overlap, old);
        let before = tangential_elastic_energy(p, (overlap - rate * dt).max(0.0), old);
        (
            tangential_elastic_energy(p, overlap, new) - now,
            now - before,
        )
    });
    LedgerPair {
        n,
        arm_i,
        arm_j,
        tangential: c.tangential,
        normal: c.normal,
        elastic: normal_elastic_force(p, overlap, overlap.sqrt()),
        spring_stored,
        stiffening,
        strong: c.normal > threshold,
        sliding: c.sliding,
    }
}
