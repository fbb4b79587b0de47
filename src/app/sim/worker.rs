//! The simulation thread's loop: it owns the [`RunState`], serves the window's commands,
//! steps in batches while running, tessellates now and then for the LFFS series, and
//! publishes the newest [`SimFrame`]. Errors and panics of a step are caught and shown in the
//! published frame; the loop keeps serving commands (a reset or a new scene recovers).

use super::command::{Param, SimCommand};
use super::frame::{GrainCells, Mark, Series, SimFrame};
use super::{Links, SimStart};
use crate::analysis::grain::Slab as FlowSlab;
use crate::observe::{SeriesRow, steady_state};
use crate::run::RunState;
use crate::scene::{DEFAULT_SCENE, Scene};
use crate::snapshot::Snapshot;
use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::time::{Duration, Instant};

/// Strain blocks of the steady-state test (as the run summary's).
const STEADY_BLOCK: f64 = 0.1;

/// Shortest time between two published frames while running (the window draws ≤ 30 frames/s).
const PUBLISH_INTERVAL: Duration = Duration::from_millis(33);

pub(super) struct Sim {
    scene: Scene,
    scene_text: String,
    file: String,
    state: Option<RunState>,
    running: bool,
    error: Option<String>,
    steps_per_frame: u32,
    tess_every: u64,
    inject_panic: bool,
    series: Series,
    pending_reset: bool,
    links: Links,
    rate_window: (Instant, u64),
    steps_per_s: f64,
    last_publish: Instant,
    cells: Option<Arc<GrainCells>>,
    /// An open `RunFor`: id, first step, step to stop at, start.
    run_for: Option<(u32, u64, u64, Instant)>,
    ran_for: Option<(u32, u64, Duration)>,
    /// The saved state the window started on (Reset comes back to it), while the scene still
    /// matches it.
    start: Option<Box<RunState>>,
    /// Live parameter changes since the start, applied again at a reset to `start`.
    live: Vec<(Param, f64)>,
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

impl Sim {
    pub(super) fn new(start: SimStart, running: bool, links: Links) -> Sim {
        let (scene_text, file, saved) = match start {
            SimStart::Scene { text, file } => (text, file, None),
            SimStart::State(s) => (s.scene_text.clone(), s.scene_file.clone(), Some(s)),
        };
        let (scene, error) = match Scene::parse(&scene_text, &file) {
            Ok(s) => (s, None),
            Err(e) => (
                Scene::parse(DEFAULT_SCENE, crate::scene::DEFAULT_SCENE_FILE)
                    .expect("default scene"),
                Some(format!("{e}; showing the default scene")),
            ),
        };
        let mut sim = Sim {
            scene,
            scene_text,
            file,
            state: None,
            running,
            error,
            steps_per_frame: 20,
            tess_every: 1000,
            inject_panic: false,
            series: Series::default(),
            pending_reset: false,
            links,
            rate_window: (Instant::now(), 0),
            steps_per_s: 0.0,
            last_publish: Instant::now(),
            cells: None,
            run_for: None,
            ran_for: None,
            start: None,
            live: vec![],
        };
        // A saved state whose scene does not read is not used (the error says why).
        sim.start = saved.filter(|_| sim.error.is_none());
        sim.reset();
        sim
    }

    /// Back to the saved start, when there is one, else to the scene's loose start.
    fn reset(&mut self) {
        let Some(start) = self.start.as_deref() else {
            self.rebuild();
            return;
        };
        let mut state = start.clone();
        state.reopen();
        for &(p, v) in &self.live {
            apply_live(&mut state, p, v);
        }
        self.run_for = None;
        self.cells = None;
        self.pending_reset = false;
        self.series = Series::default();
        for r in &state.series {
            self.series.rows.push(*r);
        }
        self.state = Some(state);
        self.tessellate();
        self.publish(true);
    }

