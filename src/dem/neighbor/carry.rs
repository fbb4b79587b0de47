//! The displacement test that decides when a neighbour list is stale, with the spheres carried
//! by a moving plate.

use super::NeighborList;
use glam::DVec3;

/// The displacement test of a list whose spheres are carried by one moving plate.
///
/// A grain in plane shear drifts with the flow, so "no sphere moved half the skin" trips every
/// few steps near the driven plate although neighbours move together. The test here subtracts
/// from each sphere's displacement the share `f(z₀)` of the plate's displacement `d` that an
/// affine flow would give it, with f = clamp((z₀ − z_lo)/(z_hi − z_lo), 0, 1) of the build-time
/// height z₀ (z bounded). For any two spheres, |Δx_i − Δx_j| ≤ |u_i| + |u_j| + |d|·|z₀_i − z₀_j|/H
/// with u = Δx − f·d, H = z_hi − z_lo. A pair left out of the list was s₀ ≥ r_i + r_j + skin
/// apart, so it is now at least s₀(1 − |d|/H) − 2·max|u| apart, which grows with s₀ (the test
/// below implies |d| < H): at s₀ = r_i + r_j + skin it cannot touch while
/// 2·max|u| + |d|·(2 r_max + skin)/H < skin, nor at any larger s₀.
/// With d = 0 this is the usual max|Δx| < skin/2.
#[derive(Clone, Debug, Default)]
pub struct Carry {
    /// f of each sphere (empty: no carrying plate, the plain test).
    pub share: Vec<f64>,
    /// A sphere of the carrying plate; its displacement is the plate's.
    pub anchor: usize,
    /// (2 r_max + skin) / H.
    pub reach_over_height: f64,
    /// The build (`NeighborList::builds`) this was fitted to.
    pub build: u64,
}

