//! `fivefold bench scaling`: the rate of a big periodic box against a 2e4-grain box on two
//! threads, interleaved in one process, so that a machine whose speed drifts over tens of
//! seconds slows both alike.

use super::bench::{SHAKE_SPEED, advance_shaken, dense_box};
use crate::dem::World;
use anyhow::{Result, bail};
use std::time::Instant;

/// The reference box.
const SMALL: usize = 20_000;
/// Rounds of one slice of each box.
const ROUNDS: usize = 5;
/// The target: the big box's rate at least this share of the small box's.
const THRESHOLD: f64 = 0.8;

/// `steps` steps of the `grains` box against as many particle-steps of the 2e4 box, `ROUNDS`
/// times, alternating; prints each round's ratio, their median and range against the target.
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
        "scaling: {grains}-grain box ready in {:.1} s ({how}); reference {SMALL} grains",
        t.elapsed().as_secs_f64()
    );
    let small_steps = ((steps as f64 * grains as f64 / SMALL as f64).round() as u64).max(1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let mut ratios = pool.install(|| -> Result<Vec<f64>> {
        for w in [&mut small, &mut big] {
            w.after_load();
            for _ in 0..20 {
                w.step()?;
            }
        }
        let mut ratios = Vec::with_capacity(ROUNDS);
        for round in 1..=ROUNDS {
            let rs = slice(&mut small, small_steps)?;
            let rb = slice(&mut big, steps)?;
            ratios.push(rb / rs);
            println!(
                "scaling: round {round}/{ROUNDS}: {SMALL} grains {:.2} M, {grains} grains {:.2} M particle-steps/s, ratio {:.2}",
                rs / 1e6,
                rb / 1e6,
                rb / rs
            );
        }
        Ok(ratios)
    })?;
    let v = Verdict::of(&mut ratios);
    println!(
        "scaling: 2 threads, rate at {grains} / rate at {SMALL}: median {:.2} (range {:.2}–{:.2}, {ROUNDS} rounds); target ≥ {THRESHOLD}: {}",
        v.median, v.min, v.max, v.says
    );
    Ok(())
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

/// Particle-steps/s over `steps` steps, shaken as `bench engine` shakes its box.
fn slice(w: &mut World, steps: u64) -> Result<f64> {
    let t0 = Instant::now();
    advance_shaken(w, 0..steps, Some(SHAKE_SPEED))?;
    Ok(w.len() as f64 * steps as f64 / t0.elapsed().as_secs_f64())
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
}