    /// The scene built afresh: its loose start.
    fn rebuild(&mut self) {
        self.run_for = None;
        self.series = Series::default();
        self.cells = None;
        self.pending_reset = false;
        let scene = self.scene.clone();
        let (file, text) = (self.file.clone(), self.scene_text.clone());
        match std::panic::catch_unwind(|| crate::run::start(&scene, &file, &text)) {
            Ok(Ok((s, _))) => {
                self.series.rows.push(s.row());
                self.state = Some(s);
                if self
                    .error
                    .as_deref()
                    .is_some_and(|e| !e.contains("default scene"))
                {
                    self.error = None;
                }
            }
            Ok(Err(e)) => {
                self.error = Some(e.to_string());
                self.running = false;
            }
            Err(p) => {
                self.error = Some(format!(
                    "panic while building the scene: {}",
                    panic_text(&*p)
                ));
                self.running = false;
            }
        }
        self.tessellate();
        self.publish(true);
    }

    fn handle(&mut self, c: SimCommand) -> bool {
        match c {
            SimCommand::Run => {
                self.start_running();
            }
            SimCommand::Pause => {
                self.running = false;
                self.run_for = None;
            }
            SimCommand::RunFor { steps, id } => {
                if self.start_running() {
                    self.run_for = Some((
                        id,
                        self.step(),
                        self.step().saturating_add(steps),
                        Instant::now(),
                    ));
                }
            }
            SimCommand::Step => {
                self.running = false;
                self.advance(1);
            }
            SimCommand::StepsPerFrame(n) => self.steps_per_frame = n.max(1),
            SimCommand::Reset => {
                self.error = None;
                self.reset();
            }
            SimCommand::ResetLoose => {
                self.error = None;
                self.rebuild();
            }
            SimCommand::Load(path) => self.load(&path),
            SimCommand::SetParam(p, v) => self.set_param(p, v),
            SimCommand::TessEvery(n) => self.tess_every = n,
            SimCommand::InjectPanic => self.inject_panic = true,
            SimCommand::Quit => return false,
        }
        self.publish(true);
        true
    }

    /// Loads a scene file and builds it; a file that cannot be read or parsed leaves the
    /// current scene and says why.
    fn load(&mut self, path: &Path) {
        match std::fs::read_to_string(path)
            .map_err(|e| format!("{}: {e}", path.display()))
            .and_then(|t| {
                let f = path.display().to_string();
                Scene::parse(&t, &f)
                    .map(|s| (s, t, f))
                    .map_err(|e| e.to_string())
            }) {
            Ok((s, t, f)) => {
                self.start = None;
                self.scene = s;
                self.scene_text = t;
                self.file = f;
                self.error = None;
                self.rebuild();
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Changes a parameter of the scene; a live one applies to the running state at once.
    fn set_param(&mut self, p: Param, v: f64) {
        p.set(&mut self.scene, v);
        self.scene_text = toml::to_string(&self.scene).unwrap_or_default();
        if p.needs_reset() {
            // The saved start is of the scene as it was: a reset builds the new one.
            self.start = None;
            self.pending_reset = true;
        } else if let Some(st) = self.state.as_mut() {
            apply_live(st, p, v);
            self.live.push((p, v));
            self.series.steady_after_mark = None;
            self.series.marks.push(Mark {
                time: st.world.time,
                label: format!("{} = {v}", p.label()),
            });
        }
    }

    /// Runs from now on unless the scene is finished or failed; whether it runs.
    fn start_running(&mut self) -> bool {
        if self
            .state
            .as_ref()
            .is_some_and(|s| s.active_stage().is_some())
            && self.error.is_none()
        {
            self.running = true;
            self.rate_window = (Instant::now(), self.step());
        }
        self.running
    }

    fn step(&self) -> u64 {
        self.state.as_ref().map_or(0, |s| s.world.step)
    }

    /// Advances `n` steps, catching errors and panics.
    fn advance(&mut self, n: u32) {
        let Some(state) = self.state.as_mut() else {
            return;
        };
        let first = state.world.step;
        let tess_every = self.tess_every;
        let mut rows = Vec::new();
        let mut want_tess = false;
        let inject = std::mem::take(&mut self.inject_panic);
        // The window's flow goes on past the strain target; a benchmark pass stops there.
        let on = self.run_for.is_none();
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            if inject {
                panic!("injected fault in the simulation thread");
            }
            let mut done = 0u64;
            while done < u64::from(n) {
                // The steps up to the next row or tessellation run at once.
                let step = state.world.step;
                let next = crate::run::next_multiple_after(step, 50)
                    .min(crate::run::next_multiple_after(step, tess_every));
                let max = (u64::from(n) - done).min(next - step);
                let (going, calls) = if on {
                    state.advance_on_up_to(max)?
                } else {
                    state.advance_up_to(max)?
                };
                done += calls;
                let step = state.world.step;
                if step.is_multiple_of(50) {
                    rows.push(state.row());
                }
                if tess_every > 0 && step.is_multiple_of(tess_every) {
                    want_tess = true;
                }
                if !going {
                    break;
                }
            }
            Ok::<(), crate::run::RunError>(())
        }))
        .map_err(Failure::Panic)
        .and_then(|r| r.map_err(Failure::Step));
        let finished = state.active_stage().is_none();
        for r in rows {
            self.series.rows.push(r);
        }
        if let Err(e) = result {
            self.stop_on(e);
        }
        if finished {
            self.running = false;
        }
        self.links
            .steps_run
            .fetch_add(self.step().saturating_sub(first), Ordering::Relaxed);
        if want_tess {
            self.tessellate();
            self.update_steady();
        }
    }

