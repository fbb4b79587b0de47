//! The world: grain state as arrays, and the step as a short pipeline
//! (kick → drift → walls → neighbours → forces → servo → kick → checks).

use super::blocks::{MERGE_CHUNK, PairBlocks};
use super::contact::{PairParams, contact_arm, contact_force, pair_params};
use super::domain::Domain;
use super::material::{Material, sphere_inertia, sphere_mass};
use super::neighbor::{Carry, NeighborList};
use super::stability::{BlowUp, Limits, likely_cause};
use super::walls::{PlaneWall, Plate};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Fixed work-unit size: results never depend on how rayon splits the work.
const CHUNK: usize = 1024;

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
struct ChunkStats {
    max_ratio: f64,
    worst_pair: usize,
    contacts: usize,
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
        }
    }
}

/// Wall time spent in each stage of the step since the world was made or last reset (for
/// benchmarks and profiles; never part of the state).
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimes {
    /// Kicks, drift, plate motion and servo.
    pub integrate: Duration,
    /// Neighbour-list rebuilds (with grain sorting and spring transfer).
    pub neighbors: Duration,
    /// The pair loop (contact law and scatter into block slots).
    pub pairs: Duration,
    /// Merging slots per sphere (with the fused half kick), plane walls, plate totals.
    pub merge: Duration,
}

impl StageTimes {
    pub fn total(&self) -> Duration {
        self.integrate + self.neighbors + self.pairs + self.merge
    }
}

/// How a sphere moves: integrated, or carried by plate k.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Body {
    Free,
    Plate(u8),
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct World {
    pub domain: Domain,
    pub dt: f64,
    pub gravity: DVec3,
    pub material: Material,
    /// μ > 0: tangential springs are kept.
    pub tangential: bool,
    /// Something can torque the grains: angular velocities are integrated.
    pub rotation: bool,
    /// Spheres 0..n_free are grains; the rest are glued to plates.
    pub n_free: usize,
    pub id: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub omega: Vec<DVec3>,
    pub force: Vec<DVec3>,
    pub torque: Vec<DVec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    pub body: Vec<Body>,
    pub plates: Vec<Plate>,
    pub planes: Vec<PlaneWall>,
    /// Tangential springs of grain–plane contacts, `planes.len()` per grain (empty if μ = 0).
    pub plane_springs: Vec<DVec3>,
    pub nlist: NeighborList,
    /// Contact constants per pair, used only when the spheres come in too many kinds for
    /// `kind_table` (recomputed from radii and masses, never stored).
    #[serde(skip)]
    pair_params: Vec<PairParams>,
    /// Kind of each sphere: index of its (radius, mass) among the distinct ones.
    #[serde(skip)]
    kinds: Vec<u8>,
    /// Contact constants of kinds a and b at `a * n_kinds + b` (empty: per-pair constants).
    #[serde(skip)]
    kind_table: Vec<PairParams>,
    #[serde(skip)]
    n_kinds: usize,
    /// Tangential spring per neighbour pair (empty if μ = 0).
    pub springs: Vec<DVec3>,
    pub step: u64,
    pub time: f64,
    pub limits: Limits,
    /// Rayleigh time of the smallest grain, for messages.
    pub rayleigh_time: f64,
    /// Force on the first grain of each pair at the last evaluation (read by snapshots).
    #[serde(skip)]
    pair_f: Vec<DVec3>,
    /// 1 where the pair touched at the last force evaluation.
    #[serde(skip)]
    pair_touch: Vec<u8>,
    /// How the pair list is cut into blocks that scatter into their own accumulators.
    #[serde(skip)]
    blocks: PairBlocks,
    /// Block accumulators: force and torque per slot.
    #[serde(skip)]
    acc: Vec<[DVec3; 2]>,
    /// How the driven plate carries the grains in the displacement test (derived from the
    /// list's reference positions, so a resumed run rebuilds at the same steps).
    #[serde(skip)]
    carry: Carry,
    #[serde(skip)]
    pub last_contacts: usize,
    #[serde(skip)]
    pub stage_times: StageTimes,
}

