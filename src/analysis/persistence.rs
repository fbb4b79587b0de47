//! How long a grain keeps its LFFS under shear (claim 2, reading b): the per-grain
//! autocorrelation C(Δγ) across snapshots, the strain over which it decorrelates, and the share
//! of grains whose LFFS changes by more than one standard deviation of the distribution within
//! a given strain.
//!
//! C at a lag of l snapshots: the Pearson coefficient, over the grains present (finite value)
//! in both snapshots k and k + l (matched by id), of their values, averaged over every k; its
//! strain is the mean strain difference of those pairs. A frozen packing gives 1 at every lag,
//! a packing whose values are reshuffled between snapshots gives ≈ 0. The decorrelation strain
//! is where C first falls below 1/e (C = 1 at Δγ = 0; linear between lags).

use super::claims::{Claim, Verdict};
use super::stats::{pearson, sd};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// One snapshot's values, by grain id.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub strain: f64,
    pub ids: Vec<u32>,
    /// NaN: not counted (empty cell, or outside the bulk).
    pub values: Vec<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LagPoint {
    pub lag: usize,
    /// Mean strain difference, 1.
    pub strain: f64,
    pub c: f64,
    /// Snapshot pairs averaged.
    pub frame_pairs: usize,
    /// Grains per pair, mean.
    pub grains: f64,
}

/// A frame's values by grain id (built once per frame, looked up by every lag).
fn by_id(f: &Frame) -> HashMap<u32, f64> {
    f.ids
        .iter()
        .copied()
        .zip(f.values.iter().copied())
        .collect()
}

fn matched(a: &Frame, at: &HashMap<u32, f64>) -> (Vec<f64>, Vec<f64>) {
    a.ids
        .iter()
        .zip(&a.values)
        .filter_map(|(id, v)| {
            let w = *at.get(id)?;
            (v.is_finite() && w.is_finite()).then_some((*v, w))
        })
        .unzip()
}

/// C at every lag 1..=max_lag (frames in strain order).
pub fn autocorrelation(frames: &[Frame], max_lag: usize) -> Vec<LagPoint> {
    let maps: Vec<_> = frames.iter().map(by_id).collect();
    let mut out = Vec::new();
    for lag in 1..=max_lag.min(frames.len().saturating_sub(1)) {
        let (mut cs, mut gs, mut n) = (0.0, 0.0, 0usize);
        let mut strain = 0.0;
        for k in 0..frames.len() - lag {
            let (x, y) = matched(&frames[k], &maps[k + lag]);
            let c = pearson(&x, &y);
            if c.is_finite() {
                cs += c;
                gs += x.len() as f64;
                strain += frames[k + lag].strain - frames[k].strain;
                n += 1;
            }
        }
        if n > 0 {
            out.push(LagPoint {
                lag,
                strain: strain / n as f64,
                c: cs / n as f64,
                frame_pairs: n,
                grains: gs / n as f64,
            });
        }
    }
    out
}

/// Strain at which C first falls below `level` (None: not within the lags given).
pub fn decorrelation_strain(points: &[LagPoint], level: f64) -> Option<f64> {
    let (mut g0, mut c0) = (0.0, 1.0);
    for p in points {
        if p.c < level {
            return Some(g0 + (p.strain - g0) * (c0 - level) / (c0 - p.c));
        }
        (g0, c0) = (p.strain, p.c);
    }
    None
}

/// The share of grains whose value changes by more than one SD at the lag nearest `strain`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChangeShare {
    pub lag: usize,
    /// Mean strain difference of that lag.
    pub strain: f64,
    /// Share of (grain, snapshot pair) samples with |Δ| > SD of the earlier snapshot's values.
    pub share: f64,
    /// The same share with the later values reshuffled among the grains (what full
    /// decorrelation would give).
    pub random_share: f64,
    pub samples: usize,
}

