//! Fixed blocks of the pair list, each scattering its forces into its own small accumulator,
//! then merged per sphere in block order.
//!
//! A block is a fixed run of grain rows of the half list (its size never depends on the thread
//! count). Its pairs touch its own rows plus a few spheres beyond them (the next cell layer, the
//! plate spheres); each such sphere gets one accumulator slot. The pair loop of a block runs
//! sequentially and adds each contact to two slots, so no per-pair output has to go through
//! memory and come back; the merge then sums, for each sphere, the slots that name it in
//! ascending block order. Every floating-point sum is therefore in a fixed order, whatever the
//! number of threads.

use super::neighbor::NeighborList;
use rayon::prelude::*;

/// Grain rows per block (fixed: results must not depend on how many threads run).
pub const BLOCK_ROWS: usize = 1024;
/// Spheres per merge chunk.
pub const MERGE_CHUNK: usize = 1024;

/// One run of slots of block `block` that lands in a merge chunk.
#[derive(Clone, Copy, Debug, Default)]
struct MergeEntry {
    block: u32,
    slot_lo: u32,
    slot_hi: u32,
}

#[derive(Clone, Debug, Default)]
pub struct PairBlocks {
    /// First grain row of each block, plus the end (len = blocks + 1).
    row_bound: Vec<u32>,
    /// Accumulator slot of each pair's second sphere, local to the pair's block.
    pub local_j: Vec<u32>,
    /// Slots of block b: `slot_start[b]..slot_start[b+1]`; the first `rows` of them are the
    /// block's own rows, the rest are `extra[extra_start[b]..]`, ascending sphere indices.
    slot_start: Vec<u32>,
    extra_start: Vec<u32>,
    extra: Vec<u32>,
    /// Merge plan: entries of chunk c are `entries[entry_start[c]..entry_start[c+1]]`, in
    /// ascending block order.
    entry_start: Vec<u32>,
    entries: Vec<MergeEntry>,
    /// Which neighbour build (and sphere count) this plan was made for.
    built_for: Option<(u64, usize, usize)>,
}

impl PairBlocks {
    /// Whether the plan still describes `nlist` for `n` spheres.
    pub fn is_current(&self, nlist: &NeighborList, n: usize) -> bool {
        self.built_for == Some((nlist.builds, nlist.pairs.len(), n))
    }

    /// Builds the plan for the rows of `nlist` over `n` spheres (rows past the last pair are
    /// empty and belong to the last block).
    pub fn build(nlist: &NeighborList, n: usize) -> PairBlocks {
        let rows_used = (0..n)
            .rev()
            .find(|&i| nlist.row_start[i + 1] > nlist.row_start[i])
            .map_or(0, |i| i + 1);
        let blocks = rows_used.div_ceil(BLOCK_ROWS).max(1);
        let row_bound: Vec<u32> = (0..=blocks)
            .map(|b| (b * BLOCK_ROWS).min(rows_used) as u32)
            .collect();
        // Per block: its extra spheres (sorted, unique) and each pair's local slot.
        let per_block: Vec<(Vec<u32>, Vec<u32>)> = (0..blocks)
            .into_par_iter()
            .map(|b| {
                let (a, e) = (row_bound[b], row_bound[b + 1]);
                let pairs = &nlist.pairs
                    [nlist.row_start[a as usize] as usize..nlist.row_start[e as usize] as usize];
                let mut extra: Vec<u32> = pairs.iter().map(|p| p.j).filter(|&j| j >= e).collect();
                extra.sort_unstable();
                extra.dedup();
                let own = e - a;
                let local = pairs
                    .iter()
                    .map(|p| {
                        if p.j < e {
                            p.j - a
                        } else {
                            own + extra.binary_search(&p.j).expect("extra holds every j") as u32
                        }
                    })
                    .collect();
                (extra, local)
            })
            .collect();
        let mut slot_start = Vec::with_capacity(blocks + 1);
        let mut extra_start = Vec::with_capacity(blocks + 1);
        let mut extra = Vec::new();
        let mut local_j = Vec::with_capacity(nlist.pairs.len());
        slot_start.push(0u32);
        extra_start.push(0u32);
        for (b, (ex, local)) in per_block.iter().enumerate() {
            let own = row_bound[b + 1] - row_bound[b];
            slot_start.push(slot_start[b] + own + ex.len() as u32);
            extra.extend_from_slice(ex);
            extra_start.push(extra.len() as u32);
            local_j.extend_from_slice(local);
        }
        // Merge plan: walk blocks in ascending order, cutting their slot runs at chunk edges.
        let chunks = n.div_ceil(MERGE_CHUNK);
        let mut lists: Vec<Vec<MergeEntry>> = vec![Vec::new(); chunks];
        for b in 0..blocks {
            let (a, e) = (row_bound[b] as usize, row_bound[b + 1] as usize);
            let mut s = a;
            while s < e {
                let c = s / MERGE_CHUNK;
                let end = e.min((c + 1) * MERGE_CHUNK);
                lists[c].push(MergeEntry {
                    block: b as u32,
                    slot_lo: (s - a) as u32,
                    slot_hi: (end - a) as u32,
                });
                s = end;
            }
            let ex = &extra[extra_start[b] as usize..extra_start[b + 1] as usize];
            let own = (e - a) as u32;
            let mut k = 0;
            while k < ex.len() {
                let c = ex[k] as usize / MERGE_CHUNK;
                let mut end = k + 1;
                while end < ex.len() && ex[end] as usize / MERGE_CHUNK == c {
                    end += 1;
                }
                lists[c].push(MergeEntry {
                    block: b as u32,
                    slot_lo: own + k as u32,
                    slot_hi: own + end as u32,
                });
                k = end;
            }
        }
        let mut entry_start = Vec::with_capacity(chunks + 1);
        entry_start.push(0u32);
        let mut entries = Vec::new();
        for l in &lists {
            entries.extend_from_slice(l);
            entry_start.push(entries.len() as u32);
        }
        PairBlocks {
            row_bound,
            local_j,
            slot_start,
            extra_start,
            extra,
            entry_start,
            entries,
            built_for: Some((nlist.builds, nlist.pairs.len(), n)),
        }
    }

