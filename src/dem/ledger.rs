//! The energy ledger (SPEC §7): the work the plates deliver and the energy the contacts
//! dissipate, accumulated at every step while it is on, so that an interval's balance
//! W_plates = D + ΔE_kin + ΔE_el can be closed from measured terms rather than estimated from
//! snapshots.
//!
//! Each contact's dissipation ([`contact_dissipation`](super::contact::contact_dissipation)) is
//! the work its force does at the synchronised velocities, so the pair loop records what the
//! force was ([`LedgerPair`]) and a pass after the second half kick prices it. It goes to the
//! strong or the weak network by its normal force against the mean normal force of all
//! contacts at the previous force evaluation (the running threshold; a snapshot's networks use
//! the mean of that snapshot). The ledger only reads the step's values: a run with it on
//! follows the same trajectory, bit for bit.

use glam::DVec3;

/// Dissipation by network.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Split {
    pub strong: f64,
    pub weak: f64,
}

impl Split {
    fn add(&mut self, strong: bool, e: f64) {
        if strong {
            self.strong += e;
        } else {
            self.weak += e;
        }
    }

    fn merged(a: Split, b: Split) -> Split {
        Split {
            strong: a.strong + b.strong,
            weak: a.weak + b.weak,
        }
    }
}

/// Totals since the ledger started, J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    /// Step at which it started (its totals count from there).
    pub since_step: u64,
    /// Work the plates did on the grains.
    pub plate_work: f64,
    /// Normal damping (with what the no-attraction clamp removes).
    pub normal: Split,
    /// Tangential: damping while sticking.
    pub tangential: Split,
    /// Tangential: Coulomb sliding while capped.
    pub sliding: Split,
    /// Grain–plane contacts (flat walls), which belong to neither network.
    pub planes: f64,
    /// Energy the tangential springs gained from their overlap-dependent stiffness (k_t ∝ δ^{1/2})
    /// rather than from work: a source of incremental Hertz–Mindlin, neither work nor
    /// dissipation, and part of the balance W + S = D + ΔE.
    pub stiffening: f64,
}

impl EnergyLedger {
    /// Everything dissipated.
    pub fn dissipation(&self) -> f64 {
        self.network(true) + self.network(false) + self.planes
    }

    /// What one network dissipated, by every mechanism.
    pub fn network(&self, strong: bool) -> f64 {
        let pick = |s: &Split| if strong { s.strong } else { s.weak };
        pick(&self.normal) + pick(&self.tangential) + pick(&self.sliding)
    }

    pub(crate) fn add_pairs(&mut self, t: &PairTally) {
        self.normal = Split::merged(self.normal, t.normal);
        self.tangential = Split::merged(self.tangential, t.tangential);
        self.sliding = Split::merged(self.sliding, t.sliding);
        self.stiffening += t.stiffening;
    }
}

/// What the pair loop records of one contact for the ledger's pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct LedgerPair {
    /// Unit normal i → j and the contact arms of i and j, m (zero: no contact).
    pub n: DVec3,
    pub arm_i: f64,
    pub arm_j: f64,
    /// Tangential force on i, N.
    pub tangential: DVec3,
    /// Normal force F_n and its Hertz part k_n δ^{3/2}, N.
    pub normal: f64,
    pub elastic: f64,
    /// Change of the tangential spring's energy over this evaluation, J.
    pub spring_stored: f64,
    /// Energy the overlap's change gave the old spring (k_t ∝ δ^{1/2}), J.
    pub stiffening: f64,
    pub strong: bool,
    pub sliding: bool,
}

/// The ledger's sums over some contacts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct PairTally {
    pub normal: Split,
    pub tangential: Split,
    pub sliding: Split,
    pub stiffening: f64,
}

impl PairTally {
    /// Adds one contact's normal and tangential dissipation.
    #[inline(always)]
    pub fn add(&mut self, rec: &LedgerPair, normal: f64, tangential: f64) {
        self.normal.add(rec.strong, normal);
        if rec.sliding {
            self.sliding.add(rec.strong, tangential);
        } else {
            self.tangential.add(rec.strong, tangential);
        }
        self.stiffening += rec.stiffening;
    }
}

