//! `fivefold bench scaling`: the rate of a big periodic box against a 2e4-grain box on two
//! threads, interleaved in one process, so that a machine whose speed drifts over tens of
//! seconds slows both alike.
//!
//! Both boxes are built alike (compressed, fresh Gaussian velocities) and step the same number of
//! steps in every round, so that they stay the same age: a shaken box rebuilds its neighbour list
//! less often as it ages, and a box that had run many more steps would look cheaper per step for
//! that reason alone. The small box's slice is short, so it is run several times from the same
//! state and its median taken.

use super::bench::{SHAKE_SPEED, advance_shaken, dense_box};
use crate::dem::World;
use crate::dem::world::StageTimes;
use anyhow::{Result, bail};
use std::time::Instant;

/// The reference box.
const SMALL: usize = 20_000;
/// Rounds of one slice of each box.
const ROUNDS: usize = 5;
/// Times the small box's slice is run in a round, from the same state.
const REPEATS: usize = 5;
/// The target: the big box's rate at least this share of the small box's.
const THRESHOLD: f64 = 0.8;

/// `steps` steps of the `grains` box against `steps` steps of the 2e4 box, `ROUNDS` times,
/// alternating; prints each round's ratio, their median and range against the target, and where
/// the time per particle-step went in each box.
pub(super) fn scaling(steps: u64, grains: usize) -> Result<()> {
    if grains < 2 || steps == 0 {
        bail!(
            "bench scaling needs --grains of at least 2 and --steps of at least 1 (got {grains} and {steps})"
        );
    }
    let (mut small, _) = dense_box(SMALL)?;
    let t = Instant::now();
    let (mut big, how) = dense_box(grains)?;
    println!(
        "scaling: {grains}-grain box ready in {:.1} s ({how}); reference {SMALL} grains; {steps} steps of each a round, the reference's {REPEATS} times from the same state",
        t.elapsed().as_secs_f64()
    );
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let (mut ratios, small_slices, big_slices) =
        pool.install(|| -> Result<(Vec<f64>, Vec<Slice>, Vec<Slice>)> {
            for w in [&mut small, &mut big] {
                w.after_load();
                for _ in 0..20 {
                    w.step()?;
                }
            }
            let (mut ratios, mut ss, mut bs) = (vec![], vec![], vec![]);
            for round in 1..=ROUNDS {
                let s = Slice::repeated(&mut small, steps)?;
                let b = Slice::time(&mut big, steps)?;
                ratios.push(b.rate / s.rate);
                println!(
                    "scaling: round {round}/{ROUNDS}: {SMALL} grains {:.2} M ({:.1} rebuilds a 100 steps), {grains} grains {:.2} M ({:.1}) particle-steps/s, ratio {:.2}",
                    s.rate / 1e6,
                    s.rebuilds_per_100,
                    b.rate / 1e6,
                    b.rebuilds_per_100,
                    b.rate / s.rate
                );
                ss.push(s);
                bs.push(b);
            }
            Ok((ratios, ss, bs))
        })?;
    for (n, slices) in [(SMALL, &small_slices), (grains, &big_slices)] {
        let m = StageMedians::of(slices);
        println!(
            "scaling: {n} grains, medians per particle-step: pairs {:.1} ns, merge {:.1} ns, rebuilds {:.1} ns ({:.1} rebuilds a 100 steps, {:.0} ns a grain each), integration {:.1} ns",
            m.ns.pairs,
            m.ns.merge,
            m.ns.rebuilds,
            m.rebuilds_per_100,
            m.per_rebuild,
            m.ns.integrate
        );
    }
    let v = Verdict::of(&mut ratios);
    println!(
        "scaling: 2 threads, rate at {grains} / rate at {SMALL}: median {:.2} (range {:.2}–{:.2}, {ROUNDS} rounds); target ≥ {THRESHOLD}: {}",
        v.median, v.min, v.max, v.says
    );
    Ok(())
}

/// Time a particle-step in each stage, in ns.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StageNs {
    pairs: f64,
    merge: f64,
    rebuilds: f64,
    integrate: f64,
}

/// One timed slice of a box.
struct Slice {
    /// Particle-steps per second.
    rate: f64,
    rebuilds_per_100: f64,
    ns: StageNs,
}

