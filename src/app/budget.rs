//! The window's share of the machine's CPU while the simulation runs.
//!
//! Every new picture of a running simulation costs CPU that the simulation's workers would
//! otherwise have: a few milliseconds of layout and culling with a GPU, 50–65 ms with a
//! software rasterizer. A fixed picture rate is either wasteful on a GPU or too costly on a
//! CPU-only machine, so the window measures what its pictures cost (the CPU time of every
//! thread of the process but the simulation's) and spaces them so that the window stays under
//! a share of the machine.

use std::time::Instant;

/// Default share of the machine's CPU (all cores) the window may take while the simulation
/// runs. The simulation's slowdown measured about half the window's share on two cores.
pub const DEFAULT_SHARE: f32 = 0.08;

/// Thread names of the simulation (its controller, its worker pool and any thread they start
/// unnamed, which inherits the name); every other thread of the process counts as the
/// window's.
pub const SIM_THREAD_PREFIX: &str = "fivefold-sim";

/// Readings closer together than this are merged: a picture's cost shows in whole scheduler
/// ticks, and the rasterizer finishes a picture after the frame that asked for it.
const MIN_READING_S: f64 = 1.0;

/// Weight of the newest reading in the running cost per picture.
const SMOOTHING: f64 = 0.5;

/// Interval between pictures until the first reading: the cost is unknown, and at a GPU's
/// rate a software rasterizer would spend a whole second's budget many times over.
pub const FIRST_INTERVAL: f32 = 0.2;

/// Longest interval between pictures the budget asks for: however dear a picture, the view
/// stays alive.
pub const MAX_INTERVAL: f32 = 2.0;

/// Spaces pictures so that the window's CPU stays under `share` of the machine.
#[derive(Clone, Debug)]
pub struct CpuBudget {
    /// Share of all cores the window may use (0..1].
    pub share: f32,
    cores: f32,
    /// Time, window CPU ns and pictures at the start of the reading under way.
    start: Option<(Instant, u64, u64)>,
    /// Window CPU seconds per picture, smoothed over readings.
    cost: Option<f64>,
}

impl CpuBudget {
    pub fn new(share: f32, cores: usize) -> Self {
        CpuBudget {
            share,
            cores: cores.max(1) as f32,
            start: None,
            cost: None,
        }
    }

    /// Takes the window's CPU time (`cpu_ns`, all its threads) and the count of pictures shown
    /// so far. Call while the simulation runs and the camera rests.
    pub fn observe(&mut self, now: Instant, cpu_ns: u64, pictures: u64) {
        let Some((t0, c0, p0)) = self.start else {
            self.start = Some((now, cpu_ns, pictures));
            return;
        };
        if now.duration_since(t0).as_secs_f64() < MIN_READING_S || pictures <= p0 {
            return;
        }
        let per_picture = cpu_ns.saturating_sub(c0) as f64 * 1e-9 / (pictures - p0) as f64;
        self.cost = Some(match self.cost {
            Some(c) => c + SMOOTHING * (per_picture - c),
            None => per_picture,
        });
        self.start = Some((now, cpu_ns, pictures));
    }

    /// Ends the reading under way (the simulation paused, the camera moved or input came:
    /// those frames cost otherwise and do not count).
    pub fn interrupt(&mut self) {
        self.start = None;
    }

    /// Cores of the machine the share is of.
    pub fn cores(&self) -> usize {
        self.cores as usize
    }

    /// Window CPU seconds per picture, once measured.
    pub fn cost(&self) -> Option<f64> {
        self.cost
    }

    /// Shortest interval between pictures, in seconds, that keeps the window under its share
    /// (`FIRST_INTERVAL` before the first reading), at most `MAX_INTERVAL`.
    pub fn min_interval(&self) -> f32 {
        self.cost
            .map_or(FIRST_INTERVAL, |c| interval_for(c, self.share, self.cores))
            .min(MAX_INTERVAL)
    }
}

/// Seconds between pictures costing `cost` CPU seconds each for them to take `share` of
/// `cores` cores.
pub fn interval_for(cost: f64, share: f32, cores: f32) -> f32 {
    let budget = f64::from(share.max(1e-3) * cores.max(1.0));
    (cost.max(0.0) / budget) as f32
}

/// CPU time of every thread of this process but the simulation's, in ns; None where that
/// cannot be read.
pub fn window_cpu_ns() -> Option<u64> {
    crate::cputime::threads_cpu_ns(
        std::path::Path::new(crate::cputime::OWN_THREADS),
        Some(SIM_THREAD_PREFIX),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn interval_holds_the_share() {
        // 50 ms of CPU a picture, 8 % of two cores (0.16 s a second): one picture in 0.3125 s.
        assert!((interval_for(0.05, 0.08, 2.0) - 0.3125).abs() < 1e-6);
        // Twice the cores, half the interval.
        assert!((interval_for(0.05, 0.08, 4.0) - 0.15625).abs() < 1e-6);
        assert_eq!(interval_for(0.0, 0.08, 2.0), 0.0);
    }

    #[test]
    fn readings_give_the_cost_per_picture() {
        let t0 = Instant::now();
        let mut b = CpuBudget::new(0.1, 2);
        assert_eq!(b.min_interval(), FIRST_INTERVAL, "no reading yet");
        b.observe(t0, 1_000_000_000, 10);
        // Too soon: merged into the next reading.
        b.observe(t0 + Duration::from_millis(300), 1_010_000_000, 11);
        assert_eq!(b.cost(), None);
        // 2 s, 10 pictures, 400 ms of CPU: 40 ms a picture, 0.2 cores allowed → 0.2 s.
        b.observe(t0 + Duration::from_secs(2), 1_400_000_000, 20);
        assert!((b.cost().unwrap() - 0.04).abs() < 1e-12);
        assert!((b.min_interval() - 0.2).abs() < 1e-6);
        // A dearer second reading (80 ms a picture) moves the cost halfway: 60 ms.
        b.observe(t0 + Duration::from_secs(4), 1_800_000_000, 25);
        assert!((b.cost().unwrap() - 0.06).abs() < 1e-12);
        // A gap (camera moved) starts a new reading instead of charging its frames.
        b.interrupt();
        b.observe(t0 + Duration::from_secs(5), 9_000_000_000, 100);
        b.observe(t0 + Duration::from_secs(7), 9_120_000_000, 103);
        assert!((b.cost().unwrap() - 0.05).abs() < 1e-12);
        // No new picture: no reading.
        b.observe(t0 + Duration::from_secs(9), 9_200_000_000, 103);
        assert!((b.cost().unwrap() - 0.05).abs() < 1e-12);
        // However dear the pictures, the view stays alive.
        b.interrupt();
        b.observe(t0 + Duration::from_secs(10), 10_000_000_000, 103);
        b.observe(t0 + Duration::from_secs(12), 30_000_000_000, 104);
        assert!(b.cost().unwrap() > 5.0);
        assert_eq!(b.min_interval(), MAX_INTERVAL);
    }
}
