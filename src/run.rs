//! The run driver: stages (compaction, shear, free), time series, dumps, checkpoints, progress.

use crate::dem::World;
use crate::dem::stability::BlowUp;
use crate::io::{Csv, atomic_write, checkpoint};
pub use crate::observe::{
    SeriesRow, StageKind, SteadyState, coordination, observe, series_header, steady_state,
};
use crate::scene::{Built, Scene, Stage};
use crate::snapshot::Snapshot;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The whole state of a run: enough to continue bitwise-exactly from a checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    pub scene_file: String,
    pub scene_text: String,
    pub world: World,
    pub stages: Vec<Stage>,
    pub stage: usize,
    pub stage_step: u64,
    /// Planned steps of the current stage (compaction: its cap).
    pub stage_total: u64,
    pub servo_plate: Option<usize>,
    window_sum: f64,
    window_n: u64,
    good_windows: u32,
    pub shear_start_time: f64,
    pub shear_start_step: u64,
    pub shear_height: f64,
    pub compaction_steps: Option<u64>,
    pub series: Vec<SeriesRow>,
    pub finished: bool,
    /// Fault injection for tests: make grain `.1`'s velocity NaN right after step `.0`.
    #[serde(skip)]
    pub inject_nan: Option<(u64, usize)>,
}

/// Where and how often to write.
#[derive(Clone, Debug)]
pub struct OutputPlan {
    pub dir: PathBuf,
    pub series_every: u64,
    pub dump_every: u64,
    pub checkpoint_every: u64,
    pub snapshot_every: u64,
    pub snapshot_shear_only: bool,
    pub progress: bool,
}

impl OutputPlan {
    /// The plan a scene asks for, into `dir`.
    pub fn from_scene(scene: &Scene, dir: PathBuf, progress: bool) -> OutputPlan {
        OutputPlan {
            dir,
            series_every: scene.output.timeseries_every,
            dump_every: scene.output.dump_every,
            checkpoint_every: scene.output.checkpoint_every,
            snapshot_every: scene.output.snapshot_every,
            snapshot_shear_only: scene.output.snapshot_shear_only,
            progress,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    BlowUp(#[from] BlowUp),
    #[error(
        "compaction did not reach P within {tolerance:.1} % in {steps} steps (last window mean {p_mean:.4e} Pa, target {target:.4e} Pa); raise shear.compaction_max_time or shear.compaction_max_speed"
    )]
    CompactionStalled {
        steps: u64,
        p_mean: f64,
        target: f64,
        tolerance: f64,
    },
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("interrupted at step {step}; the checkpoint is written: continue with --resume")]
    Interrupted { step: u64 },
    #[error("{err}\n(the checkpoint holds the last good state{})", match checkpoint_step { Some(s) => format!(", step {s}"), None => String::from(": the last one written before the fault") })]
    Fault {
        err: BlowUp,
        checkpoint_step: Option<u64>,
    },
}

/// Steps between in-memory copies of the state kept for a fault (a multiple of the check
/// interval, so the copy has passed the checks).
fn good_every(check_interval: u64) -> u64 {
    let c = check_interval.max(1);
    c * 1000u64.div_ceil(c)
}