impl World {
    /// A world of free grains (walls are added with [`World::add_plate`] / `planes`).
    pub fn new(domain: Domain, material: Material, dt: f64, skin: f64) -> World {
        let tangential = material.friction > 0.0;
        World {
            domain,
            dt,
            gravity: DVec3::ZERO,
            material,
            tangential,
            rotation: tangential,
            n_free: 0,
            id: vec![],
            pos: vec![],
            vel: vec![],
            omega: vec![],
            force: vec![],
            torque: vec![],
            radius: vec![],
            mass: vec![],
            inv_mass: vec![],
            inv_inertia: vec![],
            body: vec![],
            plates: vec![],
            planes: vec![],
            plane_springs: vec![],
            nlist: NeighborList::new(skin),
            pair_params: vec![],
            kinds: vec![],
            kind_table: vec![],
            n_kinds: 0,
            springs: vec![],
            step: 0,
            time: 0.0,
            limits: Limits::default(),
            rayleigh_time: f64::INFINITY,
            pair_f: vec![],
            pair_touch: vec![],
            blocks: PairBlocks::default(),
            acc: vec![],
            carry: Carry::default(),
            last_contacts: 0,
            stage_times: StageTimes::default(),
        }
    }

    /// Adds a free grain. Must be called before any plate is added.
    pub fn add_grain(&mut self, pos: DVec3, vel: DVec3, omega: DVec3, radius: f64) {
        assert!(self.plates.is_empty(), "grains come before plate spheres");
        let m = sphere_mass(radius, &self.material);
        let i = sphere_inertia(radius, &self.material);
        self.push_sphere(pos, vel, omega, radius, m, 1.0 / m, 1.0 / i, Body::Free);
        self.n_free += 1;
    }

    #[allow(clippy::too_many_arguments)]
    fn push_sphere(
        &mut self,
        p: DVec3,
        v: DVec3,
        w: DVec3,
        r: f64,
        m: f64,
        im: f64,
        ii: f64,
        b: Body,
    ) {
        self.id.push(self.pos.len() as u32);
        self.pos.push(self.domain.wrap(p));
        self.vel.push(v);
        self.omega.push(w);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.radius.push(r);
        self.mass.push(m);
        self.inv_mass.push(im);
        self.inv_inertia.push(ii);
        self.body.push(b);
    }

