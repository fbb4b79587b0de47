//! The run driver: stages (compaction, shear, free), time series, dumps, checkpoints, progress.

use crate::dem::World;
use crate::dem::material::sphere_volume;
use crate::dem::stability::BlowUp;
use crate::io::{Csv, atomic_write, checkpoint};
use crate::scene::{Built, Scene, Stage};
use crate::snapshot::Snapshot;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One row of the time series.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SeriesRow {
    pub step: u64,
    pub time: f64,
    /// 0 compaction, 1 shear, 2 free.
    pub stage: u8,
    pub strain: f64,
    /// Normal stress on the top plate, Pa.
    pub p_wall: f64,
    /// Plate gap (centre plane to centre plane), m.
    pub height: f64,
    /// Shear stress on the top plate, Pa.
    pub tau: f64,
    pub mu_eff: f64,
    pub kinetic: f64,
    pub coordination: f64,
    pub phi: f64,
    pub plate_vz: f64,
}

pub const SERIES_HEADER: [&str; 12] = [
    "step",
    "time",
    "stage",
    "strain",
    "p_wall",
    "height",
    "tau",
    "mu_eff",
    "kinetic_energy",
    "coordination",
    "phi",
    "plate_vz",
];

impl SeriesRow {
    fn values(&self) -> [f64; 12] {
        [
            self.step as f64,
            self.time,
            self.stage as f64,
            self.strain,
            self.p_wall,
            self.height,
            self.tau,
            self.mu_eff,
            self.kinetic,
            self.coordination,
            self.phi,
            self.plate_vz,
        ]
    }
}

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

/// Macroscopic observables of the current state.
pub fn observe(world: &World, servo_plate: Option<usize>) -> (f64, f64, f64, f64) {
    // (p_wall, tau, height, phi)
    let area = world.domain.area_normal_to(2);
    match servo_plate {
        Some(k) if world.plates.len() >= 2 => {
            let top = &world.plates[k];
            let bottom = &world.plates[1 - k];
            let height = top.origin.z - bottom.origin.z;
            let p = top.normal_stress(area);
            // Grains drag the top plate back (−y) while it moves +y: τ = −F_y / A.
            let tau = -top.force.y / area;
            let solid: f64 = world.radius[..world.n_free]
                .iter()
                .map(|&r| sphere_volume(r))
                .sum();
            (p, tau, height, solid / (area * height))
        }
        _ => {
            let l = world.domain.length();
            let solid: f64 = world.radius[..world.n_free]
                .iter()
                .map(|&r| sphere_volume(r))
                .sum();
            (0.0, 0.0, l.z, solid / (l.x * l.y * l.z))
        }
    }
}

