//! The step's workspace: every scratch buffer the pipeline reuses from step to step.
//!
//! It sits beside the saved state in [`World`](super::World) as one value, is never saved,
//! and is rebuilt from the state by [`Workspace::fit`] (after a rebuild, or after a checkpoint
//! is loaded), so that a resumed run steps exactly as the uninterrupted one.

use super::integrate::Ahead;
use super::kinds::PairConstants;
use crate::dem::blocks::PairBlocks;
use crate::dem::ledger::LedgerPair;
use crate::dem::material::Material;
use crate::dem::neighbor::{Carry, NeighborList, Pair};
use glam::DVec3;

#[derive(Clone, Debug, Default)]
pub struct Workspace {
    /// Contact constants of the current spheres and pairs (kind table or per pair).
    pub params: PairConstants,
    /// Force on the first grain of each pair at the last evaluation (read by snapshots).
    pub pair_f: Vec<DVec3>,
    /// 1 where the pair touched at the last force evaluation.
    pub pair_touch: Vec<u8>,
    /// How the pair list is cut into blocks that scatter into their own accumulators.
    pub blocks: PairBlocks,
    /// Block accumulators: force and torque per slot.
    pub acc: Vec<[DVec3; 2]>,
    /// How the driven plate carries the grains in the displacement test (derived from the
    /// list's reference positions, so a resumed run rebuilds at the same steps).
    pub carry: Carry,
    /// The energy ledger's record of each pair's and each grain–plane contact's last
    /// evaluation (empty while the ledger is off).
    pub ledger_pairs: Vec<LedgerPair>,
    pub plane_ledger: Vec<LedgerPair>,
    /// The grains' displacement measure of a drift done ahead by the last gather (only
    /// between two steps of [`World::advance`](super::World::advance)).
    pub ahead: Option<Ahead>,
    /// The list and springs of the build before last, whose memory the next rebuild refills.
    pub spare: Spare,
}

/// Buffers a rebuild writes the new list and springs into while it reads the old ones: kept
/// from rebuild to rebuild, so that a big list does not fault in fresh pages each time (above
/// 32 MB the system allocator maps new memory for every allocation). They hold about 40 B a
/// listed pair for good, which the rebuild needed at its peak anyway; without friction they
/// stay empty (the list is then rebuilt in its own memory).
#[derive(Debug, Default)]
pub struct Spare {
    pub pairs: Vec<Pair>,
    pub row_start: Vec<u32>,
    pub springs: Vec<DVec3>,
}

/// Only capacity: a copy starts without it.
impl Clone for Spare {
    fn clone(&self) -> Spare {
        Spare::default()
    }
}

impl Workspace {
    /// Sizes the per-pair scratch, the contact constants and the block plan to the current
    /// spheres and neighbour list (a no-op when they already fit).
    pub fn fit(&mut self, nlist: &NeighborList, radius: &[f64], mass: &[f64], mat: &Material) {
        let n = radius.len();
        let np = nlist.pairs.len();
        if !self.params.is_current(n, np) {
            self.params.refresh(radius, mass, mat, &nlist.pairs);
        }
        if self.pair_f.len() != np {
            self.pair_f.clear();
            self.pair_f.resize(np, DVec3::ZERO);
        }
        if self.pair_touch.len() != np {
            // Unknown history: 1 makes the next evaluation look at every spring.
            self.pair_touch.clear();
            self.pair_touch.resize(np, 1);
        }
        if !self.blocks.is_current(nlist, n) {
            self.blocks = PairBlocks::build(nlist, n);
            // Every block zeroes its slots before it adds to them, so only the length matters.
            self.acc.resize(self.blocks.slots(), [DVec3::ZERO; 2]);
        }
    }

    /// Sizes the ledger's records (fresh, so that a pair never reads another's record).
    pub fn fit_ledger(&mut self, pairs: usize, plane_contacts: usize) {
        if self.ledger_pairs.len() != pairs {
            self.ledger_pairs.clear();
            self.ledger_pairs.resize(pairs, LedgerPair::default());
        }
        if self.plane_ledger.len() != plane_contacts {
            self.plane_ledger.clear();
            self.plane_ledger
                .resize(plane_contacts, LedgerPair::default());
        }
    }

    /// Marks every pair as possibly touching, so that the next evaluation checks all springs
    /// (surviving springs sit at new indices after a rebuild).
    pub fn reset_touch(&mut self, pairs: usize) {
        self.pair_touch.clear();
        self.pair_touch.resize(pairs, 1);
    }
}
