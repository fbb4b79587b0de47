//! The driver loop: steps a [`RunState`] to its end, writing the series, dumps, snapshots and
//! checkpoints (and VTK frames) its [`OutputPlan`] asks for, and telling a [`RunObserver`] what happens. It prints
//! nothing: progress bars and Ctrl-C belong to the command that attaches an observer.

use super::checkpoint::write_checkpoint;
use super::energy_log::EnergyLog;
use super::{RunError, RunState, SeriesRow, StageKind, io_err};
use crate::io::{atomic_write, checkpoint};
use crate::record::vtk::VtkSeries;
use crate::scene::Scene;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Where and how often to write.
#[derive(Clone, Debug)]
pub struct OutputPlan {
    pub dir: PathBuf,
    pub series_every: u64,
    pub dump_every: u64,
    /// Steps between VTK frames into `dir/vtk` (0: none); the starting state is one too.
    pub vtk_every: u64,
    pub checkpoint_every: u64,
    /// Wall time between checkpoints, beside `checkpoint_every` (None: no such interval).
    pub checkpoint_wall: Option<Duration>,
    pub snapshot_every: u64,
    pub snapshot_shear_only: bool,
    /// Steps between rows of the energy series (0: the energy ledger stays off).
    pub energy_every: u64,
}

impl OutputPlan {
    /// The plan a scene asks for, into `dir`.
    pub fn from_scene(scene: &Scene, dir: PathBuf) -> OutputPlan {
        OutputPlan {
            dir,
            series_every: scene.output.timeseries_every,
            dump_every: scene.output.dump_every,
            vtk_every: scene.output.vtk_every,
            checkpoint_every: scene.output.checkpoint_every,
            checkpoint_wall: minutes(scene.output.checkpoint_minutes),
            snapshot_every: scene.output.snapshot_every,
            snapshot_shear_only: scene.output.snapshot_shear_only,
            energy_every: scene.output.energy_every,
        }
    }
}

/// A VTK frame that could not be made or written, as the run's I/O error on its folder.
fn vtk_err(dir: &std::path::Path) -> impl Fn(anyhow::Error) -> RunError + '_ {
    move |e| RunError::Io {
        path: dir.display().to_string(),
        source: std::io::Error::other(format!("VTK frame: {e:#}")),
    }
}

/// A positive finite number of minutes as a duration (anything else: none).
fn minutes(m: f64) -> Option<Duration> {
    (m > 0.0)
        .then(|| Duration::try_from_secs_f64(60.0 * m).ok())
        .flatten()
}

/// Why a run stops before its end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stopping {
    /// The observer asked to stop; a checkpoint of the state now follows.
    Interrupted,
    /// A step failed its checks; the last good state becomes the checkpoint.
    Fault,
}

/// What a command attaches to a run (a progress bar, a recording, a stop request). Every method
/// does nothing by default; `()` is the observer that watches nothing.
pub trait RunObserver {
    /// Before the first step, and whenever the run enters another stage (or its end).
    fn stage_started(&mut self, _state: &RunState) {}
    /// A row was added to the time series.
    fn row_added(&mut self, _row: &SeriesRow) {}
    /// After every step, once its row, dump, snapshot and checkpoint are written; after the
    /// last of the steps the driver ran at once (see [`next_look`](Self::next_look)).
    fn stepped(&mut self, _state: &RunState) {}
    /// The next step whose state this observer reads in `stepped`: the driver may run the
    /// steps up to it at once, which saves a pass over the grains per step. Every step by
    /// default; `u64::MAX` for an observer that reads nothing but the step count.
    fn next_look(&self, state: &RunState) -> u64 {
        state.world.step + 1
    }
    /// Asked before every step: `true` writes a checkpoint and ends the run with
    /// [`RunError::Interrupted`].
    fn stop_requested(&mut self) -> bool {
        false
    }
    /// The run stops early; called before its checkpoint is written.
    fn stopping(&mut self, _why: Stopping) {}
    /// The run reached its end or its step budget; called before the last checkpoint.
    fn finished(&mut self, _state: &RunState) {}
}

impl RunObserver for () {
    fn next_look(&self, _state: &RunState) -> u64 {
        u64::MAX
    }
}

/// An observer lent for one run.
impl<T: RunObserver + ?Sized> RunObserver for &mut T {
    fn stage_started(&mut self, state: &RunState) {
        (**self).stage_started(state);
    }
    fn row_added(&mut self, row: &SeriesRow) {
        (**self).row_added(row);
    }
    fn stepped(&mut self, state: &RunState) {
        (**self).stepped(state);
    }
    fn next_look(&self, state: &RunState) -> u64 {
        (**self).next_look(state)
    }
    fn stop_requested(&mut self) -> bool {
        (**self).stop_requested()
    }
    fn stopping(&mut self, why: Stopping) {
        (**self).stopping(why);
    }
    fn finished(&mut self, state: &RunState) {
        (**self).finished(state);
    }
}