/// The ledger and its running threshold, kept beside the world's state (never saved).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct LedgerState {
    pub totals: EnergyLedger,
    /// Mean normal force of the contacts at the last force evaluation, N.
    pub threshold: f64,
}

/// Work a rigid plate does on the grains at one step: −F·v dt, F the grains' force on it and v
/// its synchronised velocity, the mean of the velocities it moved at before and after the step's
/// force (velocity Verlet's F_k·v_k, as for the grains).
pub fn plate_step_work(force: DVec3, moved_at: DVec3, moves_at: DVec3, dt: f64) -> f64 {
    -force.dot(0.5 * (moved_at + moves_at)) * dt
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::validation::{Impact, test1, test3};

    /// The ledger's dissipation against the energy an isolated impact lost (no plates, so
    /// every joule lost must have been dissipated).
    fn closes(imp: &Impact, tol: f64) {
        let r = imp.run();
        assert!(r.energy_lost > 0.0, "the impact lost no energy: {r:?}");
        let rel = (r.dissipated - r.energy_lost).abs() / r.energy_lost;
        assert!(
            rel < tol,
            "ledger {:e} J vs lost {:e} J ({rel:e})",
            r.dissipated,
            r.energy_lost
        );
    }

    #[test]
    fn damped_impacts_on_a_plane_dissipate_what_they_lose() {
        for e in [0.3, 0.5, 0.9] {
            closes(&test3(e, 3.9, 0.05), 1e-3);
        }
    }

    #[test]
    fn a_sliding_oblique_impact_between_spheres_dissipates_what_it_loses() {
        // Glass spheres, e = 0.5, μ = 0.3: v_t far beyond 3.5 μ (1 + e) v_n slides throughout,
        // so damping, the clamp and the Coulomb reset all take part.
        let mut imp = test1(0.05);
        imp.material.restitution = 0.5;
        imp.material.tangential_restitution = 0.5;
        imp.material.friction = 0.3;
        imp.tangential = 10.0;
        imp.speed = 2.0;
        closes(&imp, 1e-3);
        // Sticking: a small tangential speed.
        imp.tangential = 0.2;
        closes(&imp, 1e-3);
    }

    #[test]
    fn the_balance_error_is_the_integrators_and_falls_as_dt_squared() {
        let err = |f: f64| {
            let mut imp = test1(f);
            imp.material.restitution = 0.5;
            imp.material.tangential_restitution = 0.5;
            imp.material.friction = 0.3;
            imp.tangential = 0.2;
            imp.speed = 2.0;
            let r = imp.run();
            ((r.dissipated - r.energy_lost) / r.energy_lost).abs()
        };
        let (coarse, fine) = (err(0.1), err(0.025));
        assert!(fine < coarse / 8.0, "dt/4 gave {fine:e} from {coarse:e}");
    }

    #[test]
    fn a_plate_pushing_into_resisting_grains_does_positive_work() {
        // The grains push back (+z on a plate above them) while it moves down: work > 0.
        let w = plate_step_work(DVec3::new(0.0, 0.0, 3.0), -DVec3::Z, -0.5 * DVec3::Z, 0.1);
        assert!((w - 0.225).abs() < 1e-15);
        // Sliding across (force normal to the motion) does none.
        assert_eq!(plate_step_work(DVec3::Z, DVec3::Y, DVec3::Y, 1.0), 0.0);
    }

    #[test]
    fn tallies_split_by_network_and_mechanism_and_merge_to_the_ledger() {
        let strong_stick = LedgerPair {
            strong: true,
            ..LedgerPair::default()
        };
        let weak_slide = LedgerPair {
            sliding: true,
            ..LedgerPair::default()
        };
        let mut a = PairTally::default();
        a.add(&strong_stick, 1.0, 2.0);
        let mut b = PairTally::default();
        b.add(&weak_slide, 1.0, 4.0);
        let mut l = EnergyLedger::default();
        l.add_pairs(&a);
        l.add_pairs(&b);
        assert_eq!(l.network(true), 3.0);
        assert_eq!(l.network(false), 5.0);
        assert_eq!(l.dissipation(), 8.0);
        assert_eq!((l.tangential.strong, l.sliding.weak), (2.0, 4.0));
    }
}