/// Set by SIGINT (Ctrl-C): the run stops after the current step and writes a checkpoint.
pub static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Installs the SIGINT handler once: the handler only sets [`INTERRUPTED`] (async-signal-safe).
pub fn install_interrupt_handler() {
    extern "C" fn on_sigint(_: libc::c_int) {
        INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
    }
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: the handler touches one atomic and nothing else.
        unsafe {
            libc::signal(
                libc::SIGINT,
                on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    });
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl RunState {
    pub fn new(built: Built, scene_file: &str, scene_text: &str) -> RunState {
        let mut s = RunState {
            scene_file: scene_file.to_string(),
            scene_text: scene_text.to_string(),
            world: built.world,
            stages: built.stages,
            stage: 0,
            stage_step: 0,
            stage_total: 0,
            servo_plate: built.servo_plate,
            window_sum: 0.0,
            window_n: 0,
            good_windows: 0,
            shear_start_time: 0.0,
            shear_start_step: 0,
            shear_height: 0.0,
            compaction_steps: None,
            series: vec![],
            finished: false,
            inject_nan: None,
        };
        s.enter_stage();
        s
    }

    /// The kind of the current stage; past the last stage, `Free` (the kind rows carry then).
    pub fn stage_kind(&self) -> StageKind {
        self.stages
            .get(self.stage)
            .map_or(StageKind::Free, Stage::kind)
    }

    /// The stage being run, `None` once the run is finished.
    pub fn active_stage(&self) -> Option<StageKind> {
        (!self.finished).then(|| self.stage_kind())
    }

    /// Sets the confining pressure P of every servo plate, at once.
    pub fn set_pressure(&mut self, pressure: f64) {
        for plate in self.world.plates.iter_mut() {
            if let Some(s) = plate.servo.as_mut() {
                s.pressure = pressure;
            }
        }
    }

    /// Sets the shear velocity of every shear stage, and of the plate when shearing now.
    pub fn set_shear_velocity(&mut self, velocity: f64) {
        let in_shear = matches!(
            self.stages.get(self.stage),
            Some(Stage::Shear { .. } | Stage::ShearCompaction { .. })
        );
        for stage in self.stages.iter_mut() {
            if let Stage::Shear { velocity: v, .. } | Stage::ShearCompaction { velocity: v, .. } =
                stage
            {
                *v = velocity;
            }
        }
        if in_shear && let Some(k) = self.servo_plate {
            self.world.plates[k].velocity.y = velocity;
        }
    }

    /// Ends the run where it stands (its state is kept for inspection but not run on).
    pub fn halt(&mut self) {
        self.finished = true;
    }

    /// Configures the world for the current stage.
    fn enter_stage(&mut self) {
        self.stage_step = 0;
        let Some(stage) = self.stages.get(self.stage).cloned() else {
            self.finished = true;
            return;
        };
        match stage {
            Stage::Compaction {
                max_steps,
                max_speed,
                ..
            } => {
                self.stage_total = max_steps;
                if let Some(k) = self.servo_plate
                    && let Some(s) = self.world.plates[k].servo.as_mut()
                {
                    s.max_speed = max_speed;
                }
            }
            Stage::Shear {
                strain,
                velocity,
                max_speed,
            } => {
                let (_, _, h, _) = observe(&self.world, self.servo_plate);
                self.shear_height = h;
                self.shear_start_time = self.world.time;
                self.shear_start_step = self.world.step;
                self.stage_total = if velocity > 0.0 {
                    (strain * h / (velocity * self.world.dt)).ceil() as u64
                } else {
                    0
                };
                if let Some(k) = self.servo_plate {
                    let plate = &mut self.world.plates[k];
                    plate.velocity.y = velocity;
                    if let Some(s) = plate.servo.as_mut() {
                        s.max_speed = max_speed;
                        // Shear runs under the plain servo law.
                        s.approach = false;
                        s.floor_speed = 0.0;
                    }
                }
            }
            Stage::Free { steps } => self.stage_total = steps,
            Stage::ShearCompaction {
                max_steps,
                compaction_max_speed,
                velocity,
                ..
            } => {
                // A cap for the progress bar; the stage ends on its strain.
                self.stage_total = max_steps;
                self.shear_start_time = self.world.time;
                self.shear_start_step = self.world.step;
                if let Some(k) = self.servo_plate {
                    let plate = &mut self.world.plates[k];
                    plate.velocity.y = velocity;
                    if let Some(s) = plate.servo.as_mut() {
                        s.max_speed = compaction_max_speed;
                    }
                }
            }
        }
    }

    /// The compaction test of the current stage is met: the servo takes the shear settings.
    fn compacted_while_shearing(&mut self) {
        let Some(Stage::ShearCompaction {
            max_speed,
            compacted,
            ..
        }) = self.stages.get_mut(self.stage)
        else {
            return;
        };
        *compacted = true;
        let max_speed = *max_speed;
        let (_, _, h, _) = observe(&self.world, self.servo_plate);
        self.shear_height = h;
        if let Some(k) = self.servo_plate
            && let Some(s) = self.world.plates[k].servo.as_mut()
        {
            s.max_speed = max_speed;
            s.approach = false;
            s.floor_speed = 0.0;
        }
    }

    /// Shear strain of the shear stage so far (its final value once a run ends in shear).
    pub fn strain(&self) -> f64 {
        if let Some(Stage::ShearCompaction { strain_so_far, .. }) = self.stages.get(self.stage) {
            return *strain_so_far;
        }
        if self.finished
            && let Some(Stage::ShearCompaction { strain_so_far, .. }) = self.stages.last()
        {
            return *strain_so_far;
        }
        let sheared_last = self.finished && matches!(self.stages.last(), Some(Stage::Shear { .. }));
        if (self.stage_kind() == StageKind::Shear || sheared_last) && self.shear_height > 0.0 {
            let v = self
                .servo_plate
                .map_or(0.0, |k| self.world.plates[k].velocity.y);
            v * (self.world.time - self.shear_start_time) / self.shear_height
        } else {
            0.0
        }
    }

    pub fn row(&self) -> SeriesRow {
        let (p, tau, h, phi) = observe(&self.world, self.servo_plate);
        SeriesRow {
            step: self.world.step,
            time: self.world.time,
            stage: self.stage_kind(),
            strain: self.strain(),
            p_wall: p,
            height: h,
            tau,
            mu_eff: if p > 0.0 { tau / p } else { 0.0 },
            kinetic: self.world.kinetic_energy(),
            coordination: coordination(&self.world),
            phi,
            plate_vz: self
                .servo_plate
                .map_or(0.0, |k| self.world.plates[k].velocity.z),
        }
    }

    /// Advances one step and the stage logic. Returns Ok(false) when the run is over.
    pub fn advance(&mut self) -> Result<bool, RunError> {
        if self.finished {
            return Ok(false);
        }
        if self.stage_step >= self.stage_total
            && !matches!(
                self.stages[self.stage],
                Stage::Compaction { .. } | Stage::ShearCompaction { .. }
            )
        {
            self.stage += 1;
            self.enter_stage();
            return Ok(!self.finished);
        }
        self.world.step()?;
        self.stage_step += 1;
        if let Some((at, i)) = self.inject_nan
            && self.world.step == at
        {
            self.world.vel[i] = glam::DVec3::splat(f64::NAN);
        }
        if let Stage::ShearCompaction { .. } = self.stages[self.stage] {
            return self.advance_shear_compaction();
        }
        if let Stage::Compaction {
            tolerance,
            window_steps,
            ..
        } = self.stages[self.stage]
        {
            let k = self.servo_plate.unwrap_or(1);
            let area = self.world.domain.area_normal_to(2);
            let target = self.world.plates[k].servo.map_or(0.0, |s| s.pressure);
            self.window_sum += self.world.plates[k].normal_stress(area);
            self.window_n += 1;
            if self.window_n >= window_steps {
                let mean = self.window_sum / self.window_n as f64;
                self.window_sum = 0.0;
                self.window_n = 0;
                // Two consecutive windows on target: the plate has settled, not just passed by.
                if (mean - target).abs() <= tolerance * target {
                    self.good_windows += 1;
                } else {
                    self.good_windows = 0;
                }
                if self.good_windows >= 2 {
                    self.compaction_steps = Some(self.stage_step);
                    self.stage += 1;
                    self.enter_stage();
                } else if self.stage_step >= self.stage_total {
                    return Err(RunError::CompactionStalled {
                        steps: self.stage_step,
                        p_mean: mean,
                        target,
                        tolerance: 100.0 * tolerance,
                    });
                }
            }
        }
        Ok(!self.finished)
    }

    /// The stage logic of [`Stage::ShearCompaction`] after a step: strain, the compaction
    /// test until it is met, the end.
    fn advance_shear_compaction(&mut self) -> Result<bool, RunError> {
        let (_, _, h, _) = observe(&self.world, self.servo_plate);
        let dt = self.world.dt;
        let v = self
            .servo_plate
            .map_or(0.0, |k| self.world.plates[k].velocity.y);
        let Stage::ShearCompaction {
            tolerance,
            window_steps,
            max_steps,
            strain,
            strain_so_far,
            compacted,
            ..
        } = &mut self.stages[self.stage]
        else {
            return Ok(!self.finished);
        };
        if h > 0.0 {
            *strain_so_far += v * dt / h;
        }
        let (tolerance, window_steps, max_steps) = (*tolerance, *window_steps, *max_steps);
        let done = *strain_so_far >= *strain;
        if !*compacted {
            let k = self.servo_plate.unwrap_or(1);
            let area = self.world.domain.area_normal_to(2);
            let target = self.world.plates[k].servo.map_or(0.0, |s| s.pressure);
            self.window_sum += self.world.plates[k].normal_stress(area);
            self.window_n += 1;
            if self.window_n >= window_steps {
                let mean = self.window_sum / self.window_n as f64;
                self.window_sum = 0.0;
                self.window_n = 0;
                if (mean - target).abs() <= tolerance * target {
                    self.good_windows += 1;
                } else {
                    self.good_windows = 0;
                }
                if self.good_windows >= 2 {
                    self.compaction_steps = Some(self.stage_step);
                    self.compacted_while_shearing();
                } else if self.stage_step >= max_steps {
                    return Err(RunError::CompactionStalled {
                        steps: self.stage_step,
                        p_mean: mean,
                        target,
                        tolerance: 100.0 * tolerance,
                    });
                }
            }
        }
        if done {
            self.stage += 1;
            self.enter_stage();
        }
        Ok(!self.finished)
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot::from_world(&self.world)
    }

    pub fn series_csv(&self) -> Csv {
        crate::observe::series_csv(&self.series)
    }
}

/// Runs to the end (or `max_steps` more steps), writing what `plan` asks for.
pub fn drive(
    state: &mut RunState,
    plan: &OutputPlan,
    max_steps: Option<u64>,
) -> Result<(), RunError> {
    drive_observed(state, plan, max_steps, None)
}

/// [`drive`], calling `observer` after every step (after the series row and dump of that step).
pub fn drive_observed(
    state: &mut RunState,
    plan: &OutputPlan,
    max_steps: Option<u64>,
    mut observer: Option<&mut dyn FnMut(&RunState)>,
) -> Result<(), RunError> {
    std::fs::create_dir_all(&plan.dir).map_err(io_err(&plan.dir))?;
    let bar = if plan.progress {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>11} [{bar:36}] {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let mut last_stage = usize::MAX;
    let mut done = 0u64;
    let keep_every = good_every(state.world.limits.check_interval);
    let mut last_good: Option<Box<RunState>> = None;
    if state.series.is_empty() && plan.series_every > 0 {
        let r = state.row();
        state.series.push(r);
    }
    // The generated state itself, when snapshots cover compaction.
    if state.world.step == 0 && plan.snapshot_every > 0 && !plan.snapshot_shear_only {
        let path = plan.dir.join("snap.0000000000.bin");
        checkpoint::save(&path, &state.snapshot()).map_err(io_err(&path))?;
    }
    loop {
        if let Some(b) = &bar
            && last_stage != state.stage
        {
            last_stage = state.stage;
            // The free stage reads "run" on the bar.
            let name = match state.stage_kind() {
                StageKind::Free => "run",
                kind => kind.name(),
            };
            b.set_prefix(name);
            b.set_length(state.stage_total);
            b.set_position(state.stage_step);
            b.reset_eta();
        }
        if max_steps.is_some_and(|m| done >= m) {
            break;
        }
        if INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
            if let Some(b) = &bar {
                b.abandon_with_message("interrupted: writing a checkpoint");
            }
            write_checkpoint(state, plan)?;
            return Err(RunError::Interrupted {
                step: state.world.step,
            });
        }
        let going = match state.advance() {
            Ok(g) => g,
            Err(RunError::BlowUp(err)) => {
                if let Some(b) = &bar {
                    b.abandon_with_message("fault: writing the last good state");
                }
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
        done += 1;
        let step = state.world.step;
        if plan.series_every > 0
            && step.is_multiple_of(plan.series_every)
            && state.series.last().is_none_or(|r| r.step != step)
        {
            let r = state.row();
            if let Some(b) = &bar {
                b.set_message(format!(
                    "P_w {:.3e} Pa  μ_eff {:.3}  γ {:.3}",
                    r.p_wall, r.mu_eff, r.strain
                ));
            }
            state.series.push(r);
        }
        if plan.dump_every > 0 && step.is_multiple_of(plan.dump_every) {
            let path = plan.dir.join(format!("dump.{step:010}.txt"));
            atomic_write(&path, crate::io::dump_text(&state.snapshot()).as_bytes())
                .map_err(io_err(&path))?;
        }
        if plan.snapshot_every > 0
            && step.is_multiple_of(plan.snapshot_every)
            && (!plan.snapshot_shear_only || state.stage_kind() == StageKind::Shear)
        {
            let path = plan.dir.join(format!("snap.{step:010}.bin"));
            checkpoint::save(&path, &state.snapshot()).map_err(io_err(&path))?;
        }
        if plan.checkpoint_every > 0 && step.is_multiple_of(plan.checkpoint_every) {
            write_checkpoint(state, plan)?;
        }
        if step.is_multiple_of(keep_every) {
            last_good = Some(Box::new(state.clone()));
        }
        if let Some(f) = observer.as_deref_mut() {
            f(state);
        }
        if let Some(b) = &bar {
            b.set_position(state.stage_step);
        }
        if !going {
            break;
        }
    }
    if let Some(b) = &bar {
        b.finish();
    }
    write_checkpoint(state, plan)?;
    Ok(())
}

pub fn checkpoint_path(dir: &Path) -> PathBuf {
    dir.join("checkpoint.bin")
}

/// Checkpoint and the time series together, so the CSV always matches the checkpoint.
pub fn write_checkpoint(state: &RunState, plan: &OutputPlan) -> Result<(), RunError> {
    let cp = checkpoint_path(&plan.dir);
    checkpoint::save(&cp, state).map_err(io_err(&cp))?;
    let ts = plan.dir.join("timeseries.csv");
    state.series_csv().write(&ts).map_err(io_err(&ts))?;
    Ok(())
}

/// Loads a checkpoint and restores scratch buffers.
pub fn resume(path: &Path) -> Result<RunState, checkpoint::CheckpointError> {
    let mut s: RunState = checkpoint::load(path)?;
    s.world.after_load();
    Ok(s)
}

/// Builds a scene into a fresh run state.
pub fn start(
    scene: &Scene,
    file: &str,
    text: &str,
) -> Result<(RunState, PathBuf), crate::scene::SceneError> {
    let built = scene.build(file)?;
    let dir = built.out_dir.clone();
    Ok((RunState::new(built, file, text), dir))
}