    /// Adds a rigid plate of glued spheres at `origin + offsets[k]`, infinitely heavy.
    pub fn add_plate(&mut self, mut plate: Plate, radii: &[f64]) {
        let k = self.plates.len() as u8;
        plate.first = self.pos.len();
        plate.count = radii.len();
        for (off, &r) in plate.offsets.iter().zip(radii) {
            self.push_sphere(
                plate.origin + *off,
                plate.velocity,
                DVec3::ZERO,
                r,
                f64::INFINITY,
                0.0,
                0.0,
                Body::Plate(k),
            );
        }
        self.plates.push(plate);
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Finishes set-up: neighbour list and the forces of the initial state.
    pub fn prepare(&mut self) {
        if self.tangential && self.plane_springs.len() != self.n_free * self.planes.len() {
            self.plane_springs = vec![DVec3::ZERO; self.n_free * self.planes.len()];
        }
        self.rebuild_neighbors();
        self.force_stage(false);
    }

    /// One velocity-Verlet step.
    pub fn step(&mut self) -> Result<(), BlowUp> {
        let t0 = Instant::now();
        if !self.carry.is_current(&self.nlist, self.pos.len()) {
            self.fit_carry();
        }
        self.move_plates();
        let carried = self.carried();
        let moved = self.plate_drift(carried).max(self.kick_drift(carried));
        let t1 = Instant::now();
        let limit2 = self.carry.limit2(self.nlist.skin, carried);
        if moved > limit2 || self.nlist.reference.len() != self.pos.len() {
            self.rebuild_neighbors();
        }
        let t2 = Instant::now();
        self.stage_times.integrate += t1 - t0;
        self.stage_times.neighbors += t2 - t1;
        // The second half kick is fused into the merge when no plane adds forces afterwards.
        let fused = self.planes.is_empty();
        let stats = self.force_stage(fused);
        let t3 = Instant::now();
        for plate in &mut self.plates {
            plate.apply_servo();
        }
        if !fused {
            self.kick();
        }
        self.stage_times.integrate += t3.elapsed();
        self.step += 1;
        self.time += self.dt;
        if self.step.is_multiple_of(self.limits.check_interval.max(1)) {
            self.check(stats)?;
        }
        Ok(())
    }

    /// The carrying plate's displacement since the last build (zero without one).
    fn carried(&self) -> DVec3 {
        let a = self.carry.anchor;
        if self.carry.share.is_empty() || a >= self.pos.len() {
            return DVec3::ZERO;
        }
        self.domain.delta(self.nlist.reference[a], self.pos[a])
    }

    /// Fits the displacement test to the current build: the top plate, when z is bounded and
    /// the plates lie on z, carries the grains.
    fn fit_carry(&mut self) {
        let top = (!self.domain.periodic[2])
            .then(|| {
                (0..self.plates.len())
                    .max_by(|&a, &b| self.plates[a].origin.z.total_cmp(&self.plates[b].origin.z))
            })
            .flatten();
        self.carry = match top {
            Some(t) => {
                let range = |p: &Plate| p.first..p.first + p.count;
                let others: Vec<_> = (0..self.plates.len())
                    .filter(|&k| k != t)
                    .map(|k| range(&self.plates[k]))
                    .collect();
                Carry::fit(
                    &self.nlist,
                    &self.radius,
                    range(&self.plates[t]),
                    &others,
                    self.n_free,
                )
            }
            _ => Carry {
                build: self.nlist.builds,
                ..Default::default()
            },
        };
    }

    /// First half kick and drift in one pass; returns the largest squared displacement of a
    /// grain since the neighbour list was built, less what the carrying plate gives it.
    fn kick_drift(&mut self, carried: DVec3) -> f64 {
        let h = 0.5 * self.dt;
        let dt = self.dt;
        let n = self.n_free;
        let g = self.gravity;
        let rotation = self.rotation;
        let reference = &self.nlist.reference;
        let have_ref = reference.len() == self.pos.len();
        let carry = &self.carry;
        let (force, torque, inv_mass, inv_inertia) =
            (&self.force, &self.torque, &self.inv_mass, &self.inv_inertia);
        // Max is order-independent, so a rayon reduce stays deterministic and allocates nothing.
        self.pos[..n]
            .par_chunks_mut(CHUNK)
            .zip(self.vel[..n].par_chunks_mut(CHUNK))
            .zip(self.omega[..n].par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((p, v), w))| {
                let base = c * CHUNK;
                let mut worst = 0.0f64;
                for k in 0..p.len() {
                    let i = base + k;
                    v[k] += h * (force[i] * inv_mass[i] + g);
                    if rotation {
                        w[k] += h * torque[i] * inv_inertia[i];
                    }
                    // No wrapping between rebuilds: pairs keep their frozen periodic image.
                    p[k] += v[k] * dt;
                    if have_ref {
                        worst = worst
                            .max((p[k] - reference[i] - carry.of(i, carried)).length_squared());
                    }
                }
                worst
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Second half kick (used when plane walls add forces after the gather).
    fn kick(&mut self) {
        let h = 0.5 * self.dt;
        let n = self.n_free;
        let g = self.gravity;
        let rotation = self.rotation;
        let (force, torque, inv_mass, inv_inertia) =
            (&self.force, &self.torque, &self.inv_mass, &self.inv_inertia);
        self.vel[..n]
            .par_chunks_mut(CHUNK)
            .zip(self.omega[..n].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (v, w))| {
                for k in 0..v.len() {
                    let i = c * CHUNK + k;
                    v[k] += h * (force[i] * inv_mass[i] + g);
                    if rotation {
                        w[k] += h * torque[i] * inv_inertia[i];
                    }
                }
            });
    }

    /// Moves plates rigidly.
    fn move_plates(&mut self) {
        for plate in &mut self.plates {
            let d = plate.velocity * self.dt;
            plate.origin += d;
            // Not wrapped here: a plate sphere crossing the box edge between rebuilds would
            // leave its pairs' frozen periodic images one box length off (its contacts
            // vanish). Rebuilds put it back at wrap(origin + offset).
            for s in plate.first..plate.first + plate.count {
                self.pos[s] += d;
                self.vel[s] = plate.velocity;
            }
        }
    }

    /// The largest squared displacement of a plate sphere since the neighbour list was built,
    /// less what the carrying plate (displaced by `carried`) gives it.
    fn plate_drift(&self, carried: DVec3) -> f64 {
        if self.nlist.reference.len() != self.pos.len() {
            return 0.0;
        }
        let mut worst = 0.0f64;
        for plate in &self.plates {
            for s in plate.first..plate.first + plate.count {
                let u = self.domain.delta(self.nlist.reference[s], self.pos[s])
                    - self.carry.of(s, carried);
                worst = worst.max(u.length_squared());
            }
        }
        worst
    }

    /// Rebuilds the pair list, carrying tangential springs over to surviving pairs. Positions
    /// are wrapped into the box here (and only here).
    pub fn rebuild_neighbors(&mut self) {
        let domain = self.domain;
        for p in &mut self.pos[..self.n_free] {
            *p = domain.wrap(*p);
        }
        for plate in &mut self.plates {
            for k in 0..plate.count {
                self.pos[plate.first + k] = domain.wrap(plate.origin + plate.offsets[k]);
            }
        }
        let old = if self.tangential {
            Some((
                std::mem::take(&mut self.nlist.pairs),
                std::mem::take(&mut self.nlist.row_start),
                std::mem::take(&mut self.springs),
            ))
        } else {
            None
        };
        // Every 16th build, renumber the grains in cell order so that neighbours sit close in
        // memory (the gather and the pair loop then hit the cache). `perm[new] = old`.
        let perm = if self.nlist.builds.is_multiple_of(16) {
            self.sort_grains_by_cell()
        } else {
            None
        };
        let body = &self.body;
        self.nlist
            .build(&self.domain, &self.pos, &self.radius, |i, j| {
                body[i] == Body::Free || body[j] == Body::Free
            });
        self.refresh_params();
        if let Some((old_pairs, old_rows, old_springs)) = old {
            let find = |i: usize, j: u32| -> Option<usize> {
                if i + 1 >= old_rows.len() {
                    return None;
                }
                let (s, e) = (old_rows[i] as usize, old_rows[i + 1] as usize);
                old_pairs[s..e]
                    .binary_search_by_key(&j, |p| p.j)
                    .ok()
                    .map(|k| s + k)
            };
            let perm = perm.as_deref();
            self.springs = self
                .nlist
                .pairs
                .par_iter()
                .map(|p| {
                    let (a, b) = match perm {
                        Some(perm) => {
                            let (a, b) = (perm[p.i as usize], perm[p.j as usize]);
                            (a.min(b), a.max(b))
                        }
                        None => (p.i, p.j),
                    };
                    find(a as usize, b).map_or(DVec3::ZERO, |k| old_springs[k])
                })
                .collect();
        }
        // Surviving springs sit at new indices: let the next evaluation check them all.
        self.pair_touch.clear();
        self.pair_touch.resize(self.nlist.pairs.len(), 1);
        self.fit_scratch();
        self.fit_carry();
    }

    /// Contact constants for the current spheres and pairs. A bi-disperse packing with its
    /// plates has four kinds of sphere, so a 4 × 4 table replaces 40 bytes per pair; the table
    /// entries come from the same function with the same inputs, so forces are bitwise the same.
    fn refresh_params(&mut self) {
        const MAX_KINDS: usize = 16;
        let mut reps: Vec<(f64, f64)> = Vec::new();
        self.kinds.clear();
        for (&r, &m) in self.radius.iter().zip(&self.mass) {
            let k = match reps
                .iter()
                .position(|&(a, b)| a.to_bits() == r.to_bits() && b.to_bits() == m.to_bits())
            {
                Some(k) => k,
                None if reps.len() < MAX_KINDS => {
                    reps.push((r, m));
                    reps.len() - 1
                }
                None => {
                    reps.clear();
                    break;
                }
            };
            self.kinds.push(k as u8);
        }
        let mat = &self.material;
        if !reps.is_empty() || self.radius.is_empty() {
            self.n_kinds = reps.len();
            self.kind_table = reps
                .iter()
                .flat_map(|&(ra, ma)| {
                    reps.iter()
                        .map(move |&(rb, mb)| pair_params(ra, rb, ma, mb, mat, mat))
                })
                .collect();
            self.pair_params.clear();
        } else {
            self.kinds.clear();
            self.kind_table.clear();
            self.n_kinds = 0;
            let (radius, mass) = (&self.radius, &self.mass);
            self.pair_params = self
                .nlist
                .pairs
                .par_iter()
                .map(|p| {
                    let (i, j) = (p.i as usize, p.j as usize);
                    pair_params(radius[i], radius[j], mass[i], mass[j], mat, mat)
                })
                .collect();
        }
    }

    /// Whether the contact constants describe the current spheres and pairs.
    fn params_current(&self) -> bool {
        if self.kind_table.is_empty() {
            self.pair_params.len() == self.nlist.pairs.len() && self.kinds.is_empty()
        } else {
            self.kinds.len() == self.pos.len()
        }
    }

    /// Contact constants of neighbour pair k.
    pub fn params_of(&self, k: usize) -> PairParams {
        let p = self.nlist.pairs[k];
        self.params_source().get(p.i as usize, p.j as usize, k)
    }

    fn params_source(&self) -> ParamSource<'_> {
        ParamSource::new(
            &self.pair_params,
            &self.kinds,
            &self.kind_table,
            self.n_kinds,
        )
    }

    /// Sizes the per-pair scratch and the block plan to the current neighbour list.
    fn fit_scratch(&mut self) {
        if !self.params_current() {
            self.refresh_params();
        }
        let np = self.nlist.pairs.len();
        if self.pair_f.len() != np {
            self.pair_f.clear();
            self.pair_f.resize(np, DVec3::ZERO);
        }
        if self.pair_touch.len() != np {
            // Unknown history: 1 makes the next evaluation look at every spring.
            self.pair_touch.clear();
            self.pair_touch.resize(np, 1);
        }
        if !self.blocks.is_current(&self.nlist, self.pos.len()) {
            self.blocks = PairBlocks::build(&self.nlist, self.pos.len());
            self.acc.clear();
            self.acc.resize(self.blocks.slots(), [DVec3::ZERO; 2]);
        }
    }

    /// Reorders the free grains by grid cell (plate spheres keep their place). Returns
    /// `perm[new] = old` for sphere indices, or None when the order did not change.
    fn sort_grains_by_cell(&mut self) -> Option<Vec<u32>> {
        let n = self.n_free;
        if n < 2 {
            return None;
        }
        let r_max = self.radius.iter().cloned().fold(0.0, f64::max);
        let cell = 2.0 * r_max + self.nlist.skin;
        let lo = self.domain.lo;
        let key = |p: DVec3| -> (i64, i64, i64) {
            let c = (p - lo) / cell;
            (c.z.floor() as i64, c.y.floor() as i64, c.x.floor() as i64)
        };
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_by_key(|&i| (key(self.pos[i as usize]), i));
        if order.iter().enumerate().all(|(k, &i)| k as u32 == i) {
            return None;
        }
        let mut perm: Vec<u32> = order;
        perm.extend(n as u32..self.pos.len() as u32);
        fn apply<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            let old = std::mem::take(v);
            *v = perm.iter().map(|&k| old[k as usize]).collect();
        }
        apply(&mut self.id, &perm);
        apply(&mut self.pos, &perm);
        apply(&mut self.vel, &perm);
        apply(&mut self.omega, &perm);
        apply(&mut self.force, &perm);
        apply(&mut self.torque, &perm);
        apply(&mut self.radius, &perm);
        apply(&mut self.mass, &perm);
        apply(&mut self.inv_mass, &perm);
        apply(&mut self.inv_inertia, &perm);
        apply(&mut self.body, &perm);
        let np = self.planes.len();
        if np > 0 && !self.plane_springs.is_empty() {
            let old = std::mem::take(&mut self.plane_springs);
            self.plane_springs = (0..n)
                .flat_map(|k| (0..np).map(move |w| (k, w)))
                .map(|(k, w)| old[perm[k] as usize * np + w])
                .collect();
        }
        Some(perm)
    }

