//! The world: the saved state of the grains (per-grain arrays, plates, planes, neighbour list
//! and springs) and the step that advances it, beside one `Workspace` (`workspace.rs`) that
//! holds every scratch buffer and is never saved.
//!
//! [`World::step`] reads as its pipeline, one velocity-Verlet step:
//! 1. drift (`integrate.rs`): plates move, grains get their first half kick and drift
//!    (given by the last step's gather within [`World::advance`]);
//! 2. neighbours (`rebuild.rs`): the pair list is rebuilt when a grain may have moved too far;
//! 3. forces (`forces.rs`): pair forces, their gather per sphere (within `advance`, also the
//!    next step's drift), plane walls, plate totals;
//! 4. walls: the plates' servos read the new totals;
//! 5. integrate: the second half kick (fused into the gather when no plane adds forces later);
//! 6. checks: non-finite state, overlap, energy, every `check_interval` steps.
//!
//! The caller emits what it needs from the new state (a snapshot, a series row).
//! Contact constants come from the kind table (`kinds.rs`).

mod energy;
mod forces;
mod integrate;
mod kinds;
mod pair_lanes;
mod rebuild;
#[cfg(test)]
mod tests;
mod workspace;

pub use forces::PairOut;
pub use pair_lanes::lane_instructions;

use super::contact::PairParams;
use super::domain::Domain;
use super::ledger::{EnergyLedger, LedgerState};
use super::material::{Material, sphere_inertia, sphere_mass};
use super::neighbor::NeighborList;
use super::stability::{BlowUp, Limits, likely_cause};
use super::walls::{PlaneWall, Plate};
use forces::ChunkStats;
use glam::DVec3;
use integrate::CHUNK;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use workspace::Workspace;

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

/// How the pair loop evaluates touching pairs. Both give bitwise the same forces; the scalar
/// loop is the reference the lane-wise one is tested against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PairKernel {
    /// [`LANES`](crate::dem::contact_lanes::LANES) pairs at a time (frictional scenes with the
    /// energy ledger off; the others always take the scalar loop).
    #[default]
    Lanes,
    /// One pair at a time.
    Scalar,
}

/// How a sphere moves: integrated, or carried by plate k.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Body {
    Free,
    Plate(u8),
}

