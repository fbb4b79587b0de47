//! The kind table: contact constants per pair of sphere kinds.
//!
//! Spheres with the same (radius, mass) share their contact constants, so a packing of a few
//! sizes with its plates needs a small `n_kinds × n_kinds` table instead of one `PairParams`
//! per neighbour pair. The table entries come from [`pair_params`] with the same inputs as a
//! per-pair entry would, so forces are bitwise the same either way. With more than
//! [`MAX_KINDS`] kinds the constants are stored per pair.

use crate::dem::contact::{PairParams, pair_params};
use crate::dem::material::Material;
use crate::dem::neighbor::Pair;
use rayon::prelude::*;

/// Most distinct (radius, mass) kinds the table serves; beyond, constants go per pair.
pub const MAX_KINDS: usize = 16;

/// The contact constants of the current spheres and pairs (derived from radii and masses,
/// never saved).
#[derive(Clone, Debug, Default)]
pub struct PairConstants {
    /// Per neighbour pair, used only when there are too many kinds for the table.
    per_pair: Vec<PairParams>,
    /// Kind of each sphere: index of its (radius, mass) among the distinct ones.
    kinds: Vec<u8>,
    /// Constants of kinds a and b at `a * n_kinds + b` (empty: per-pair constants).
    table: Vec<PairParams>,
    n_kinds: usize,
}

impl PairConstants {
    /// Recomputes the constants for these spheres and pairs.
    pub fn refresh(&mut self, radius: &[f64], mass: &[f64], mat: &Material, pairs: &[Pair]) {
        let mut reps: Vec<(f64, f64)> = Vec::new();
        self.kinds.clear();
        for (&r, &m) in radius.iter().zip(mass) {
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
        if !reps.is_empty() || radius.is_empty() {
            self.n_kinds = reps.len();
            self.table = reps
                .iter()
                .flat_map(|&(ra, ma)| {
                    reps.iter()
                        .map(move |&(rb, mb)| pair_params(ra, rb, ma, mb, mat, mat))
                })
                .collect();
            self.per_pair.clear();
        } else {
            self.kinds.clear();
            self.table.clear();
            self.n_kinds = 0;
            self.per_pair = pairs
                .par_iter()
                .map(|p| {
                    let (i, j) = (p.i as usize, p.j as usize);
                    pair_params(radius[i], radius[j], mass[i], mass[j], mat, mat)
                })
                .collect();
        }
    }

    /// Whether the constants describe `spheres` spheres and `pairs` pairs.
    pub fn is_current(&self, spheres: usize, pairs: usize) -> bool {
        if self.table.is_empty() {
            self.per_pair.len() == pairs && self.kinds.is_empty()
        } else {
            self.kinds.len() == spheres
        }
    }

    /// Number of kinds in the table (0: constants per pair).
    #[cfg(test)]
    pub fn n_kinds(&self) -> usize {
        self.n_kinds
    }

    /// The lookup the pair loop uses.
    pub fn source(&self) -> ParamSource<'_> {
        if self.table.is_empty() {
            ParamSource::PerPair(&self.per_pair)
        } else {
            ParamSource::Table {
                kinds: &self.kinds,
                table: &self.table,
                n: self.n_kinds,
            }
        }
    }
}

/// Where a pair's contact constants come from.
#[derive(Clone, Copy)]
pub enum ParamSource<'a> {
    Table {
        kinds: &'a [u8],
        table: &'a [PairParams],
        n: usize,
    },
    PerPair(&'a [PairParams]),
}

impl ParamSource<'_> {
    /// Constants of pair `k` between spheres i and j.
    #[inline(always)]
    pub fn get(&self, i: usize, j: usize, k: usize) -> PairParams {
        match *self {
            ParamSource::Table { kinds, table, n } => {
                table[kinds[i] as usize * n + kinds[j] as usize]
            }
            ParamSource::PerPair(p) => p[k],
        }
    }
}
