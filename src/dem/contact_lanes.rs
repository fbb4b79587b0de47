//! The contact law of [`crate::dem::contact`] on [`LANES`] touching pairs at once, for the pair
//! loop's fast path.
//!
//! Each lane does exactly the floating-point operations of [`contact_force`](super::contact::contact_force)
//! and of the pair loop's geometry, in the same order (no fused multiply-adds: Rust never
//! contracts them), and the branches of the scalar law (the no-attraction clamp, the three cases
//! of the spring rotation, the Coulomb cap) become selects between values computed the same way.
//! A value that no lane of a batch selects (the exact turn factor, the capped force) is not
//! computed.
//! So every lane is bitwise the scalar result; the tests below check it on random and edge
//! cases, and the engine's tests check whole trajectories. The arrays are plain `[f64; LANES]`
//! so that the compiler turns each operation into vector instructions of whatever width the
//! target has (AVX2, AVX-512, or SSE2 for a portable build).

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Pairs evaluated together.
pub const LANES: usize = 8;

/// One f64 per lane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lanes(pub [f64; LANES]);

/// One flag per lane.
pub type Mask = [bool; LANES];

impl Lanes {
    #[inline(always)]
    pub fn splat(v: f64) -> Lanes {
        Lanes([v; LANES])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Lanes {
        Lanes(std::array::from_fn(|l| f(self.0[l])))
    }
    #[inline(always)]
    fn zip(self, o: Lanes, f: impl Fn(f64, f64) -> f64) -> Lanes {
        Lanes(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }
    #[inline(always)]
    pub fn sqrt(self) -> Lanes {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    pub fn max(self, o: Lanes) -> Lanes {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    pub fn min(self, o: Lanes) -> Lanes {
        self.zip(o, f64::min)
    }
    #[inline(always)]
    pub fn lt(self, o: Lanes) -> Mask {
        std::array::from_fn(|l| self.0[l] < o.0[l])
    }
    #[inline(always)]
    pub fn gt(self, o: Lanes) -> Mask {
        std::array::from_fn(|l| self.0[l] > o.0[l])
    }
    #[inline(always)]
    pub fn eq(self, o: Lanes) -> Mask {
        std::array::from_fn(|l| self.0[l] == o.0[l])
    }
}

/// Lane-wise `if m { a } else { b }`.
#[inline(always)]
pub fn select(m: Mask, a: Lanes, b: Lanes) -> Lanes {
    Lanes(std::array::from_fn(|l| if m[l] { a.0[l] } else { b.0[l] }))
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        self.map(|a| -a)
    }
}

/// A 3-vector per lane (structure of arrays).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V3 {
    pub x: Lanes,
    pub y: Lanes,
    pub z: Lanes,
}

impl V3 {
    #[inline(always)]
    fn zip(self, o: V3, f: impl Fn(Lanes, Lanes) -> Lanes) -> V3 {
        V3 {
            x: f(self.x, o.x),
            y: f(self.y, o.y),
            z: f(self.z, o.z),
        }
    }
    /// `s * self`, as glam's `f64 * DVec3`.
    #[inline(always)]
    pub fn scale(self, s: Lanes) -> V3 {
        V3 {
            x: s * self.x,
            y: s * self.y,
            z: s * self.z,
        }
    }
    /// As glam's `dot`: (x x' + y y') + z z'.
    #[inline(always)]
    pub fn dot(self, o: V3) -> Lanes {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    /// As glam's `cross`.
    #[inline(always)]
    pub fn cross(self, o: V3) -> V3 {
        V3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    /// Lane `l` as a vector.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    /// Sets lane `l` to `v`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, v: DVec3) {
        self.x.0[l] = v.x;
        self.y.0[l] = v.y;
        self.z.0[l] = v.z;
    }
    #[inline(always)]
    pub fn select(m: Mask, a: V3, b: V3) -> V3 {
        V3 {
            x: select(m, a.x, b.x),
            y: select(m, a.y, b.y),
            z: select(m, a.z, b.z),
        }
    }
}

impl Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        self.zip(o, |a, b| a + b)
    }
}

impl Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        self.zip(o, |a, b| a - b)
    }
}