impl Carry {
    /// Fits the shares to the list's reference positions. `carrier` is the moving plate's
    /// sphere range, `others` the spheres of fixed plates below it.
    pub fn fit(
        list: &NeighborList,
        radius: &[f64],
        carrier: std::ops::Range<usize>,
        others: &[std::ops::Range<usize>],
        n_free: usize,
    ) -> Carry {
        let reference = &list.reference;
        let empty = Carry {
            build: list.builds,
            ..Default::default()
        };
        if carrier.is_empty() || reference.len() != radius.len() || n_free == 0 {
            return empty;
        }
        let z_hi = reference[carrier.clone()]
            .iter()
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min);
        let z_lo = if others.iter().all(|r| r.is_empty()) {
            reference[..n_free]
                .iter()
                .map(|p| p.z)
                .fold(f64::INFINITY, f64::min)
        } else {
            others
                .iter()
                .flat_map(|r| reference[r.clone()].iter().map(|p| p.z))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let height = z_hi - z_lo;
        if height <= 0.0 || !height.is_finite() {
            return empty;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        Carry {
            share: reference
                .iter()
                .map(|p| ((p.z - z_lo) / height).clamp(0.0, 1.0))
                .collect(),
            anchor: carrier.start,
            reach_over_height: (2.0 * r_max + list.skin) / height,
            build: list.builds,
        }
    }

    pub fn is_current(&self, list: &NeighborList, n: usize) -> bool {
        self.build == list.builds && (self.share.is_empty() || self.share.len() == n)
    }

    /// The carried displacement of sphere i when the plate has moved by d.
    #[inline]
    pub fn of(&self, i: usize, d: DVec3) -> DVec3 {
        match self.share.get(i) {
            Some(&f) => f * d,
            None => DVec3::ZERO,
        }
    }

    /// Squared displacement of grain i, at `p`, from its reference `r`, less what the plate
    /// displaced by `d` gives it: the grains' term of the rebuild test (no minimum image, as
    /// grains are not wrapped between rebuilds).
    #[inline(always)]
    pub fn off2(&self, p: DVec3, r: DVec3, i: usize, d: DVec3) -> f64 {
        (p - r - self.of(i, d)).length_squared()
    }

    /// Squared bound on max|u| below which the list stays valid (negative: rebuild now).
    pub fn limit2(&self, skin: f64, d: DVec3) -> f64 {
        let limit = 0.5 * (skin - d.length() * self.reach_over_height);
        if limit <= 0.0 { -1.0 } else { limit * limit }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::domain::Domain;
    use rand::{Rng, SeedableRng};

    /// The carried test never lets a touching pair go unlisted, in a plug flow that is far
    /// from the affine one it assumes, and it keeps lists the plain test would have dropped.
    #[test]
    fn carried_displacement_test_never_misses_a_contact() {
        let domain = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.03, 0.03, 0.06),
            periodic: [true, true, false],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (n_free, n_plate) = (900, 100);
        let mut pos: Vec<DVec3> = (0..n_free)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(0.0..0.03),
                    rng.gen_range(0.0..0.03),
                    rng.gen_range(0.004..0.056),
                )
            })
            .collect();
        // Each grain drifts at its own velocity about the plug's, so grains close in on each
        // other and on both plates.
        let drift: Vec<DVec3> = (0..n_free)
            .map(|_| {
                DVec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ) * 3e-6
            })
            .collect();
        for k in 0..2 * n_plate {
            let z = if k < n_plate { 0.003 } else { 0.057 };
            pos.push(DVec3::new(
                rng.gen_range(0.0..0.03),
                rng.gen_range(0.0..0.03),
                z,
            ));
        }
        let radius: Vec<f64> = (0..pos.len())
            .map(|k| if k % 2 == 0 { 0.0015 } else { 0.002 })
            .collect();
        let bottom = n_free..n_free + n_plate;
        let top = n_free + n_plate..n_free + 2 * n_plate;
        let skin = 0.0005;
        let mut nl = NeighborList::new(skin);
        let (mut kept, mut checked) = (0, 0);
        let mut closest = f64::INFINITY;
        for _round in 0..10 {
            nl.build(&domain, &pos, &radius, |i, j| i < n_free || j < n_free);
            let carry = Carry::fit(
                &nl,
                &radius,
                top.clone(),
                std::slice::from_ref(&bottom),
                n_free,
            );
            assert_eq!(carry.share.len(), pos.len());
            let step = DVec3::new(0.0, 1e-5, -1e-6);
            let mut d = DVec3::ZERO;
            loop {
                d += step;
                for i in top.clone() {
                    pos[i] += step;
                }
                for i in 0..n_free {
                    // Slip at both plates (0.25 to 0.75 of the plate's speed), not the affine
                    // flow the test assumes.
                    let share = 0.25 + 0.5 * (pos[i].z / 0.06).clamp(0.0, 1.0);
                    pos[i] += share * step + drift[i];
                }
                let worst = (0..pos.len())
                    .map(|i| (pos[i] - nl.reference[i] - carry.of(i, d)).length_squared())
                    .fold(0.0, f64::max);
                if worst > carry.limit2(skin, d) {
                    break;
                }
                checked += 1;
                let plain = (0..pos.len())
                    .map(|i| (pos[i] - nl.reference[i]).length_squared())
                    .fold(0.0, f64::max);
                if plain > (0.5 * skin) * (0.5 * skin) {
                    kept += 1;
                }
                for i in 0..pos.len() {
                    for j in i + 1..pos.len() {
                        if (i >= n_free && j >= n_free) || nl.find(i, j as u32).is_some() {
                            continue;
                        }
                        let gap = domain.delta(pos[i], pos[j]).length() - radius[i] - radius[j];
                        assert!(gap > 0.0, "pair {i}–{j} touches unlisted");
                        closest = closest.min(gap);
                    }
                }
            }
            for p in &mut pos {
                *p = domain.wrap(*p);
            }
        }
        assert!(checked > 20, "{checked}");
        assert!(kept > 0, "the carried test never outlasted the plain one");
    }

    /// The bound is tight: in the two worst cases (two grains closing head-on; a vertical pair
    /// under affine compaction, where only the (2 r_max + skin)/H term sees it coming) the
    /// test trips within 2 % of the skin before the unlisted pair touches.
    #[test]
    fn carried_displacement_test_is_tight_in_its_worst_cases() {
        let domain = Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.1, 0.1, 0.1),
            periodic: [true, true, false],
        };
        let (r, skin) = (0.002, 0.0005);
        let reach = 2.0 * r + skin;
        let height = 0.08;
        // Grains 0, 1; sphere 2 a fixed bottom plate, sphere 3 the moving top plate.
        let cases: [(DVec3, DVec3, DVec3, DVec3); 2] = [
            // Head-on along y at mid-height, the plate still.
            (
                DVec3::new(0.05, 0.05, 0.05),
                DVec3::new(0.05, 0.05 + reach * 1.000_001, 0.05),
                DVec3::new(0.0, 2e-7, 0.0),
                DVec3::ZERO,
            ),
            // Stacked on z, compacted affinely by the top plate: u = 0 for both.
            (
                DVec3::new(0.05, 0.05, 0.04),
                DVec3::new(0.05, 0.05, 0.04 + reach * 1.000_001),
                DVec3::ZERO,
                DVec3::new(0.0, 0.0, -2e-6),
            ),
        ];
        for (k, (a, b, closing, plate_step)) in cases.into_iter().enumerate() {
            let mut pos = vec![
                a,
                b,
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(0.0, 0.0, height),
            ];
            let radius = vec![r; 4];
            let mut nl = NeighborList::new(skin);
            nl.build(&domain, &pos, &radius, |i, j| i < 2 || j < 2);
            assert!(nl.find(0, 1).is_none());
            let carry = Carry::fit(&nl, &radius, 3..4, std::slice::from_ref(&(2..3)), 2);
            let mut d = DVec3::ZERO;
            let gap = |pos: &[DVec3]| (pos[1] - pos[0]).length() - 2.0 * r;
            let mut last_gap = gap(&pos);
            for _ in 0..100_000 {
                let mut next = pos.clone();
                let nd = d + plate_step;
                next[3] += plate_step;
                for (g, p) in next.iter_mut().take(2).enumerate() {
                    let sign = if g == 0 { 1.0 } else { -1.0 };
                    *p += carry.of(g, plate_step) + sign * closing;
                }
                let worst = (0..4)
                    .map(|i| (next[i] - nl.reference[i] - carry.of(i, nd)).length_squared())
                    .fold(0.0, f64::max);
                if worst > carry.limit2(skin, nd) {
                    break;
                }
                pos = next;
                d = nd;
                last_gap = gap(&pos);
                assert!(last_gap > 0.0, "case {k}: the unlisted pair touches");
            }
            assert!(
                last_gap < 0.02 * skin,
                "case {k}: tripped {:.1} % of the skin early",
                100.0 * last_gap / skin
            );
        }
    }
}