    /// The force stage alone (pairs, planes, gather, plate totals), for tests and tools: it also
    /// advances tangential springs by one step of the current velocities.
    pub fn evaluate_forces(&mut self) {
        self.force_stage(false);
    }

    /// Pair forces (each block scattering into its own slots), merged per sphere in block
    /// order; plane forces; plate totals. With `kick`, the grains' second half kick is applied as
    /// each grain's force is merged.
    fn force_stage(&mut self, kick: bool) -> ChunkStats {
        self.fit_scratch();
        let t0 = Instant::now();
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
        let params = ParamSource::new(
            &self.pair_params,
            &self.kinds,
            &self.kind_table,
            self.n_kinds,
        );
        let plan = &self.blocks;
        let local_j = &plan.local_j;
        let all = BlockSpan {
            blocks: 0..plan.blocks(),
            acc: &mut self.acc,
            pf: &mut self.pair_f,
            touch: &mut self.pair_touch,
            spr: self.tangential.then_some(&mut self.springs[..]),
        };
        let stats = all.run(plan, rows, &|b, v: BlockSpan| {
            let (a, e) = plan.rows(b);
            let k0 = rows[a] as usize;
            let BlockSpan {
                acc,
                pf,
                touch,
                mut spr,
                ..
            } = v;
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
                    match ctx.eval(&me, pair, &params, spring, touch[k] != 0, g, &mut st) {
                        Some(o) => {
                            let lj = local_j[g] as usize;
                            fi += o.f;
                            ti += o.ti;
                            acc[lj][0] -= o.f;
                            acc[lj][1] += o.tj;
                            pf[k] = o.f;
                            touch[k] = 1;
                        }
                        None => touch[k] = 0,
                    }
                }
                acc[i - a][0] += fi;
                acc[i - a][1] += ti;
            }
            st
        });
        self.last_contacts = stats.contacts;
        let t1 = Instant::now();
        self.stage_times.pairs += t1 - t0;

        // Merge: each sphere sums its slots in ascending block order, whatever the threads.
        let acc = &self.acc;
        let n_free = self.n_free;
        let h = 0.5 * self.dt;
        let g = self.gravity;
        let rotation = self.rotation;
        let (inv_mass, inv_inertia) = (&self.inv_mass, &self.inv_inertia);
        self.force
            .par_chunks_mut(MERGE_CHUNK)
            .zip(self.torque.par_chunks_mut(MERGE_CHUNK))
            .zip(self.vel.par_chunks_mut(MERGE_CHUNK))
            .zip(self.omega.par_chunks_mut(MERGE_CHUNK))
            .enumerate()
            .for_each(|(c, (((fs, ts), vs), ws))| {
                let base = c * MERGE_CHUNK;
                fs.fill(DVec3::ZERO);
                ts.fill(DVec3::ZERO);
                plan.merge_chunk(c, acc, |i, [f, t]| {
                    fs[i - base] += f;
                    ts[i - base] += t;
                });
                if kick {
                    for k in 0..fs.len().min(n_free.saturating_sub(base)) {
                        let i = base + k;
                        vs[k] += h * (fs[k] * inv_mass[i] + g);
                        if rotation {
                            ws[k] += h * ts[k] * inv_inertia[i];
                        }
                    }
                }
            });
        if !self.planes.is_empty() {
            self.plane_forces();
        }
        for plate in &mut self.plates {
            plate.force = self.force[plate.first..plate.first + plate.count]
                .iter()
                .copied()
                .sum();
        }
        self.stage_times.merge += t1.elapsed();
        stats
    }

    /// Grain–plane contacts (a plane is an infinitely heavy, infinitely large sphere).
    fn plane_forces(&mut self) {
        let n = self.n_free;
        let np = self.planes.len();
        let m = self.material;
        let dt = self.dt;
        let planes = &self.planes;
        let (pos, vel, omega, radius, mass) =
            (&self.pos, &self.vel, &self.omega, &self.radius, &self.mass);
        let one = |i: usize, f: &mut DVec3, t: &mut DVec3, mut spr: Option<&mut [DVec3]>| {
            for (w, plane) in planes.iter().enumerate() {
                let (overlap, nrm) = plane.overlap(pos[i], radius[i]);
                if overlap <= 0.0 {
                    if let Some(s) = spr.as_deref_mut() {
                        s[w] = DVec3::ZERO;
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
            }
        };
        let force = &mut self.force[..n];
        let torque = &mut self.torque[..n];
        if self.tangential {
            force
                .par_iter_mut()
                .zip(torque.par_iter_mut())
                .zip(self.plane_springs.par_chunks_mut(np))
                .enumerate()
                .for_each(|(i, ((f, t), s))| one(i, f, t, Some(s)));
        } else {
            force
                .par_iter_mut()
                .zip(torque.par_iter_mut())
                .enumerate()
                .for_each(|(i, (f, t))| one(i, f, t, None));
        }
    }

    /// Run-time checks: non-finite state, overlap, energy.
    fn check(&self, stats: ChunkStats) -> Result<(), BlowUp> {
        let n = self.n_free;
        let cause = || likely_cause(self.dt, self.rayleigh_time);
        if let Some(i) = (0..n).find(|&i| {
            !(self.pos[i].is_finite()
                && self.vel[i].is_finite()
                && self.force[i].is_finite()
                && self.omega[i].is_finite())
        }) {
            let what = if !self.pos[i].is_finite() {
                "position"
            } else if !self.vel[i].is_finite() {
                "velocity"
            } else if !self.force[i].is_finite() {
                "force"
            } else {
                "angular velocity"
            };
            return Err(BlowUp::NonFinite {
                step: self.step,
                id: self.id[i],
                what,
                cause: cause(),
            });
        }
        if stats.max_ratio > self.limits.max_overlap_ratio {
            let p = self.nlist.pairs[stats.worst_pair];
            return Err(BlowUp::Overlap {
                step: self.step,
                a: self.id[p.i as usize],
                b: self.id[p.j as usize],
                ratio_pct: 100.0 * stats.max_ratio,
                limit_pct: 100.0 * self.limits.max_overlap_ratio,
                cause: cause(),
            });
        }
        if self.limits.reference_energy.is_finite() {
            let e = self.kinetic_energy();
            if e > self.limits.max_energy_factor * self.limits.reference_energy {
                let fastest = (0..n)
                    .max_by(|&a, &b| {
                        self.vel[a]
                            .length_squared()
                            .total_cmp(&self.vel[b].length_squared())
                    })
                    .unwrap_or(0);
                return Err(BlowUp::EnergyJump {
                    step: self.step,
                    id: self.id[fastest],
                    energy: e,
                    reference: self.limits.reference_energy,
                    factor: self.limits.max_energy_factor,
                    cause: cause(),
                });
            }
        }
        Ok(())
    }

    /// Translational + rotational kinetic energy of the free grains, summed in fixed chunks.
    pub fn kinetic_energy(&self) -> f64 {
        let n = self.n_free;
        let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut e = 0.0;
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    e += 0.5 * self.mass[i] * self.vel[i].length_squared();
                    if self.rotation {
                        e += 0.5 * self.omega[i].length_squared() / self.inv_inertia[i];
                    }
                }
                e
            })
            .collect();
        parts.iter().sum()
    }

    /// Total momentum of the free grains.
    pub fn momentum(&self) -> DVec3 {
        (0..self.n_free).map(|i| self.mass[i] * self.vel[i]).sum()
    }

    /// Force on the first grain of pair `k` at the last force evaluation (zero if apart).
    pub fn pair_force(&self, k: usize) -> DVec3 {
        match (self.pair_touch.get(k), self.pair_f.get(k)) {
            (Some(&1), Some(f)) => *f,
            _ => DVec3::ZERO,
        }
    }

    /// Restores scratch buffers after deserialisation (checkpoint resume). Pair outputs are
    /// only read by snapshots and are recomputed by the next step.
    pub fn after_load(&mut self) {
        self.fit_scratch();
    }
}