    pub fn blocks(&self) -> usize {
        self.row_bound.len() - 1
    }

    /// Total accumulator slots.
    pub fn slots(&self) -> usize {
        *self.slot_start.last().unwrap_or(&0) as usize
    }

    /// Grain rows `[a, e)` of block b.
    pub fn rows(&self, b: usize) -> (usize, usize) {
        (self.row_bound[b] as usize, self.row_bound[b + 1] as usize)
    }

    pub fn slot_range(&self, b: usize) -> (usize, usize) {
        (self.slot_start[b] as usize, self.slot_start[b + 1] as usize)
    }

    /// Sphere index of slot `s` (local) of block b.
    #[inline]
    fn sphere_of(&self, b: usize, s: usize) -> usize {
        let (a, e) = self.rows(b);
        if s < e - a {
            a + s
        } else {
            self.extra[self.extra_start[b] as usize + s - (e - a)] as usize
        }
    }

    /// Sums the block accumulators into `out[chunk]` per sphere, in ascending block order.
    /// `acc` holds the global slot array; `f(k, v)` folds slot value v into sphere k's total.
    pub fn merge_chunk<T: Copy>(&self, chunk: usize, acc: &[T], mut add: impl FnMut(usize, T)) {
        let (lo, hi) = (
            self.entry_start[chunk] as usize,
            self.entry_start[chunk + 1] as usize,
        );
        for e in &self.entries[lo..hi] {
            let b = e.block as usize;
            let base = self.slot_start[b] as usize;
            for s in e.slot_lo as usize..e.slot_hi as usize {
                add(self.sphere_of(b, s), acc[base + s]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::Domain;
    use glam::DVec3;
    use rand::{Rng, SeedableRng};

    /// Every pair's two slots name its two spheres, and every sphere a pair touches is merged
    /// exactly once per block that holds it.
    #[test]
    fn slots_map_back_to_the_pair_spheres() {
        let domain = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.05, 0.05, 0.2),
            periodic: [true, true, false],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 5000;
        let mut pos: Vec<DVec3> = (0..n)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..0.05),
                    rng.gen_range(0.0..0.05),
                    rng.gen_range(0.0..0.2),
                )
            })
            .collect();
        // z-order, like the engine's cell sort, so blocks are spatially compact.
        pos.sort_by(|a, b| a.z.total_cmp(&b.z));
        let radius = vec![0.002; n];
        let mut nl = NeighborList::new(0.0005);
        nl.build(&domain, &pos, &radius, |_, _| true);
        let plan = PairBlocks::build(&nl, n);
        assert!(plan.blocks() >= 4);
        for b in 0..plan.blocks() {
            let (a, e) = plan.rows(b);
            for k in nl.row_start[a] as usize..nl.row_start[e] as usize {
                let p = nl.pairs[k];
                assert_eq!(plan.sphere_of(b, p.i as usize - a), p.i as usize);
                assert_eq!(plan.sphere_of(b, plan.local_j[k] as usize), p.j as usize);
            }
        }
        // Each slot is merged once, into its own sphere.
        let slots: Vec<usize> = (0..plan.blocks())
            .flat_map(|b| {
                let plan = &plan;
                (0..plan.slot_range(b).1 - plan.slot_range(b).0).map(move |s| plan.sphere_of(b, s))
            })
            .collect();
        let mut seen = vec![0usize; slots.len()];
        for c in 0..n.div_ceil(MERGE_CHUNK) {
            let mut got = vec![];
            plan.merge_chunk(c, &(0..slots.len()).collect::<Vec<_>>(), |k, s| {
                assert_eq!(slots[s], k);
                assert_eq!(k / MERGE_CHUNK, c);
                got.push(s);
            });
            for s in got {
                seen[s] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
    }
}
