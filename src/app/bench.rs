//! The window benchmark (`fivefold gui --bench-seconds S`) and its headless reference.
//!
//! Watching: four runs of the whole scene, each from a reset (the same seed: the same work), in
//! the order idle, watching, watching, idle. In an idle pass the window draws nothing, as with
//! no window. The machine's drift over tens of seconds (often ±10 %) falls on both kinds alike,
//! and the scene's own change of speed as it goes (compaction runs more steps a second than
//! shear) cannot bias either. Orbiting: the camera turns every frame for S seconds, repainting
//! as fast as the window can. Each phase reports one line of figures through the app's report.

use super::sim::{SimCommand, SimFrame, SimHandle};
use super::{ExplorerApp, budget, percent};
use anyhow::{Result, anyhow};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BenchPhase {
    /// The window as a user leaves it: pictures at `view_rate` within the CPU budget.
    Watch,
    /// The camera orbits every frame, repainting as fast as the window can.
    Orbit,
}

/// Passes of the watching phase (see the module doc).
const BENCH_PASSES: u32 = 4;

/// Simulation seconds and steps, window frames and new pictures of one kind of pass.
#[derive(Clone, Copy, Default)]
struct PassTotals {
    seconds: f64,
    steps: u64,
    frames: u64,
    pictures: u64,
    /// The window's CPU time (all threads but the simulation's).
    window_cpu_ns: u64,
}

/// The benchmark's state, advanced once a window frame.
pub(super) struct Bench {
    seconds: f64,
    phase: BenchPhase,
    start: Option<(Instant, u64)>,
    frames: u64,
    /// `pictures_shown` and the window's CPU time when the phase (or pass) started.
    pictures0: u64,
    cpu0: Option<u64>,
    /// Watching phase: the pass under way (numbered from 1; 0 before the first) and the
    /// totals of the finished ones, [watching, idle].
    pass: u32,
    totals: [PassTotals; 2],
    /// The finished frame the benchmark last restarted the scene from (orbit phase).
    restarted_at: usize,
}

/// What a frame of the benchmark leaves the window to do.
enum Next {
    /// Go on; `idle`: this frame is in an idle pass (the window asks for no repaint).
    Going { idle: bool },
    /// The benchmark is over: close the window.
    Done,
}

impl Bench {
    pub(super) fn new(seconds: f64) -> Bench {
        Bench {
            seconds,
            phase: BenchPhase::Watch,
            start: None,
            frames: 0,
            pictures0: 0,
            cpu0: None,
            pass: 0,
            totals: [PassTotals::default(); 2],
            restarted_at: 0,
        }
    }

    /// Pass `k` (from 1) is an idle one: 1, 4, 5, 8, …
    fn idle_pass(k: u32) -> bool {
        matches!(k % 4, 1 | 0)
    }

    /// In the orbit phase (the window repaints flat out).
    pub(super) fn orbiting(&self) -> bool {
        self.phase == BenchPhase::Orbit
    }
}

impl ExplorerApp {
    /// One window frame of the benchmark (if one runs); returns whether the frame is in an
    /// idle pass. Closes the window when the benchmark is over.
    pub(super) fn bench_frame(&mut self, ctx: &egui::Context) -> bool {
        let Some(f) = self.frame.clone() else {
            return false;
        };
        let Some(mut b) = self.bench.take() else {
            return false;
        };
        let next = match b.phase {
            BenchPhase::Watch => self.watch_frame(&mut b, &f),
            BenchPhase::Orbit => self.orbit_frame(&mut b, &f),
        };
        match next {
            Next::Going { idle } => {
                self.bench = Some(b);
                idle
            }
            Next::Done => {
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                false
            }
        }
    }

    fn watch_frame(&mut self, b: &mut Bench, f: &SimFrame) -> Next {
        b.frames += 1;
        let done = f.ran_for.filter(|r| b.pass > 0 && r.0 == b.pass);
        if b.pass == 0 && f.error.is_some() {
            (self.report)(&format!(
                "window benchmark: the scene does not run ({})",
                f.error.as_deref().unwrap_or("")
            ));
            return Next::Done;
        }
        if b.pass > 0 && done.is_none() {
            // Idle pass: nothing is drawn until the simulation says the pass is over.
            return Next::Going {
                idle: Bench::idle_pass(b.pass),
            };
        }
        if let Some((_, steps, took)) = done {
            self.end_pass(b, steps, took);
        }
        if b.pass < BENCH_PASSES {
            b.pass += 1;
            b.frames = 0;
            b.pictures0 = self.pictures_shown;
            b.cpu0 = budget::window_cpu_ns();
            self.sim.send(SimCommand::Reset);
            self.sim.send(SimCommand::RunFor {
                steps: u64::MAX,
                id: b.pass,
            });
        } else {
            self.report_watching(b, f);
            b.phase = BenchPhase::Orbit;
            self.sim.send(SimCommand::Reset);
            self.sim.send(SimCommand::Run);
        }
        Next::Going { idle: false }
    }

