//! Neighbour rebuilds: when the grains have moved far enough that a pair outside the list could
//! touch, the list is rebuilt, positions are wrapped into the box, the grains are renumbered in
//! cell order now and then, and the tangential springs follow their pairs to the new list.
//!
//! The displacement test lets the top plate carry the grains (see [`Carry`]), so that steady
//! shear does not rebuild at every skin's worth of plate travel.

use super::integrate::Drift;
use super::{Body, World};
use crate::dem::neighbor::{Carry, find_in_rows};
use crate::dem::walls::Plate;
use glam::DVec3;
use rayon::prelude::*;

impl World {
    /// The neighbour stage: rebuilds the list when the drift stage says it may be stale.
    pub(super) fn neighbor_stage(&mut self, drift: Drift) {
        let limit2 = self.ws.carry.limit2(self.nlist.skin, drift.carried);
        if drift.moved > limit2 || self.nlist.reference.len() != self.pos.len() {
            self.rebuild_neighbors();
        }
    }

    /// The carrying plate's displacement since the last build (zero without one).
    pub(super) fn carried(&self) -> DVec3 {
        let a = self.ws.carry.anchor;
        if self.ws.carry.share.is_empty() || a >= self.pos.len() {
            return DVec3::ZERO;
        }
        self.domain.delta(self.nlist.reference[a], self.pos[a])
    }

    /// Fits the displacement test to the current build: the top plate, when z is bounded and
    /// the plates lie on z, carries the grains.
    pub(super) fn fit_carry(&mut self) {
        let top = (!self.domain.periodic[2])
            .then(|| {
                (0..self.plates.len())
                    .max_by(|&a, &b| self.plates[a].origin.z.total_cmp(&self.plates[b].origin.z))
            })
            .flatten();
        self.ws.carry = match top {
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

    /// The largest squared displacement of a plate sphere since the neighbour list was built,
    /// less what the carrying plate (displaced by `carried`) gives it.
    pub(super) fn plate_drift(&self, carried: DVec3) -> f64 {
        if self.nlist.reference.len() != self.pos.len() {
            return 0.0;
        }
        let mut worst = 0.0f64;
        for plate in &self.plates {
            for s in plate.first..plate.first + plate.count {
                let u = self.domain.delta(self.nlist.reference[s], self.pos[s])
                    - self.ws.carry.of(s, carried);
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
        // The old list is read while the new one is built into the spare's memory.
        let old = if self.tangential {
            let spare = &mut self.ws.spare;
            Some((
                std::mem::replace(&mut self.nlist.pairs, std::mem::take(&mut spare.pairs)),
                std::mem::replace(
                    &mut self.nlist.row_start,
                    std::mem::take(&mut spare.row_start),
                ),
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
        self.ws
            .params
            .refresh(&self.radius, &self.mass, &self.material, &self.nlist.pairs);
        if let Some((old_pairs, old_rows, old_springs)) = old {
            let find = |i: usize, j: u32| find_in_rows(&old_pairs, &old_rows, i, j);
            let perm = perm.as_deref();
            let mut springs = std::mem::take(&mut self.ws.spare.springs);
            self.nlist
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
                .collect_into_vec(&mut springs);
            self.springs = springs;
            self.ws.spare = super::workspace::Spare {
                pairs: old_pairs,
                row_start: old_rows,
                springs: old_springs,
            };
        }
        // Surviving springs sit at new indices: let the next evaluation check them all.
        self.ws.reset_touch(self.nlist.pairs.len());
        self.fit_workspace();
        self.fit_carry();
    }

    /// Reorders the free grains by grid cell (plate spheres keep their place). Returns
    /// `perm[new] = old` for sphere indices, or None when the order did not change.
    pub(super) fn sort_grains_by_cell(&mut self) -> Option<Vec<u32>> {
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
}
