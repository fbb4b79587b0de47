//! Integration: velocity-Verlet kicks and drift of the grains, and the rigid motion of the
//! plates. The first half kick and the drift are one pass that also measures how far the
//! grains moved since the neighbour list was built.
//!
//! Within [`World::advance`], a step's gather also gives the grains the next step's first half
//! kick and drift (the same operations on the same values, so the same bits), and measures
//! their displacement against where the plate would be at its present velocity. The next step,
//! once the servo has set the plate's velocity, settles the rebuild test from that measure
//! ([`Ahead::exceeds`]), and only when it is too close to call measures the grains again.

use super::World;
use glam::DVec3;
use rayon::prelude::*;

/// Fixed work-unit size: results never depend on how rayon splits the work.
pub(super) const CHUNK: usize = 1024;

/// What the drift stage tells the neighbour stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Drift {
    /// Largest squared displacement of a sphere since the last build, less what the carrying
    /// plate gives it (or any value on the same side of the limit).
    pub moved: f64,
    /// The carrying plate's displacement since the last build (zero without one).
    pub carried: DVec3,
}

/// The grains' displacement measure taken ahead, by the previous step's gather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Ahead {
    /// Largest squared displacement of a grain since the last build, less what the carrying
    /// plate gives it had the plate moved by `carried`.
    pub worst: f64,
    /// The plate's displacement the measure assumed (its position moved at its old velocity).
    pub carried: DVec3,
}

impl Ahead {
    /// Whether the measure with the plate's actual displacement `carried` exceeds `limit2`,
    /// where this measure settles it, else `None`. Shares are at most 1, so each grain's
    /// displacement differs from the assumed one by at most |carried − assumed|; the slack
    /// adds a relative 1e-12 for rounding, ten thousand times the few ulps it can take.
    pub fn exceeds(&self, carried: DVec3, limit2: f64) -> Option<bool> {
        if limit2 < 0.0 {
            return Some(true);
        }
        let s = self.worst.sqrt();
        let slack = (carried - self.carried).length()
            + 1e-12 * (s + carried.length() + self.carried.length());
        let hi = s + slack;
        if hi * hi <= limit2 {
            return Some(false);
        }
        let lo = s - slack;
        (lo > 0.0 && lo * lo > limit2).then_some(true)
    }
}

/// What a half velocity-Verlet kick needs besides the grain: half the step, gravity, and
/// whether spins are integrated.
#[derive(Clone, Copy)]
pub(super) struct Kick {
    dt: f64,
    g: DVec3,
    rotation: bool,
}

impl Kick {
    /// Half a kick of one grain, the one formula of both kicks.
    #[inline(always)]
    pub fn half(
        &self,
        v: &mut DVec3,
        w: &mut DVec3,
        (f, t): (DVec3, DVec3),
        (inv_mass, inv_inertia): (f64, f64),
    ) {
        // Half the step is exact in binary, so this is the bits of a stored dt/2.
        let h = 0.5 * self.dt;
        *v += h * (f * inv_mass + self.g);
        if self.rotation {
            *w += h * t * inv_inertia;
        }
    }

    /// A step's first half for one grain: half a kick, then the drift. The drift stage and a
    /// drift done ahead by the gather both call it, so both give the same bits.
    #[inline(always)]
    pub fn half_then_drift(
        &self,
        (p, v, w): (&mut DVec3, &mut DVec3, &mut DVec3),
        ft: (DVec3, DVec3),
        mass: (f64, f64),
    ) {
        self.half(v, w, ft, mass);
        // No wrapping between rebuilds: pairs keep their frozen periodic image.
        *p += *v * self.dt;
    }
}

impl World {
    /// This step's kick.
    pub(super) fn kick_of_step(&self) -> Kick {
        Kick {
            dt: self.dt,
            g: self.gravity,
            rotation: self.rotation,
        }
    }

    /// The step's first half: the plates move, the grains get their first half kick and
    /// drift (unless the last gather gave it, `ahead`); returns how far they moved for the
    /// rebuild test.
    pub(super) fn drift_stage(&mut self, ahead: Option<Ahead>) -> Drift {
        if !self.ws.carry.is_current(&self.nlist, self.pos.len()) {
            self.fit_carry();
        }
        self.move_plates();
        let carried = self.carried();
        let grains = match ahead {
            None => self.kick_drift(carried),
            Some(a) => {
                let limit2 = self.ws.carry.limit2(self.nlist.skin, carried);
                match a.exceeds(carried, limit2) {
                    Some(true) => f64::INFINITY,
                    Some(false) => 0.0,
                    None => self.grain_displacement(carried),
                }
            }
        };
        let moved = self.plate_drift(carried).max(grains);
        Drift { moved, carried }
    }