/// Mean contacts per grain (plate spheres count as partners).
pub fn coordination(world: &World) -> f64 {
    let n = world.n_free;
    if n == 0 {
        return 0.0;
    }
    let mut ends = 0usize;
    for p in &world.nlist.pairs {
        let (i, j) = (p.i as usize, p.j as usize);
        let reach = world.radius[i] + world.radius[j];
        if world
            .domain
            .delta(world.pos[i], world.pos[j])
            .length_squared()
            < reach * reach
        {
            ends += usize::from(i < n) + usize::from(j < n);
        }
    }
    ends as f64 / n as f64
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

    pub fn current_stage_code(&self) -> u8 {
        match self.stages.get(self.stage) {
            Some(Stage::Compaction { .. }) => 0,
            Some(Stage::Shear { .. }) => 1,
            Some(Stage::ShearCompaction { compacted, .. }) => u8::from(*compacted),
            _ => 2,
        }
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
        if (self.current_stage_code() == 1 || sheared_last) && self.shear_height > 0.0 {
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
            stage: self.current_stage_code(),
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
        let mut csv = Csv::new(&SERIES_HEADER);
        for r in &self.series {
            csv.row(&r.values());
        }
        csv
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
            let name = match state.stages.get(state.stage) {
                Some(Stage::Compaction { .. }) => "compaction",
                Some(Stage::Shear { .. }) => "shear",
                Some(Stage::ShearCompaction { .. }) => "shear with compaction",
                _ => "run",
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
            && (!plan.snapshot_shear_only || state.current_stage_code() == 1)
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

/// Steady state of a sheared run: where P_w and μ_eff stop drifting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyState {
    pub strain: f64,
    pub p_mean: f64,
    pub p_std: f64,
    pub mu_mean: f64,
    pub mu_std: f64,
    pub samples: usize,
}

/// Detects the steady state: shear rows are cut into blocks of `block` strain; the reference is
/// the final half of the blocks, whose block-to-block scatter (from successive differences)
/// measures the steady fluctuation. The steady part starts at the first block from which every later block
/// mean of μ_eff and of P_w lies within 3 such deviations (at least 1 %) of the reference mean,
/// and the two halves of that part agree to within a third of it (no trend).
pub fn steady_state(rows: &[SeriesRow], block: f64) -> Option<SteadyState> {
    let shear: Vec<&SeriesRow> = rows.iter().filter(|r| r.stage == 1).collect();
    if shear.len() < 8 {
        return None;
    }
    let gmax = shear.last()?.strain;
    let nblocks = (gmax / block).floor() as usize;
    if nblocks < 4 {
        return None;
    }
    let mut acc = vec![(0.0, 0.0, 0usize); nblocks];
    for r in &shear {
        let b = ((r.strain / block) as usize).min(nblocks - 1);
        acc[b].0 += r.mu_eff;
        acc[b].1 += r.p_wall;
        acc[b].2 += 1;
    }
    let means: Vec<(f64, f64, f64)> = acc
        .iter()
        .enumerate()
        .filter(|(_, b)| b.2 > 0)
        .map(|(k, b)| (b.0 / b.2 as f64, b.1 / b.2 as f64, k as f64 * block))
        .collect();
    let half = &means[means.len() / 2..];
    let mean =
        |f: &dyn Fn(&(f64, f64, f64)) -> f64| half.iter().map(f).sum::<f64>() / half.len() as f64;
    let mu_ref = mean(&|m| m.0);
    let p_ref = mean(&|m| m.1);
    // Scatter from successive differences (σ² = ⟨Δ²⟩/2): blind to a slow trend, which would
    // otherwise widen its own tolerance.
    let sd = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        (half
            .windows(2)
            .map(|w| (f(&w[1]) - f(&w[0])).powi(2))
            .sum::<f64>()
            / (2.0 * (half.len() - 1) as f64))
            .sqrt()
    };
    let mu_tol = (3.0 * sd(&|m| m.0)).max(0.01 * mu_ref.abs());
    let p_tol = (3.0 * sd(&|m| m.1)).max(0.01 * p_ref.abs());
    // No trend either: the two halves of the steady part agree within the tolerance's third.
    let no_trend = |b: &[(f64, f64, f64)]| {
        let h = b.len() / 2;
        let avg = |x: &[(f64, f64, f64)], f: fn(&(f64, f64, f64)) -> f64| {
            x.iter().map(f).sum::<f64>() / x.len() as f64
        };
        (avg(&b[..h], |m| m.0) - avg(&b[h..], |m| m.0)).abs() <= mu_tol / 1.5
            && (avg(&b[..h], |m| m.1) - avg(&b[h..], |m| m.1)).abs() <= p_tol / 1.5
    };
    let start = (0..means.len().saturating_sub(3)).find(|&s| {
        means[s..]
            .iter()
            .all(|m| (m.0 - mu_ref).abs() <= mu_tol && (m.1 - p_ref).abs() <= p_tol)
            && no_trend(&means[s..])
    })?;
    let g0 = means[start].2;
    let steady: Vec<&&SeriesRow> = shear.iter().filter(|r| r.strain >= g0).collect();
    let n = steady.len() as f64;
    let p_mean = steady.iter().map(|r| r.p_wall).sum::<f64>() / n;
    let mu_mean = steady.iter().map(|r| r.mu_eff).sum::<f64>() / n;
    Some(SteadyState {
        strain: g0,
        p_mean,
        p_std: (steady
            .iter()
            .map(|r| (r.p_wall - p_mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        mu_mean,
        mu_std: (steady
            .iter()
            .map(|r| (r.mu_eff - mu_mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        samples: steady.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_state_starts_after_the_transient() {
        // μ relaxes from 0.6 to 0.35 by strain 1, then fluctuates; P steady.
        let rows: Vec<SeriesRow> = (0..400)
            .map(|k| {
                let g = k as f64 * 0.01;
                let wiggle = 0.01 * ((k * 7919 % 13) as f64 / 13.0 - 0.5);
                SeriesRow {
                    stage: 1,
                    strain: g,
                    mu_eff: 0.35 + 0.25 * (-(g / 0.25)).exp() + wiggle,
                    p_wall: 1e4 * (1.0 + wiggle),
                    ..Default::default()
                }
            })
            .collect();
        let ss = steady_state(&rows, 0.1).unwrap();
        assert!(ss.strain >= 0.7 && ss.strain <= 1.6, "{ss:?}");
        assert!((ss.mu_mean - 0.35).abs() < 0.01);
        // Still drifting at the end: no steady state.
        let drifting: Vec<SeriesRow> = rows
            .iter()
            .map(|r| SeriesRow {
                mu_eff: r.strain,
                ..*r
            })
            .collect();
        assert!(steady_state(&drifting, 0.1).is_none_or(|s| s.strain > 3.0));
    }
}