    /// Reports pass `b.pass`, which ran `steps` in `took`, and adds it to its kind's totals.
    fn end_pass(&mut self, b: &mut Bench, steps: u64, took: Duration) {
        (self.report)(&format!(
            "window benchmark pass {} ({}): {steps} steps in {:.2} s = {:.1} steps/s",
            b.pass,
            if Bench::idle_pass(b.pass) {
                "idle"
            } else {
                "watching"
            },
            took.as_secs_f64(),
            steps as f64 / took.as_secs_f64()
        ));
        let t = &mut b.totals[usize::from(Bench::idle_pass(b.pass))];
        t.seconds += took.as_secs_f64();
        t.steps += steps;
        t.frames += b.frames;
        t.pictures += self.pictures_shown - b.pictures0;
        if let (Some(a), Some(z)) = (b.cpu0, budget::window_cpu_ns()) {
            t.window_cpu_ns += z.saturating_sub(a);
        }
    }

    /// The watching phase's two lines: idle against watching.
    fn report_watching(&self, b: &Bench, f: &SimFrame) {
        let [w, i] = b.totals;
        let idle_rate = i.steps as f64 / i.seconds;
        let rate = w.steps as f64 / w.seconds;
        let cores = self.budget.cores();
        let share = 100.0 * w.window_cpu_ns as f64 * 1e-9 / (w.seconds * cores as f64);
        (self.report)(&format!(
            "window, idle (as with no window): simulation {idle_rate:.1} steps/s (the whole scene, {} steps, twice)",
            i.steps / u64::from(BENCH_PASSES / 2),
        ));
        (self.report)(&format!(
            "window, watching (at most {:.0} pictures/s{}): {} frames in {:.2} s = {:.1} frames/s, {:.1} new pictures/s, window {:.1} % of the CPU ({cores} cores); simulation {rate:.1} steps/s, {:+.1} % against idle ({} grains, view {}×{} px)",
            self.view_rate,
            if self.budget_on {
                format!(", window under {} %", percent(self.budget.share))
            } else {
                String::new()
            },
            w.frames,
            w.seconds,
            w.frames as f64 / w.seconds,
            w.pictures as f64 / w.seconds,
            share,
            100.0 * (rate / idle_rate - 1.0),
            f.snapshot.n_free,
            self.view_size.x as u32,
            self.view_size.y as u32,
        ));
    }

    fn orbit_frame(&mut self, b: &mut Bench, f: &Arc<SimFrame>) -> Next {
        let finished = f.stage.is_none();
        match b.start {
            None if f.running => {
                b.start = Some((Instant::now(), self.sim.steps_run()));
                b.frames = 0;
                b.pictures0 = self.pictures_shown;
            }
            None if f.error.is_some() || finished => {
                (self.report)(&format!(
                    "window benchmark: the scene does not run ({})",
                    f.error.as_deref().unwrap_or("finished")
                ));
                return Next::Done;
            }
            None => {}
            // The default scene runs about 15 s: the benchmark starts it again when it ends.
            Some(_) if finished => {
                // Once per finished frame: later frames repeat it until the reset lands.
                let at = Arc::as_ptr(&f.snapshot) as usize;
                if b.restarted_at != at {
                    b.restarted_at = at;
                    self.sim.send(SimCommand::Reset);
                    self.sim.send(SimCommand::Run);
                }
            }
            Some((t0, s0)) => return self.orbit_step(b, f, t0, s0),
        }
        Next::Going { idle: false }
    }

    /// Turns the camera a notch; reports and ends once `b.seconds` have passed.
    fn orbit_step(&mut self, b: &mut Bench, f: &SimFrame, t0: Instant, s0: u64) -> Next {
        b.frames += 1;
        self.camera.orbit(0.02, 0.0);
        self.auto_camera = false;
        self.camera_moved_at = Instant::now();
        let el = t0.elapsed().as_secs_f64();
        if el < b.seconds {
            return Next::Going { idle: false };
        }
        (self.report)(&format!(
            "window, orbiting the camera every frame: {} frames in {el:.2} s = {:.1} frames/s, {:.1} new pictures/s; simulation {:.1} steps/s ({} grains, view {}×{} px)",
            b.frames,
            b.frames as f64 / el,
            (self.pictures_shown - b.pictures0) as f64 / el,
            (self.sim.steps_run() - s0) as f64 / el,
            f.snapshot.n_free,
            self.view_size.x as u32,
            self.view_size.y as u32,
        ));
        Next::Done
    }
}

/// What the headless reference measured: the simulation thread alone, as with no window.
#[derive(Clone, Copy, Debug)]
pub struct HeadlessRate {
    pub steps: u64,
    pub seconds: f64,
    pub grains: usize,
    pub threads: usize,
}

/// Runs the simulation thread on a scene for `seconds` with nobody taking its frames.
pub fn headless(
    scene_text: String,
    file: String,
    seconds: f64,
    steps_per_frame: Option<u32>,
) -> Result<HeadlessRate> {
    let sim = SimHandle::spawn(scene_text, file, false, None);
    if let Some(n) = steps_per_frame {
        sim.send(SimCommand::StepsPerFrame(n));
    }
    let f0 = sim
        .wait_for(Duration::from_secs(600), |_| true)
        .ok_or_else(|| anyhow!("the simulation thread published nothing"))?;
    let s0 = f0.snapshot.step;
    // Nobody takes frames while it runs, as with no window: the simulation alone.
    sim.send(SimCommand::Run);
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(seconds));
    sim.send(SimCommand::Pause);
    let last = sim
        .wait_for(Duration::from_secs(60), |f| !f.running)
        .ok_or_else(|| anyhow!("the simulation thread did not pause"))?;
    Ok(HeadlessRate {
        steps: last.snapshot.step - s0,
        seconds: t0.elapsed().as_secs_f64(),
        grains: last.snapshot.n_free,
        threads: rayon::current_num_threads(),
    })
}