    /// First half kick and drift in one pass; returns the largest squared displacement of a
    /// grain since the neighbour list was built, less what the carrying plate gives it.
    pub(super) fn kick_drift(&mut self, carried: DVec3) -> f64 {
        let kick = self.kick_of_step();
        let n = self.n_free;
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
                    kick.half_then_drift(
                        (&mut p[k], &mut v[k], &mut w[k]),
                        (force[i], torque[i]),
                        (inv_mass[i], inv_inertia[i]),
                    );
                    if have_ref {
                        worst = worst.max(carry.off2(p[k], reference[i], i, carried));
                    }
                }
                worst
            })
            .reduce(|| 0.0, f64::max)
    }

    /// The grains' displacement measure of [`kick_drift`](Self::kick_drift) alone, for a
    /// drift done ahead whose measure was too close to call.
    fn grain_displacement(&self, carried: DVec3) -> f64 {
        let reference = &self.nlist.reference;
        if reference.len() != self.pos.len() {
            return 0.0;
        }
        let carry = &self.ws.carry;
        self.pos[..self.n_free]
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, p)| {
                let base = c * CHUNK;
                p.iter().enumerate().fold(0.0f64, |worst, (k, &pk)| {
                    let i = base + k;
                    worst.max(carry.off2(pk, reference[i], i, carried))
                })
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Where the carrying plate would be next step at its present velocity (zero without
    /// one), the assumption of a drift done ahead.
    pub(super) fn carried_ahead(&self) -> DVec3 {
        let a = self.ws.carry.anchor;
        if self.ws.carry.share.is_empty() || a >= self.pos.len() {
            return DVec3::ZERO;
        }
        // The anchor's velocity is its plate's, set by this step's move, before the servo.
        self.domain
            .delta(self.nlist.reference[a], self.pos[a] + self.vel[a] * self.dt)
    }

    /// Second half kick (used when plane walls add forces after the gather).
    pub(super) fn kick(&mut self) {
        let kick = self.kick_of_step();
        let n = self.n_free;
        let (force, torque, inv_mass, inv_inertia) =
            (&self.force, &self.torque, &self.inv_mass, &self.inv_inertia);
        self.vel[..n]
            .par_chunks_mut(CHUNK)
            .zip(self.omega[..n].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (v, w))| {
                for k in 0..v.len() {
                    let i = c * CHUNK + k;
                    kick.half(
                        &mut v[k],
                        &mut w[k],
                        (force[i], torque[i]),
                        (inv_mass[i], inv_inertia[i]),
                    );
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v3() -> impl Strategy<Value = DVec3> {
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    proptest! {
        /// Whenever the measure ahead settles the test, it settles it as the exact measure
        /// does (computed as the drift computes it), for limits at, just beside and around
        /// the exact value, and plate displacements that change by nothing to a lot.
        #[test]
        fn a_settled_rebuild_test_is_the_exact_one(
            grains in prop::collection::vec((v3(), 0.0f64..=1.0), 1..40),
            scale in prop::sample::select(vec![1e-6, 1e-4, 1e-2, 1.0]),
            d_assumed in v3(),
            change in v3(),
            change_scale in prop::sample::select(vec![0.0, 1e-16, 1e-10, 1e-6, 1e-3]),
            at in -3i32..=3,
        ) {
            let d_assumed = d_assumed * scale;
            let d_true = d_assumed + change * scale * change_scale;
            let measure = |d: DVec3| grains.iter().fold(0.0f64, |worst, &(u, f)| {
                worst.max((u * scale - f * d).length_squared())
            });
            let ahead = Ahead { worst: measure(d_assumed), carried: d_assumed };
            let exact = measure(d_true);
            let ulps = |x: f64, n: i32| f64::from_bits((x.to_bits() as i64 + n as i64) as u64);
            for limit2 in [ulps(exact, at), exact * 0.5, exact * 2.0, 0.0, -1.0] {
                if let Some(verdict) = ahead.exceeds(d_true, limit2) {
                    prop_assert_eq!(verdict, exact > limit2, "limit2 {}", limit2);
                }
            }
        }
    }

    #[test]
    fn an_unchanged_plate_settles_all_but_the_edge() {
        let a = Ahead {
            worst: 1e-8,
            carried: DVec3::X * 1e-3,
        };
        assert_eq!(a.exceeds(a.carried, 2e-8), Some(false));
        assert_eq!(a.exceeds(a.carried, 0.5e-8), Some(true));
        assert_eq!(a.exceeds(a.carried, 1e-8), None);
        assert_eq!(a.exceeds(a.carried, -1.0), Some(true));
        // A plate that moved a skin's worth more than assumed decides nothing near it.
        assert_eq!(a.exceeds(a.carried + DVec3::Z * 1e-4, 1.1e-8), None);
    }
}