/// Where a pair's contact constants come from.
#[derive(Clone, Copy)]
enum ParamSource<'a> {
    Table {
        kinds: &'a [u8],
        table: &'a [PairParams],
        n: usize,
    },
    PerPair(&'a [PairParams]),
}

impl<'a> ParamSource<'a> {
    fn new(
        per_pair: &'a [PairParams],
        kinds: &'a [u8],
        table: &'a [PairParams],
        n: usize,
    ) -> ParamSource<'a> {
        if table.is_empty() {
            ParamSource::PerPair(per_pair)
        } else {
            ParamSource::Table { kinds, table, n }
        }
    }

    #[inline(always)]
    fn get(&self, i: usize, j: usize, k: usize) -> PairParams {
        match *self {
            ParamSource::Table { kinds, table, n } => {
                table[kinds[i] as usize * n + kinds[j] as usize]
            }
            ParamSource::PerPair(p) => p[k],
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
                let (spr_l, spr_r) = match self.spr {
                    Some(x) => {
                        let (l, r) = x.split_at_mut(k);
                        (Some(l), Some(r))
                    }
                    None => (None, None),
                };
                let left = BlockSpan {
                    blocks: b0..mid,
                    acc: acc_l,
                    pf: pf_l,
                    touch: touch_l,
                    spr: spr_l,
                };
                let right = BlockSpan {
                    blocks: mid..b1,
                    acc: acc_r,
                    pf: pf_r,
                    touch: touch_r,
                    spr: spr_r,
                };
                let (a, b) = rayon::join(|| left.run(plan, rows, f), || right.run(plan, rows, f));
                ChunkStats::merge(a, b)
            }
        }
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

struct PairContext<'a> {
    shifts: &'a [DVec3],
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    omega: &'a [DVec3],
    radius: &'a [f64],
    dt: f64,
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

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn eval(
        &self,
        me: &Side,
        pair: super::neighbor::Pair,
        params: &ParamSource,
        spring: Option<&mut DVec3>,
        was_touching: bool,
        index: usize,
        st: &mut ChunkStats,
    ) -> Option<PairOut> {
        let (i, j) = (me.i, pair.j as usize);
        let d = if pair.image == super::neighbor::NO_SHIFT {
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
        let c = contact_force(&p, n, overlap, v_rel, spring, self.dt);
        let g = n.cross(c.tangential);
        Some(PairOut {
            f: c.force,
            ti: ai * g,
            tj: aj * g,
        })
    }
}