/// See [`ChangeShare`]. None when no lag's strain lies within a factor 2 of `strain`.
pub fn change_share(frames: &[Frame], points: &[LagPoint], strain: f64) -> Option<ChangeShare> {
    let best = points
        .iter()
        .filter(|p| p.strain > 0.5 * strain && p.strain < 2.0 * strain)
        .min_by(|a, b| {
            (a.strain - strain)
                .abs()
                .total_cmp(&(b.strain - strain).abs())
        })?;
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0002);
    let (mut big, mut big_rand, mut n) = (0usize, 0usize, 0usize);
    for k in 0..frames.len() - best.lag {
        let (x, y) = matched(&frames[k], &by_id(&frames[k + best.lag]));
        let s = sd(&frames[k]
            .values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect::<Vec<_>>());
        if x.is_empty() || !s.is_finite() {
            continue;
        }
        let mut shuffled = y.clone();
        shuffled.shuffle(&mut rng);
        for ((a, b), c) in x.iter().zip(&y).zip(&shuffled) {
            big += ((b - a).abs() > s) as usize;
            big_rand += ((c - a).abs() > s) as usize;
            n += 1;
        }
    }
    (n > 0).then(|| ChangeShare {
        lag: best.lag,
        strain: best.strain,
        share: big as f64 / n as f64,
        random_share: big_rand as f64 / n as f64,
        samples: n,
    })
}

/// Everything claim 2 (b) reports.
#[derive(Clone, Debug, Default)]
pub struct Persistence {
    pub points: Vec<LagPoint>,
    pub decorrelation_strain: Option<f64>,
    pub share: Option<ChangeShare>,
    /// Smallest and largest lag strain measured.
    pub first_lag_strain: f64,
    pub max_lag_strain: f64,
    pub frames: usize,
}

/// The decorrelation level, 1/e.
pub fn level() -> f64 {
    (-1.0f64).exp()
}

/// C(Δγ), the decorrelation strain and the change share within `share_strain`.
pub fn persistence(frames: &[Frame], max_lag: usize, share_strain: f64) -> Persistence {
    let points = autocorrelation(frames, max_lag);
    Persistence {
        decorrelation_strain: decorrelation_strain(&points, level()),
        share: change_share(frames, &points, share_strain),
        first_lag_strain: points.first().map_or(f64::NAN, |p| p.strain),
        max_lag_strain: points.iter().map(|p| p.strain).fold(f64::NAN, f64::max),
        points,
        frames: frames.len(),
    }
}