/// The inputs of [`LANES`] touching pairs (i, j): centre offset `d` = x_j − x_i (with its
/// periodic shift) and its squared length, radii, velocities, spins, the pair's tangential
/// spring and its contact constants.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairLanes {
    pub d: V3,
    pub dist2: Lanes,
    pub ri: Lanes,
    pub rj: Lanes,
    pub vi: V3,
    pub vj: V3,
    pub wi: V3,
    pub wj: V3,
    pub spring: V3,
    pub kn: Lanes,
    pub kt: Lanes,
    pub eta_n: Lanes,
    pub eta_t: Lanes,
    pub mu: Lanes,
}

/// What the pair loop keeps of each lane: the force on i, the torques on i and j, the new
/// spring, and the overlap.
#[derive(Clone, Copy, Debug, Default)]
pub struct LaneOut {
    pub f: V3,
    pub ti: V3,
    pub tj: V3,
    pub spring: V3,
    pub overlap: Lanes,
}

/// The contact law on every lane (all must touch: dist2 < (r_i + r_j)²), with tangential
/// springs (μ > 0), over a step `dt`.
#[inline(always)]
pub fn contact_lanes(p: &PairLanes, dt: f64) -> LaneOut {
    let zero = Lanes::splat(0.0);
    let half = Lanes::splat(0.5);
    // Geometry (the pair loop's): normal, overlap, lever arms, contact-point velocity.
    let dist = p.dist2.sqrt();
    let n = p.d.scale(Lanes::splat(1.0) / dist);
    let overlap = (p.ri + p.rj) - dist;
    let ai = p.ri - half * overlap;
    let aj = p.rj - half * overlap;
    let v_rel = (p.vi - p.vj) + (p.wi.scale(ai) + p.wj.scale(aj)).cross(n);
    // Normal: Hertz spring and Tsuji damping, never attractive.
    let sqrt_ov = overlap.sqrt();
    let quarter = sqrt_ov.sqrt();
    let v_n = v_rel.dot(n);
    let elastic = p.kn * overlap * sqrt_ov;
    let damping = p.eta_n * quarter * v_n;
    let normal = (elastic + damping).max(zero);
    let force_n = n.scale(-normal);
    // The spring turned into the tangent plane, then stretched by this step's slip.
    let v_t = v_rel - n.scale(v_n);
    let s = p.spring;
    let len2 = s.dot(s);
    let sn = s.dot(n);
    let projected = s - n.scale(sn);
    let e = sn * sn / len2;
    let series = Lanes::splat(1.0) + e * (half + Lanes::splat(0.375) * e);
    let exact = {
        // Only a spring turned far out of the tangent plane needs the exact factor; one step's
        // turn leaves e far below 1e-4, so most batches skip its division and root.
        let needed: Mask =
            std::array::from_fn(|l| len2.0[l] != 0.0 && (1e-4..1.0 - 1e-12).contains(&e.0[l]));
        if needed.iter().any(|&x| x) {
            (Lanes::splat(1.0) / (Lanes::splat(1.0) - e)).sqrt()
        } else {
            Lanes::splat(0.0)
        }
    };
    let turned = V3::select(
        e.lt(Lanes::splat(1e-4)),
        projected.scale(series),
        V3::select(
            e.lt(Lanes::splat(1.0 - 1e-12)),
            projected.scale(exact),
            V3::default(),
        ),
    );
    let turned = V3::select(len2.eq(zero), s, turned);
    let spring = turned + v_t.scale(Lanes::splat(dt));
    // Tangential: Mindlin spring and damping, capped at μ F_n with the spring reset to match.
    let ks = p.kt * sqrt_ov;
    let trial = spring.scale(-ks) - v_t.scale(p.eta_t * quarter);
    let cap = p.mu * normal;
    let t2 = trial.dot(trial);
    let sliding = t2.gt(cap * cap);
    // Most batches have no sliding lane, and skip the cap's root and divisions.
    let (ft, spring) = if sliding.iter().any(|&x| x) {
        let capped = trial.scale(cap / t2.sqrt());
        let degenerate = t2.eq(zero);
        let ft = V3::select(
            sliding,
            V3::select(degenerate, V3::default(), capped),
            trial,
        );
        let spring_capped = V3::select(degenerate, spring, capped.scale(Lanes::splat(-1.0) / ks));
        (ft, V3::select(sliding, spring_capped, spring))
    } else {
        (trial, spring)
    };
    let g = n.cross(ft);
    LaneOut {
        f: force_n + ft,
        ti: g.scale(ai),
        tj: g.scale(aj),
        spring,
        overlap,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::{PairParams, contact_arm, contact_force, pair_params};
    use crate::dem::material::{Material, sphere_mass};
    use rand::{Rng, SeedableRng};

    /// One pair through the scalar path, as the pair loop does it.
    struct Scalar {
        f: DVec3,
        ti: DVec3,
        tj: DVec3,
        spring: DVec3,
        overlap: f64,
        sliding: bool,
        normal: f64,
    }

    #[allow(clippy::too_many_arguments)]
    fn scalar(
        d: DVec3,
        ri: f64,
        rj: f64,
        v: [DVec3; 4],
        spring: DVec3,
        p: &PairParams,
        dt: f64,
    ) -> Scalar {
        let dist = d.length_squared().sqrt();
        let n = d * (1.0 / dist);
        let overlap = ri + rj - dist;
        let ai = contact_arm(ri, overlap);
        let aj = contact_arm(rj, overlap);
        let v_rel = v[0] - v[1] + (ai * v[2] + aj * v[3]).cross(n);
        let mut s = spring;
        let c = contact_force(p, n, overlap, v_rel, Some(&mut s), dt);
        let g = n.cross(c.tangential);
        Scalar {
            f: c.force,
            ti: ai * g,
            tj: aj * g,
            spring: s,
            overlap,
            sliding: c.sliding,
            normal: c.normal,
        }
    }

    fn dir_of(p: &PairLanes, l: usize) -> DVec3 {
        let d = p.d.lane(l);
        d * (1.0 / d.length_squared().sqrt())
    }

    fn bits(v: DVec3) -> [u64; 3] {
        v.to_array().map(f64::to_bits)
    }

    /// Random touching pairs, with springs from zero to far beyond the cap, some along the
    /// normal, some exactly zero, approaching and separating fast (the clamp). Half the batches
    /// are calm, as in steady flow (slow, springs in the tangent plane), with at most one wild
    /// lane: so batches where no lane needs the exact turn or the cap are covered, and batches
    /// where one lane alone does.
    #[test]
    fn every_lane_is_bitwise_the_scalar_law() {
        let m = Material::SEED;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let dt = 5e-6;
        let mut cases = 0;
        // Sticking, sliding, clamped normal force; spring turned by the series, exactly, or
        // dropped (along the normal); no spring.
        let mut seen = [0usize; 7];
        // Batches with no lane, and with some lanes, that turn exactly or slide.
        let mut batches = [0usize; 4];
        for _ in 0..4000 {
            let mut p = PairLanes::default();
            let mut want = vec![];
            let calm = rng.gen_bool(0.5);
            let wild_lane = rng.gen_range(0..2 * LANES);
            for l in 0..LANES {
                let wild = !calm || l == wild_lane;
                let ri = rng.gen_range(0.002..0.005);
                let rj = rng.gen_range(0.002..0.005);
                let dir = DVec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                )
                .normalize_or(DVec3::X);
                let overlap = (ri + rj) * rng.gen_range(1e-6..2e-2);
                let d = dir * (ri + rj - overlap);
                let speed = if wild {
                    [0.0, 1e-3, 0.1, 3.0][rng.gen_range(0..4)]
                } else {
                    [0.0, 1e-6, 1e-4][rng.gen_range(0..3)]
                };
                let rv = |rng: &mut rand_chacha::ChaCha8Rng, s: f64| {
                    DVec3::new(
                        rng.gen_range(-s..s),
                        rng.gen_range(-s..s),
                        rng.gen_range(-s..s),
                    )
                };
                let v = [
                    rv(&mut rng, speed + 1e-12),
                    rv(&mut rng, speed + 1e-12),
                    rv(&mut rng, 100.0 * speed + 1e-12),
                    rv(&mut rng, 100.0 * speed + 1e-12),
                ];
                let tangent = dir.any_orthonormal_vector();
                let spring = match if wild { rng.gen_range(0..5) } else { 5 } {
                    5 => tangent * rng.gen_range(1e-9..1e-7) + dir * rng.gen_range(-1e-12..1e-12),
                    0 => DVec3::ZERO,
                    1 => dir * rng.gen_range(1e-7..1e-5),
                    2 => rv(&mut rng, 1e-3),
                    _ => rv(&mut rng, 1e-6),
                };
                let (mi, mj) = (sphere_mass(ri, &m), sphere_mass(rj, &m));
                let pp = pair_params(ri, rj, mi, mj, &m, &m);
                p.d.set_lane(l, d);
                p.dist2.0[l] = d.length_squared();
                p.ri.0[l] = ri;
                p.rj.0[l] = rj;
                p.vi.set_lane(l, v[0]);
                p.vj.set_lane(l, v[1]);
                p.wi.set_lane(l, v[2]);
                p.wj.set_lane(l, v[3]);
                p.spring.set_lane(l, spring);
                p.kn.0[l] = pp.kn;
                p.kt.0[l] = pp.kt;
                p.eta_n.0[l] = pp.eta_n;
                p.eta_t.0[l] = pp.eta_t;
                p.mu.0[l] = pp.mu;
                want.push(scalar(d, ri, rj, v, spring, &pp, dt));
            }
            let got = contact_lanes(&p, dt);
            let exact = (0..LANES).any(|l| {
                let s0 = p.spring.lane(l);
                let e = s0.dot(dir_of(&p, l)).powi(2) / s0.length_squared();
                s0 != DVec3::ZERO && (1e-4..1.0 - 1e-12).contains(&e)
            });
            batches[exact as usize] += 1;
            batches[2 + want.iter().any(|w| w.sliding) as usize] += 1;
            for (l, w) in want.iter().enumerate() {
                assert_eq!(bits(got.f.lane(l)), bits(w.f), "force, lane {l}");
                assert_eq!(bits(got.ti.lane(l)), bits(w.ti), "torque i, lane {l}");
                assert_eq!(bits(got.tj.lane(l)), bits(w.tj), "torque j, lane {l}");
                assert_eq!(bits(got.spring.lane(l)), bits(w.spring), "spring, lane {l}");
                assert_eq!(got.overlap.0[l].to_bits(), w.overlap.to_bits());
                seen[0] += !w.sliding as usize;
                seen[1] += w.sliding as usize;
                seen[2] += (w.normal == 0.0) as usize;
                let s0 = p.spring.lane(l);
                if s0 == DVec3::ZERO {
                    seen[6] += 1;
                } else {
                    let e = s0.dot(dir_of(&p, l)).powi(2) / s0.length_squared();
                    seen[if e < 1e-4 {
                        3
                    } else if e < 1.0 - 1e-12 {
                        4
                    } else {
                        5
                    }] += 1;
                }
                cases += 1;
            }
        }
        assert_eq!(cases, 4000 * LANES);
        assert!(
            seen.iter().all(|&c| c > 0),
            "every branch reached: {seen:?}"
        );
        assert!(
            batches.iter().all(|&c| c > 100),
            "batches with and without an exact turn, with and without a sliding lane: {batches:?}"
        );
    }
}
