//! The energy ledger's pass (see [`crate::dem::ledger`]): after the second half kick, when the
//! velocities are synchronised with the positions the forces were evaluated at, it prices each
//! recorded contact (its force times the contact-point velocity, less what its springs stored)
//! and the plates' work, in fixed chunks summed in order so that the totals do not depend on
//! the thread count.

use super::{Body, World};
use crate::dem::contact::contact_dissipation;
use crate::dem::ledger::{LedgerPair, PairTally, plate_step_work};
use glam::DVec3;
use rayon::prelude::*;

/// What the recorded contact `rec` dissipated, at normal `n` and relative velocity `v_rel`.
#[inline(always)]
fn priced(rec: &LedgerPair, n: DVec3, v_rel: DVec3, dt: f64) -> (f64, f64) {
    contact_dissipation(
        rec.normal,
        rec.elastic,
        rec.tangential,
        rec.spring_stored,
        n,
        v_rel,
        dt,
    )
}

/// Pairs per work unit of the pass (fixed: sums must not depend on the threads).
const PASS_CHUNK: usize = 4096;

impl World {
    /// Prices the step's contacts and plate work; `moved_at` holds each plate's velocity
    /// during this step's drift (the servo has set the next one since).
    pub(super) fn ledger_pass(&mut self, moved_at: &[DVec3]) {
        let dt = self.dt;
        // Plate spheres move at the plate's synchronised velocity.
        let synced: Vec<DVec3> = moved_at
            .iter()
            .zip(&self.plates)
            .map(|(a, p)| 0.5 * (*a + p.velocity))
            .collect();
        let (vel, omega, body) = (&self.vel, &self.omega, &self.body);
        let velocity = |i: usize| match body[i] {
            Body::Free => vel[i],
            Body::Plate(k) => synced[k as usize],
        };
        let pairs = &self.nlist.pairs;
        let touch = &self.ws.pair_touch;
        let recs = &self.ws.ledger_pairs;
        let tallies: Vec<PairTally> = recs
            .par_chunks(PASS_CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut t = PairTally::default();
                for (q, rec) in chunk.iter().enumerate() {
                    let k = c * PASS_CHUNK + q;
                    if touch[k] == 0 {
                        continue;
                    }
                    let p = pairs[k];
                    let (i, j) = (p.i as usize, p.j as usize);
                    let n = rec.n;
                    let v_rel = velocity(i) - velocity(j)
                        + (rec.arm_i * omega[i] + rec.arm_j * omega[j]).cross(n);
                    let (dn, dtan) = priced(rec, n, v_rel, dt);
                    t.add(rec, dn, dtan);
                }
                t
            })
            .collect();
        let planes = self.plane_pass();
        let plate_work: f64 = self
            .plates
            .iter()
            .zip(moved_at)
            .map(|(p, a)| plate_step_work(p.force, *a, p.velocity, dt))
            .sum();
        let Some(l) = self.ledger.as_mut() else {
            return;
        };
        for t in &tallies {
            l.totals.add_pairs(t);
        }
        l.totals.planes += planes.0;
        l.totals.stiffening += planes.1;
        l.totals.plate_work += plate_work;
    }

    /// What the grain–plane contacts dissipated at this step (static planes do no work), and
    /// the stiffening of their springs.
    fn plane_pass(&self) -> (f64, f64) {
        let np = self.planes.len();
        if np == 0 {
            return (0.0, 0.0);
        }
        let dt = self.dt;
        let parts: Vec<(f64, f64)> = self
            .ws
            .plane_ledger
            .par_chunks(PASS_CHUNK * np)
            .enumerate()
            .map(|(c, chunk)| {
                let (mut lost, mut stiffening) = (0.0, 0.0);
                for (q, recs) in chunk.chunks(np).enumerate() {
                    let i = c * PASS_CHUNK + q;
                    // A record of no contact is all zeros and prices to zero.
                    for rec in recs {
                        let n = rec.n;
                        let v_rel = self.vel[i] + rec.arm_i * self.omega[i].cross(n);
                        let (dn, dtan) = priced(rec, n, v_rel, dt);
                        lost += dn + dtan;
                        stiffening += rec.stiffening;
                    }
                }
                (lost, stiffening)
            })
            .collect();
        parts
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y))
    }
}