/// An observer that may be absent.
impl<T: RunObserver> RunObserver for Option<T> {
    fn stage_started(&mut self, state: &RunState) {
        if let Some(o) = self {
            o.stage_started(state);
        }
    }
    fn row_added(&mut self, row: &SeriesRow) {
        if let Some(o) = self {
            o.row_added(row);
        }
    }
    fn stepped(&mut self, state: &RunState) {
        if let Some(o) = self {
            o.stepped(state);
        }
    }
    fn next_look(&self, state: &RunState) -> u64 {
        self.as_ref().map_or(u64::MAX, |o| o.next_look(state))
    }
    fn stop_requested(&mut self) -> bool {
        self.as_mut().is_some_and(|o| o.stop_requested())
    }
    fn stopping(&mut self, why: Stopping) {
        if let Some(o) = self {
            o.stopping(why);
        }
    }
    fn finished(&mut self, state: &RunState) {
        if let Some(o) = self {
            o.finished(state);
        }
    }
}

/// Two observers, told in order.
impl<A: RunObserver, B: RunObserver> RunObserver for (A, B) {
    fn stage_started(&mut self, state: &RunState) {
        self.0.stage_started(state);
        self.1.stage_started(state);
    }
    fn row_added(&mut self, row: &SeriesRow) {
        self.0.row_added(row);
        self.1.row_added(row);
    }
    fn stepped(&mut self, state: &RunState) {
        self.0.stepped(state);
        self.1.stepped(state);
    }
    fn next_look(&self, state: &RunState) -> u64 {
        self.0.next_look(state).min(self.1.next_look(state))
    }
    fn stop_requested(&mut self) -> bool {
        // Both are asked, so neither misses a request.
        let a = self.0.stop_requested();
        let b = self.1.stop_requested();
        a || b
    }
    fn stopping(&mut self, why: Stopping) {
        self.0.stopping(why);
        self.1.stopping(why);
    }
    fn finished(&mut self, state: &RunState) {
        self.0.finished(state);
        self.1.finished(state);
    }
}

/// An observer that calls `.0` after every step (or run of steps), and reads the state at
/// every multiple of `.1` steps (1: every step).
pub struct OnStep<F: FnMut(&RunState)>(pub F, pub u64);

impl<F: FnMut(&RunState)> RunObserver for OnStep<F> {
    fn stepped(&mut self, state: &RunState) {
        (self.0)(state);
    }
    fn next_look(&self, state: &RunState) -> u64 {
        next_multiple_after(state.world.step, self.1.max(1))
    }
}

/// Steps between in-memory copies of the state kept for a fault (a multiple of the check
/// interval, so the copy has passed the checks).
fn good_every(check_interval: u64) -> u64 {
    let c = check_interval.max(1);
    c * 1000u64.div_ceil(c)
}

/// Writes the energy series, when there is one. It goes to disk with each checkpoint: a run
/// resumed from that checkpoint starts a new ledger there, so nothing after it is needed.
fn flush(energy: &mut Option<EnergyLog>) -> Result<(), RunError> {
    energy.as_mut().map_or(Ok(()), EnergyLog::flush)
}

/// The first multiple of `every` after `step` (`u64::MAX` when `every` is 0): where an
/// observer that reads every `every` steps next looks.
pub fn next_multiple_after(step: u64, every: u64) -> u64 {
    step.checked_div(every)
        .map_or(u64::MAX, |k| k.saturating_add(1).saturating_mul(every))
}

/// Most steps run at once, so that a stop request waits for about 4e6 particle-steps (about
/// a second) at most.
fn batch_cap(spheres: usize) -> u64 {
    (4_000_000 / spheres.max(1) as u64).clamp(1, 1000)
}

/// Runs to the end (or `max_steps` more steps), writing what `plan` asks for.
pub fn drive(
    state: &mut RunState,
    plan: &OutputPlan,
    max_steps: Option<u64>,
) -> Result<(), RunError> {
    drive_observed(state, plan, max_steps, &mut ())
}

