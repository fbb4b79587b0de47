//! Integration: velocity-Verlet kicks and drift of the grains, and the rigid motion of the
//! plates. The first half kick and the drift are one pass that also measures how far the
//! grains moved since the neighbour list was built.

use super::World;
use glam::DVec3;
use rayon::prelude::*;

/// Fixed work-unit size: results never depend on how rayon splits the work.
pub(super) const CHUNK: usize = 1024;

/// What the drift stage tells the neighbour stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Drift {
    /// Largest squared displacement of a sphere since the last build, less what the carrying
    /// plate gives it.
    pub moved: f64,
    /// The carrying plate's displacement since the last build (zero without one).
    pub carried: DVec3,
}

impl World {
    /// The step's first half: the plates move, the grains get their first half kick and
    /// drift; returns how far they moved for the rebuild test.
    pub(super) fn drift_stage(&mut self) -> Drift {
        if !self.ws.carry.is_current(&self.nlist, self.pos.len()) {
            self.fit_carry();
        }
        self.move_plates();
        let carried = self.carried();
        let moved = self.plate_drift(carried).max(self.kick_drift(carried));
        Drift { moved, carried }
    }

    /// First half kick and drift in one pass; returns the largest squared displacement of a
    /// grain since the neighbour list was built, less what the carrying plate gives it.
    pub(super) fn kick_drift(&mut self, carried: DVec3) -> f64 {
        let h = 0.5 * self.dt;
        let dt = self.dt;
        let n = self.n_free;
        let g = self.gravity;
        let rotation = self.rotation;
        let reference = &self.nlist.reference;
        let have_ref = reference.len() == self.pos.len();
        let carry = &self.ws.carry;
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
    pub(super) fn kick(&mut self) {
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
    pub(super) fn move_plates(&mut self) {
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
}