impl Slice {
    /// Times `steps` steps, shaken as `bench engine` shakes its box.
    fn time(w: &mut World, steps: u64) -> Result<Slice> {
        w.reset_stage_times();
        let builds = w.nlist.builds;
        let t0 = Instant::now();
        advance_shaken(w, 0..steps, Some(SHAKE_SPEED))?;
        let wall = t0.elapsed().as_secs_f64();
        let particle_steps = w.len() as f64 * steps as f64;
        let StageTimes {
            integrate,
            neighbors,
            pairs,
            merge,
        } = w.stage_times;
        let ns = |d: std::time::Duration| d.as_secs_f64() * 1e9 / particle_steps;
        Ok(Slice {
            rate: particle_steps / wall,
            rebuilds_per_100: (w.nlist.builds - builds) as f64 * 100.0 / steps as f64,
            ns: StageNs {
                pairs: ns(pairs),
                merge: ns(merge),
                rebuilds: ns(neighbors),
                integrate: ns(integrate),
            },
        })
    }

    /// [`Slice::time`] [`REPEATS`] times from the state of `w` (the same steps each time, the
    /// trajectory being deterministic), the slice of median rate; `w` ends one slice on. The
    /// copies start without the spare list memory of `w`, which costs a small box nothing.
    fn repeated(w: &mut World, steps: u64) -> Result<Slice> {
        let start = w.clone();
        let mut slices = vec![Slice::time(w, steps)?];
        for _ in 1..REPEATS {
            slices.push(Slice::time(&mut start.clone(), steps)?);
        }
        slices.sort_by(|a, b| a.rate.total_cmp(&b.rate));
        Ok(slices.swap_remove(REPEATS / 2))
    }
}

/// The median of each stage's time over slices, and what a rebuild costs.
struct StageMedians {
    ns: StageNs,
    rebuilds_per_100: f64,
    /// Rebuild time a grain per rebuild (ns), from the summed slices.
    per_rebuild: f64,
}

impl StageMedians {
    fn of(slices: &[Slice]) -> StageMedians {
        let median = |f: &dyn Fn(&Slice) -> f64| {
            let mut v: Vec<f64> = slices.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let rebuild_ns: f64 = slices.iter().map(|s| s.ns.rebuilds).sum();
        let rebuilds: f64 = slices.iter().map(|s| s.rebuilds_per_100).sum();
        StageMedians {
            ns: StageNs {
                pairs: median(&|s| s.ns.pairs),
                merge: median(&|s| s.ns.merge),
                rebuilds: median(&|s| s.ns.rebuilds),
                integrate: median(&|s| s.ns.integrate),
            },
            rebuilds_per_100: median(&|s| s.rebuilds_per_100),
            per_rebuild: if rebuilds > 0.0 {
                rebuild_ns * 100.0 / rebuilds
            } else {
                0.0
            },
        }
    }
}

/// The rounds' ratios against [`THRESHOLD`]: their median and range, and what they say.
#[derive(Debug, PartialEq)]
struct Verdict {
    median: f64,
    min: f64,
    max: f64,
    says: &'static str,
}

impl Verdict {
    /// Sorts `ratios` (an odd, non-empty count) and judges them.
    fn of(ratios: &mut [f64]) -> Verdict {
        ratios.sort_by(f64::total_cmp);
        let (min, max) = (ratios[0], ratios[ratios.len() - 1]);
        let median = ratios[ratios.len() / 2];
        let says = if min >= THRESHOLD {
            "met in every round"
        } else if median >= THRESHOLD {
            "met in the median, not in every round"
        } else {
            "not met"
        };
        Verdict {
            median,
            min,
            max,
            says,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_reads_the_median_and_the_worst_round() {
        let v = Verdict::of(&mut [0.9, 0.7, 0.85, 0.81, 0.95]);
        assert_eq!((v.median, v.min, v.max), (0.85, 0.7, 0.95));
        assert_eq!(v.says, "met in the median, not in every round");
        assert_eq!(
            Verdict::of(&mut [0.8, 0.9, 0.81]).says,
            "met in every round"
        );
        assert_eq!(Verdict::of(&mut [0.79, 0.9, 0.5]).says, "not met");
    }

    #[test]
    fn a_rebuild_costs_the_summed_rebuild_time_over_the_summed_rebuilds() {
        let slice = |rebuilds_per_100: f64, rebuild_ns: f64| Slice {
            rate: 1.0,
            rebuilds_per_100,
            ns: StageNs {
                pairs: 1.0,
                merge: 2.0,
                rebuilds: rebuild_ns,
                integrate: 3.0,
            },
        };
        // 2 and 6 rebuilds a 100 steps costing 8 and 24 ns a particle-step: 400 ns a rebuild.
        let m = StageMedians::of(&[slice(2.0, 8.0), slice(6.0, 24.0), slice(4.0, 16.0)]);
        assert_eq!(
            (m.per_rebuild, m.ns.rebuilds, m.rebuilds_per_100),
            (400.0, 16.0, 4.0)
        );
        assert_eq!(StageMedians::of(&[slice(0.0, 0.0)]).per_rebuild, 0.0);
    }
}