/// [`drive`], telling `observer` what happens.
pub fn drive_observed(
    state: &mut RunState,
    plan: &OutputPlan,
    max_steps: Option<u64>,
    observer: &mut dyn RunObserver,
) -> Result<(), RunError> {
    std::fs::create_dir_all(&plan.dir).map_err(io_err(&plan.dir))?;
    let mut last_stage = usize::MAX;
    let mut done = 0u64;
    let keep_every = good_every(state.world.limits.check_interval);
    let mut last_good: Option<Box<RunState>> = None;
    // The wall-clock interval counts from the start (or the resume) and from each checkpoint;
    // when a checkpoint is written changes no bit of the trajectory.
    let mut last_written = Instant::now();
    // Whether the state changed since the last checkpoint.
    let mut unsaved = true;
    if state.series.is_empty() && plan.series_every > 0 {
        let r = state.row();
        state.series.push(r);
    }
    // The generated state itself, when snapshots cover compaction.
    if state.world.step == 0 && plan.snapshot_every > 0 && !plan.snapshot_shear_only {
        let path = plan.dir.join("snap.0000000000.bin");
        checkpoint::save(&path, &state.snapshot()).map_err(io_err(&path))?;
    }
    let mut energy = EnergyLog::open(state, &plan.dir, plan.energy_every)?;
    let mut vtk = if plan.vtk_every > 0 {
        let dir = plan.dir.join("vtk");
        let mut v = VtkSeries::open(&dir, state.world.step).map_err(vtk_err(&dir))?;
        if state.world.step == 0 {
            v.write_frame(&state.snapshot()).map_err(vtk_err(&dir))?;
        }
        Some(v)
    } else {
        None
    };
    loop {
        if last_stage != state.stage {
            last_stage = state.stage;
            observer.stage_started(state);
        }
        if max_steps.is_some_and(|m| done >= m) {
            break;
        }
        if observer.stop_requested() {
            observer.stopping(Stopping::Interrupted);
            flush(&mut energy)?;
            write_checkpoint(state, plan)?;
            return Err(RunError::Interrupted {
                step: state.world.step,
            });
        }
        let batch = [
            plan.series_every,
            plan.dump_every,
            plan.vtk_every,
            plan.snapshot_every,
            plan.energy_every,
            plan.checkpoint_every,
            keep_every,
        ]
        .into_iter()
        .map(|every| next_multiple_after(state.world.step, every) - state.world.step)
        .chain([
            observer
                .next_look(state)
                .saturating_sub(state.world.step)
                .max(1),
            max_steps.map_or(u64::MAX, |m| m - done),
            batch_cap(state.world.len()),
        ])
        .min()
        .unwrap_or(1);
        let going = match state.advance_up_to(batch) {
            Ok((g, calls)) => {
                done += calls;
                g
            }
            Err(RunError::BlowUp(err)) => {
                observer.stopping(Stopping::Fault);
                flush(&mut energy)?;
                // The last copy that passed the checks becomes the checkpoint (with its series).
                let checkpoint_step = match last_good.as_deref() {
                    Some(good) => {
                        write_checkpoint(good, plan)?;
                        Some(good.world.step)
                    }
                    None => None,
                };
                return Err(RunError::Fault {
                    err,
                    checkpoint_step,
                });
            }
            Err(e) => return Err(e),
        };
        unsaved = true;
        let step = state.world.step;
        if plan.series_every > 0
            && step.is_multiple_of(plan.series_every)
            && state.series.last().is_none_or(|r| r.step != step)
        {
            let r = state.row();
            observer.row_added(&r);
            state.series.push(r);
        }
        // One snapshot for the dump and the snapshot file of the same step.
        let mut snap = None;
        if plan.dump_every > 0 && step.is_multiple_of(plan.dump_every) {
            let snap = snap.get_or_insert_with(|| state.snapshot());
            let path = plan.dir.join(format!("dump.{step:010}.txt"));
            atomic_write(&path, crate::io::dump_text(snap).as_bytes()).map_err(io_err(&path))?;
        }
        if let Some(v) = vtk.as_mut()
            && step.is_multiple_of(plan.vtk_every)
        {
            let snap = snap.get_or_insert_with(|| state.snapshot());
            v.write_frame(snap).map_err(vtk_err(v.dir()))?;
        }
        if plan.snapshot_every > 0
            && step.is_multiple_of(plan.snapshot_every)
            && (!plan.snapshot_shear_only || state.stage_kind() == StageKind::Shear)
        {
            let path = plan.dir.join(format!("snap.{step:010}.bin"));
            let snap = snap.get_or_insert_with(|| state.snapshot());
            checkpoint::save(&path, snap).map_err(io_err(&path))?;
        }
        if let Some(log) = energy.as_mut() {
            log.step(state, !going);
        }
        if (plan.checkpoint_every > 0 && step.is_multiple_of(plan.checkpoint_every))
            || plan
                .checkpoint_wall
                .is_some_and(|w| last_written.elapsed() >= w)
        {
            flush(&mut energy)?;
            write_checkpoint(state, plan)?;
            last_written = Instant::now();
            unsaved = false;
        }
        if step.is_multiple_of(keep_every) {
            last_good = Some(Box::new(state.clone()));
        }
        observer.stepped(state);
        if !going {
            break;
        }
    }
    observer.finished(state);
    flush(&mut energy)?;
    // Written already: writing again would make checkpoint.prev.bin the same state.
    if unsaved {
        write_checkpoint(state, plan)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = r#"
name = "tiny"
[material]
density = 1000.0
youngs_modulus = 1.0e7
poisson_ratio = 0.15
restitution = 0.9
friction = 0.5
[domain]
size = [0.05, 0.05, 0.05]
periodic = [false, false, false]
gravity = [0.0, 0.0, -9.81]
[[grains.list]]
position = [0.025, 0.025, 0.02]
radius = 0.003
[[grains.list]]
position = [0.025, 0.026, 0.03]
radius = 0.003
[walls]
kind = "flat"
[time]
duration = 0.01
[output]
timeseries_every = 10
"#;

    /// Counts what the driver tells it; asks to stop after `stop_after` steps.
    #[derive(Default)]
    struct Counter {
        stages: Vec<Option<StageKind>>,
        rows: Vec<u64>,
        steps: u64,
        stopping: Vec<Stopping>,
        finished: u32,
        stop_after: Option<u64>,
    }

    impl RunObserver for Counter {
        fn stage_started(&mut self, state: &RunState) {
            self.stages.push(state.active_stage());
        }
        fn row_added(&mut self, row: &SeriesRow) {
            self.rows.push(row.step);
        }
        fn stepped(&mut self, _: &RunState) {
            self.steps += 1;
        }
        fn stop_requested(&mut self) -> bool {
            self.stop_after.is_some_and(|n| self.steps >= n)
        }
        fn stopping(&mut self, why: Stopping) {
            self.stopping.push(why);
        }
        fn finished(&mut self, _: &RunState) {
            self.finished += 1;
        }
    }

    #[test]
    fn the_next_look_is_the_next_multiple_and_never_overflows() {
        assert_eq!(next_multiple_after(0, 50), 50);
        assert_eq!(next_multiple_after(49, 50), 50);
        assert_eq!(next_multiple_after(50, 50), 100);
        assert_eq!(next_multiple_after(7, 0), u64::MAX);
        assert_eq!(next_multiple_after(u64::MAX - 1, 10), u64::MAX);
        assert_eq!(batch_cap(1), 1000);
        assert_eq!(batch_cap(1_000_000), 4);
        assert_eq!(batch_cap(10_000_000), 1);
    }

    #[test]
    fn the_observer_hears_every_event_and_can_stop_the_run() {
        let scene = Scene::parse(TINY, "tiny.toml").unwrap();
        let (mut state, _) = crate::run::start(&scene, "tiny.toml", TINY).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let plan = OutputPlan::from_scene(&scene, dir.path().to_path_buf());
        let mut first = Counter {
            stop_after: Some(25),
            ..Counter::default()
        };
        let err = drive_observed(&mut state, &plan, None, &mut first).unwrap_err();
        assert!(matches!(err, RunError::Interrupted { step: 25 }), "{err}");
        assert_eq!(first.stages, [Some(StageKind::Free)]);
        assert_eq!(first.rows, [10, 20]);
        assert_eq!(first.steps, 25);
        assert_eq!(first.stopping, [Stopping::Interrupted]);
        assert_eq!(first.finished, 0);
        assert!(super::super::checkpoint_path(dir.path()).exists());

        let mut rest = Counter::default();
        drive_observed(&mut state, &plan, None, &mut rest).unwrap();
        let total = match state.stages[0] {
            crate::scene::Stage::Free { steps } => steps,
            _ => unreachable!("a scene without shear runs one free stage"),
        };
        assert_eq!(state.world.step, total);
        // The run ends inside its one stage's loop: no further stage is announced.
        assert_eq!(rest.stages, [Some(StageKind::Free)]);
        // The last call only closes the stage: it counts as a step without moving the world.
        assert_eq!(rest.steps, total - 25 + 1);
        assert_eq!(rest.finished, 1);
        assert!(rest.stopping.is_empty());
        assert_eq!(rest.rows.first(), Some(&30));
        assert_eq!(state.series.len(), 1 + first.rows.len() + rest.rows.len());
    }
}