/// Claim 2 (b): each grain's LFFS keeps changing under steady shear. Holds when C(Δγ) falls
/// below 1/e within `strain_threshold` (a grain's LFFS is renewed within that strain); does not
/// hold when C stays above 1/e up to at least that strain; inconclusive when the snapshots do
/// not reach that strain, or when the first lag already decorrelates (the spacing does not
/// resolve the decay: the decorrelation strain is then only bounded above).
pub fn claim_2b(p: &Persistence, strain_threshold: f64) -> Claim {
    let c_at = |p: &Persistence, g: f64| {
        p.points
            .iter()
            .min_by(|a, b| (a.strain - g).abs().total_cmp(&(b.strain - g).abs()))
            .map(|q| format!("C = {:.3} at Δγ = {:.3}", q.c, q.strain))
            .unwrap_or_default()
    };
    let share = match &p.share {
        Some(s) => format!(
            "{:.1} % of the grains change their LFFS by more than one SD within Δγ = {:.3} (a full reshuffle would give {:.1} %; {} samples)",
            100.0 * s.share,
            s.strain,
            100.0 * s.random_share,
            s.samples
        ),
        None => "no snapshot pair near Δγ = 0.1 to measure the share of changing grains".into(),
    };
    let measured = format!(
        "{} snapshots, lags from Δγ = {:.3} to {:.3}: {}; {}; decorrelation strain (C < 1/e) {} (threshold {})",
        p.frames,
        p.first_lag_strain,
        p.max_lag_strain,
        c_at(p, p.first_lag_strain),
        share,
        p.decorrelation_strain
            .map_or("not reached".to_string(), |g| format!("{g:.3}")),
        strain_threshold
    );
    let (verdict, why) = match p.decorrelation_strain {
        _ if p.points.is_empty() => (
            Verdict::Inconclusive,
            "fewer than two snapshots with common grains".to_string(),
        ),
        Some(_) if p.points[0].c < level() => (
            Verdict::Inconclusive,
            format!(
                "the first lag (Δγ = {:.3}) is already decorrelated: snapshots too far apart to resolve the decay",
                p.first_lag_strain
            ),
        ),
        Some(g) if g <= strain_threshold => (
            Verdict::Holds,
            format!(
                "each grain's LFFS decorrelates within a strain of {strain_threshold}, the strain over which shear renews a grain's cage"
            ),
        ),
        Some(_) => (
            Verdict::DoesNotHold,
            format!("each grain's LFFS persists beyond a strain of {strain_threshold}"),
        ),
        None if p.max_lag_strain >= strain_threshold => (
            Verdict::DoesNotHold,
            format!("each grain's LFFS persists beyond a strain of {strain_threshold}"),
        ),
        None => (
            Verdict::Inconclusive,
            format!(
                "C stays above 1/e over the strain the snapshots cover ({:.3} < {strain_threshold})",
                p.max_lag_strain
            ),
        ),
    };
    Claim {
        id: "2b",
        statement: "LFFS changes strongly with shearing — reading (b): each grain's LFFS keeps changing under steady shear",
        verdict,
        measured,
        why,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn base(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.gen_range(0.0..1.0)).collect()
    }

    fn frame(strain: f64, values: Vec<f64>) -> Frame {
        Frame {
            strain,
            ids: (0..values.len() as u32).collect(),
            values,
        }
    }

    #[test]
    fn a_frozen_packing_stays_correlated_at_every_lag() {
        let v = base(3000, 1);
        let frames: Vec<Frame> = (0..8).map(|k| frame(0.05 * k as f64, v.clone())).collect();
        let p = persistence(&frames, 7, 0.1);
        assert_eq!(p.points.len(), 7);
        for q in &p.points {
            assert!((q.c - 1.0).abs() < 1e-12, "{q:?}");
        }
        assert!(p.decorrelation_strain.is_none());
        let s = p.share.unwrap();
        assert_eq!(s.share, 0.0);
        assert!(s.random_share > 0.3);
        assert_eq!(claim_2b(&p, 0.3).verdict, Verdict::DoesNotHold);
        // Not reaching the threshold strain leaves it open.
        assert_eq!(claim_2b(&p, 1.0).verdict, Verdict::Inconclusive);
    }

    #[test]
    fn a_reshuffled_packing_decorrelates_at_the_first_lag() {
        let v = base(3000, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let frames: Vec<Frame> = (0..6)
            .map(|k| {
                let mut w = v.clone();
                w.shuffle(&mut rng);
                frame(0.05 * k as f64, w)
            })
            .collect();
        let p = persistence(&frames, 5, 0.1);
        assert!(p.points[0].c.abs() < 0.05, "{:?}", p.points[0]);
        assert!(p.decorrelation_strain.unwrap() <= 0.05);
        let s = p.share.unwrap();
        assert!((s.share - s.random_share).abs() < 0.03, "{s:?}");
        // Decorrelated before the first lag: the spacing does not resolve it.
        assert_eq!(claim_2b(&p, 1.0).verdict, Verdict::Inconclusive);
    }

    #[test]
    fn an_ar1_process_gives_its_known_decorrelation_strain_and_the_verdict_flips() {
        // v_{k+1} = ρ v_k + √(1 − ρ²) ε: C(l) = ρ^l, below 1/e between lags 4 and 5 for ρ = 0.8.
        let rho: f64 = 0.8;
        let n = 20000;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut gauss = || {
            let u: f64 = rng.gen_range(f64::EPSILON..1.0);
            let w: f64 = rng.gen_range(0.0..1.0);
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * w).cos()
        };
        let mut v: Vec<f64> = (0..n).map(|_| gauss()).collect();
        let mut frames = vec![];
        for k in 0..12 {
            frames.push(frame(0.05 * k as f64, v.clone()));
            v = v
                .iter()
                .map(|x| rho * x + (1.0 - rho * rho).sqrt() * gauss())
                .collect();
        }
        let p = persistence(&frames, 11, 0.1);
        for q in &p.points[..6] {
            assert!((q.c - rho.powi(q.lag as i32)).abs() < 0.02, "{q:?}");
        }
        let c4 = rho.powi(4);
        let c5 = rho.powi(5);
        let expect = 0.05 * (4.0 + (c4 - level()) / (c4 - c5));
        let g = p.decorrelation_strain.unwrap();
        assert!((g - expect).abs() < 0.01, "{g} vs {expect}");
        // Within Δγ = 0.1 (lag 2, C = 0.64): |Δ| has sd √(2 (1 − 0.64)) = 0.85 σ, so about
        // 24 % exceed one σ.
        let s = p.share.unwrap();
        assert_eq!(s.lag, 2);
        assert!((s.share - 0.24).abs() < 0.02, "{s:?}");
        assert_eq!(claim_2b(&p, 1.0).verdict, Verdict::Holds);
        assert_eq!(claim_2b(&p, 0.1).verdict, Verdict::DoesNotHold);
    }
}