/// The saved state. Checkpoints are bincode of it (positional): the saved fields keep their
/// order and types so that older checkpoints still load.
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
    /// Tangential spring per neighbour pair (empty if μ = 0).
    pub springs: Vec<DVec3>,
    pub step: u64,
    pub time: f64,
    pub limits: Limits,
    /// Rayleigh time of the smallest grain, for messages.
    pub rayleigh_time: f64,
    /// Scratch of the step, rebuilt from the state after a load.
    #[serde(skip)]
    ws: Workspace,
    /// Touching pairs at the last force evaluation (a diagnostic, not saved).
    #[serde(skip)]
    pub last_contacts: usize,
    /// Wall time per stage (a diagnostic, not saved).
    #[serde(skip)]
    pub stage_times: StageTimes,
    /// The energy ledger, when on (a measurement, not saved: it restarts with a resumed run).
    #[serde(skip)]
    ledger: Option<LedgerState>,
    /// How the pair loop evaluates contacts (not saved: it does not change the trajectory).
    #[serde(skip)]
    pub kernel: PairKernel,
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
            springs: vec![],
            step: 0,
            time: 0.0,
            limits: Limits::default(),
            rayleigh_time: f64::INFINITY,
            ws: Workspace::default(),
            last_contacts: 0,
            stage_times: StageTimes::default(),
            ledger: None,
            kernel: PairKernel::default(),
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

    /// One velocity-Verlet step (see the module docs for the pipeline).
    pub fn step(&mut self) -> Result<(), BlowUp> {
        self.step_then(false)
    }

    /// `steps` steps, bitwise the same as as many calls of [`step`](Self::step). As nothing
    /// looks at the state between two of them, one step's gather gives the grains the next
    /// step's first half kick and drift, saving a pass over them (see `integrate.rs`), and
    /// the pairs' and grains' forces are not stored in between. The state is whole again
    /// when it returns, and after every step that runs the checks.
    pub fn advance(&mut self, steps: u64) -> Result<(), BlowUp> {
        self.advance_watching_plates(steps, |_| {})
    }

    /// [`advance`](Self::advance), handing `watch` the plates after each step: they are whole
    /// after every step (their forces, origins and servo velocities), unlike the grains.
    pub fn advance_watching_plates(
        &mut self,
        steps: u64,
        mut watch: impl FnMut(&[Plate]),
    ) -> Result<(), BlowUp> {
        for k in 0..steps {
            self.step_then(k + 1 < steps)?;
            watch(&self.plates);
        }
        debug_assert!(self.ws.ahead.is_none());
        Ok(())
    }

    /// One step; with `more`, another follows at once and this one's gather may do its drift.
    fn step_then(&mut self, more: bool) -> Result<(), BlowUp> {
        let t0 = Instant::now();
        let ahead = self.ws.ahead.take();
        let drift = self.drift_stage(ahead);
        let t1 = Instant::now();
        self.neighbor_stage(drift);
        let t2 = Instant::now();
        self.stage_times.integrate += t1 - t0;
        self.stage_times.neighbors += t2 - t1;
        // The second half kick is fused into the gather when no plane adds forces afterwards.
        let fused = self.planes.is_empty();
        // A step that runs the checks leaves the whole state: a failed one is shown as it is.
        let checked = (self.step + 1).is_multiple_of(self.limits.check_interval.max(1));
        let stats = self.force_stage_quiet(fused, more && !checked);
        let t3 = Instant::now();
        // The velocities the plates moved at in this step's drift, before the servo sets new ones.
        let moved_at: Option<Vec<DVec3>> = self
            .ledger
            .is_some()
            .then(|| self.plates.iter().map(|p| p.velocity).collect());
        self.servo_stage();
        if !fused {
            self.kick();
        }
        if let Some(moved_at) = moved_at {
            self.ledger_pass(&moved_at);
        }
        self.stage_times.integrate += t3.elapsed();
        self.step += 1;
        self.time += self.dt;
        if checked {
            self.check(stats)?;
        }
        Ok(())
    }

    /// The walls' stage: each plate's servo reads the plate's new total force.
    fn servo_stage(&mut self) {
        for plate in &mut self.plates {
            plate.apply_servo();
        }
    }

    /// Sizes the workspace to the current spheres and neighbour list.
    fn fit_workspace(&mut self) {
        self.ws
            .fit(&self.nlist, &self.radius, &self.mass, &self.material);
        if self.ledger.is_some() {
            let planes = self.n_free * self.planes.len();
            self.ws.fit_ledger(self.nlist.pairs.len(), planes);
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

    /// Zeroes the stage clocks (benchmarks time a slice of steps from here).
    pub fn reset_stage_times(&mut self) {
        self.stage_times = StageTimes::default();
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

    /// Starts (or restarts) the energy ledger at the current step. Its first threshold between
    /// the networks is the mean normal force of the contacts of the last force evaluation.
    pub fn start_energy_ledger(&mut self) {
        let (mut sum, mut count) = (0.0, 0usize);
        for (k, p) in self.nlist.pairs.iter().enumerate() {
            let f = self.pair_force(k);
            if f != DVec3::ZERO {
                let n = self
                    .domain
                    .delta(self.pos[p.i as usize], self.pos[p.j as usize])
                    .normalize_or_zero();
                sum += -f.dot(n);
                count += 1;
            }
        }
        self.ledger = Some(LedgerState {
            totals: EnergyLedger {
                since_step: self.step,
                ..EnergyLedger::default()
            },
            threshold: if count > 0 { sum / count as f64 } else { 0.0 },
        });
    }

    /// The ledger's totals so far (`None` when it is off).
    pub fn energy_ledger(&self) -> Option<EnergyLedger> {
        self.ledger.map(|l| l.totals)
    }

    /// Solid volume of the free grains, m³.
    pub fn solid_volume(&self) -> f64 {
        self.radius[..self.n_free]
            .iter()
            .map(|&r| super::material::sphere_volume(r))
            .sum()
    }

    /// Total momentum of the free grains.
    pub fn momentum(&self) -> DVec3 {
        (0..self.n_free).map(|i| self.mass[i] * self.vel[i]).sum()
    }

    /// Force on the first grain of pair `k` at the last force evaluation (zero if apart).
    pub fn pair_force(&self, k: usize) -> DVec3 {
        match (self.ws.pair_touch.get(k), self.ws.pair_f.get(k)) {
            (Some(&1), Some(f)) => *f,
            _ => DVec3::ZERO,
        }
    }

    /// Contact constants of neighbour pair k.
    pub fn params_of(&self, k: usize) -> PairParams {
        let p = self.nlist.pairs[k];
        self.ws.params.source().get(p.i as usize, p.j as usize, k)
    }

    /// Restores the workspace after deserialisation (checkpoint resume). Pair outputs are
    /// only read by snapshots and are recomputed by the next step.
    pub fn after_load(&mut self) {
        self.fit_workspace();
    }
}