    /// Stops running on a failed step, and says why; after a panic the state may be
    /// half-updated: it is kept for inspection, but not run on.
    fn stop_on(&mut self, failure: Failure) {
        self.running = false;
        let step = self.step();
        self.error = Some(match failure {
            Failure::Step(e) => format!("step {step}: {e}"),
            Failure::Panic(p) => {
                if let Some(s) = self.state.as_mut() {
                    s.halt();
                }
                format!(
                    "the simulation panicked at step {step}: {}",
                    panic_text(&*p)
                )
            }
        });
    }

    /// The steady state since the last live change, by the same test as a run's report.
    fn update_steady(&mut self) {
        let Some(mark) = self.series.marks.last() else {
            return;
        };
        let since: Vec<SeriesRow> = self
            .series
            .rows
            .iter()
            .filter(|r| r.time >= mark.time)
            .copied()
            .collect();
        self.series.steady_after_mark = steady_state(&since, STEADY_BLOCK);
    }

    /// Mean LFFS and its profile (skipped silently when the tessellation fails).
    fn tessellate(&mut self) {
        let Some(state) = self.state.as_ref() else {
            return;
        };
        if self.tess_every == 0 {
            return;
        }
        let s = state.snapshot();
        let Ok(Ok((v, packing))) =
            std::panic::catch_unwind(AssertUnwindSafe(|| crate::analysis::grain::cell_values(&s)))
        else {
            return;
        };
        self.cells = Some(Arc::new(GrainCells::new(
            s.step,
            &s.ids[..s.n_free],
            &v,
            &packing,
        )));
        let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if finite.is_empty() {
            return;
        }
        self.series
            .lffs
            .push([s.time, finite.iter().sum::<f64>() / finite.len() as f64]);
        self.series.lffs_profile = lffs_profile(&s, &v);
    }

    fn publish(&mut self, force: bool) {
        // A frame the window has not taken yet would only be replaced: building snapshots
        // faster than the window draws them costs the simulation time for nothing.
        if !force && (self.last_publish.elapsed() < PUBLISH_INTERVAL || self.links.latest.is_full())
        {
            return;
        }
        let Some(state) = self.state.as_ref() else {
            // Nothing built: publish an empty snapshot so the window can show the error.
            return;
        };
        self.last_publish = Instant::now();
        let stage = state.active_stage();
        let f = SimFrame {
            snapshot: Arc::new(state.snapshot()),
            series: Arc::new(self.series.clone()),
            cells: self.cells.clone(),
            tess_every: self.tess_every,
            ran_for: self.ran_for,
            running: self.running,
            error: self.error.clone(),
            stage,
            strain: state.strain(),
            strain_target: state.strain_target(),
            past_target: state.past_target(),
            resets_to_state: self.start.is_some(),
            steps_per_s: self.steps_per_s,
            steps_per_frame: self.steps_per_frame,
            scene_name: self.scene.name.clone(),
            scene: Arc::new(self.scene.clone()),
            pending_reset: self.pending_reset,
        };
        self.links.latest.put(Arc::new(f));
        // Only changes of state, or a window waiting for this frame, wake the window; while
        // running it fetches frames at its own picture rate (a wake-up per frame would
        // repaint it 30 times a second).
        let wanted = self.links.wanted.swap(false, Ordering::SeqCst);
        if (force || wanted)
            && let Some(n) = &self.links.notify
        {
            n();
        }
    }

    pub(super) fn serve(&mut self, rx: Receiver<SimCommand>) {
        loop {
            match self.next_command(&rx) {
                Next::Quit => return,
                Next::Command(c) => {
                    if !self.handle(c) {
                        return;
                    }
                }
                Next::Idle if self.running => self.run_batch(),
                Next::Idle => {}
            }
        }
    }

    /// Commands first; block (a while) only while paused.
    fn next_command(&self, rx: &Receiver<SimCommand>) -> Next {
        if self.running {
            match rx.try_recv() {
                Ok(c) => Next::Command(c),
                Err(TryRecvError::Empty) => Next::Idle,
                Err(TryRecvError::Disconnected) => Next::Quit,
            }
        } else {
            match rx.recv_timeout(Duration::from_millis(200)) {
                Ok(c) => Next::Command(c),
                Err(RecvTimeoutError::Timeout) => Next::Idle,
                Err(RecvTimeoutError::Disconnected) => Next::Quit,
            }
        }
    }

    /// One batch of steps while running (cut short at an open `RunFor`'s end), then the
    /// speed and a publication.
    fn run_batch(&mut self) {
        let n = match self.run_for {
            Some((_, _, target, _)) => target
                .saturating_sub(self.step())
                .min(u64::from(self.steps_per_frame)) as u32,
            None => self.steps_per_frame,
        };
        self.advance(n);
        if let Some((id, first, target, t0)) = self.run_for
            && (self.step() >= target || !self.running)
        {
            self.ran_for = Some((id, self.step() - first, t0.elapsed()));
            self.run_for = None;
            self.running = false;
        }
        let (t0, s0) = self.rate_window;
        let el = t0.elapsed().as_secs_f64();
        if el >= 1.0 {
            self.steps_per_s = (self.step().saturating_sub(s0)) as f64 / el;
            self.rate_window = (Instant::now(), self.step());
        }
        let stopped = !self.running;
        self.publish(stopped);
    }
}

/// Why a batch of steps stopped early.
enum Failure {
    Step(crate::run::RunError),
    Panic(Box<dyn std::any::Any + Send>),
}

/// What the loop found on the channel.
enum Next {
    Command(SimCommand),
    Idle,
    Quit,
}

/// Applies a live parameter to the running state.
fn apply_live(st: &mut RunState, p: Param, v: f64) {
    match p {
        Param::Pressure => st.set_pressure(v),
        Param::ShearVelocity => st.set_shear_velocity(v),
        _ => {}
    }
}

/// Mean LFFS against height (mean diameters above the bottom plate), one-diameter bins.
fn lffs_profile(s: &Snapshot, lffs: &[f64]) -> Vec<[f64; 2]> {
    let slab = FlowSlab::of(s);
    let nb = slab.bins(1.0);
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for (i, x) in lffs.iter().enumerate() {
        if x.is_finite() {
            let b = slab.bin(s.pos[i].z, 1.0);
            sum[b] += x;
            cnt[b] += 1;
        }
    }
    (0..nb)
        .filter(|&b| cnt[b] > 0)
        .map(|b| [b as f64 + 0.5, sum[b] / cnt[b] as f64])
        .collect()
}
