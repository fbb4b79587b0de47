//! `fivefold run`: a scene headless, with its checkpoint, time series, summary and optional
//! Rerun recording and PNG frames.

use super::progress::{self, Progress};
use crate::run::{self, OutputPlan, RunState};
use crate::scene::{DEFAULT_SCENE, Scene};
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

#[derive(clap::Args, Debug, Default)]
pub struct RunArgs {
    /// Scene file (TOML); omitted: the embedded default scene.
    pub scene: Option<PathBuf>,
    /// Continue from the checkpoint in the output folder.
    #[arg(long)]
    pub resume: bool,
    /// Output folder (overrides the scene's).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Stop after this many steps (a checkpoint is written).
    #[arg(long)]
    pub steps: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Write VTK frames for ParaView into `<out>/vtk` every N steps (default: the scene's
    /// `[output] vtk_every`, else the time-series interval × 10): grains, plates and contacts
    /// as `.vtp` files with a `.pvd` collection each.
    #[arg(long, value_name = "N", num_args = 0..=1)]
    pub vtk: Option<Option<u64>>,
    /// Record the run to a Rerun file (written as FILE.tmp, renamed at the end).
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
    /// Log a snapshot to the Rerun file every N steps (default: the scene's time-series
    /// interval × 10); every time-series row is logged.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "N")]
    pub rerun_every: Option<u64>,
    /// Colour the recorded grains by `spin` (|ω|) or `vy`.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "FIELD", default_value = "spin")]
    pub rerun_color: Option<String>,
    /// Tessellate every recorded frame: log the per-grain LFFS and colour by it (slow).
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub rerun_lffs: bool,
    /// Do not record the strong and weak force networks.
    #[cfg(feature = "rerun")]
    #[arg(long)]
    pub rerun_no_networks: bool,
    /// Stream the run live to a Rerun viewer or proxy over gRPC
    /// (rerun+http://HOST:PORT/proxy; without URL the SDK's default, rerun+http://127.0.0.1:9876/proxy).
    /// Combines with --rerun FILE.rrd.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "URL", num_args = 0..=1, value_parser = parse_rerun_url,
          conflicts_with = "rerun_spawn")]
    pub rerun_connect: Option<Option<String>>,
    /// Start a local Rerun viewer listening on PORT (default 9876), or use the one already
    /// there, and stream the run to it live. Combines with --rerun FILE.rrd.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "PORT", num_args = 0..=1)]
    pub rerun_spawn: Option<Option<u16>>,
    /// Memory limit of the live stream's queue in MiB: beyond 3/4 of it whole frames are left
    /// out of the live stream (never out of the file) until the viewer catches up.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "MIB", default_value_t = 256)]
    pub rerun_buffer_mb: u64,
    /// Also write a PNG picture (LFFS) into `<out>/frames` every this many steps.
    #[cfg(feature = "render")]
    #[arg(long)]
    pub frames_every: Option<u64>,
}

fn load_scene(path: Option<&PathBuf>) -> Result<(Scene, String, String)> {
    match path {
        Some(p) => {
            let file = p.display().to_string();
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("{file}: cannot read scene file"))?;
            let scene = Scene::parse(&text, &file)?;
            Ok((scene, file, text))
        }
        None => Ok((
            Scene::parse(DEFAULT_SCENE, crate::scene::DEFAULT_SCENE_FILE)?,
            crate::scene::DEFAULT_SCENE_FILE.into(),
            DEFAULT_SCENE.into(),
        )),
    }
}

/// Runs the scene of `a` to its end (or `--steps`) and writes `summary.txt`.
pub fn run(a: RunArgs) -> Result<()> {
    let (scene, file, text) = load_scene(a.scene.as_ref())?;
    let dir = a
        .out
        .clone()
        .or_else(|| scene.output.dir.clone())
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    let mut state = open_state(&a, &scene, &file, &text, &dir)?;
    let w = &state.world;
    eprintln!(
        "{}: {} grains + {} plate spheres, dt = {:.3e} s ({:.2} × T_R), {} thread(s), output in {}",
        scene.name,
        w.n_free,
        w.len() - w.n_free,
        w.dt,
        w.dt / w.rayleigh_time,
        rayon::current_num_threads(),
        dir.display()
    );
    let mut plan = OutputPlan::from_scene(&scene, dir.clone());
    if let Some(n) = a.vtk {
        plan.vtk_every = vtk_interval(n, &scene)?;
    }
    progress::install_interrupt_handler();
    let t0 = std::time::Instant::now();
    #[cfg(feature = "render")]
    let mut frames = match a.frames_every.filter(|&n| n > 0) {
        Some(every) => Some(Frames::open(every, &dir.join("frames"), &state)?),
        None => None,
    };
    #[cfg(not(feature = "render"))]
    let mut frames = ();
    #[cfg(feature = "rerun")]
    let result = drive_recorded(
        &mut state,
        &plan,
        &a,
        scene.output.timeseries_every,
        &mut frames,
    )?;
    #[cfg(not(feature = "rerun"))]
    let result = run::drive_observed(
        &mut state,
        &plan,
        a.steps,
        &mut (Progress::new(!a.quiet), &mut frames),
    );
    let wall = t0.elapsed().as_secs_f64();
    if let Err(e) = &result {
        if matches!(e, run::RunError::Interrupted { .. }) {
            bail!("{e} (output in {})", dir.display());
        }
        // The checkpoint and timeseries.csv hold the last good state; the state at the failure
        // goes beside them for diagnosis.
        let crash = dir.join("crash.dump.txt");
        match crate::io::atomic_write(&crash, crate::io::dump_text(&state.snapshot()).as_bytes()) {
            Ok(()) => bail!("{e}\n(the state at the failure is in {})", crash.display()),
            // the failure may be the output folder itself: no line about a file not written
            Err(_) => bail!("{e}"),
        }
    }
    if plan.vtk_every > 0 {
        eprintln!(
            "VTK frames every {} steps in {} (open grains.pvd, plates.pvd and contacts.pvd together in ParaView)",
            plan.vtk_every,
            dir.join("vtk").display()
        );
    }
    let summary = summary(&scene, &state, wall);
    crate::io::atomic_write(&dir.join("summary.txt"), summary.as_bytes())?;
    eprint!("{summary}");
    Ok(())
}

/// The interval of `--vtk [N]`: N, else the scene's `vtk_every`, else 10 time-series rows.
fn vtk_interval(n: Option<u64>, scene: &Scene) -> Result<u64> {
    match n {
        Some(0) => bail!("--vtk 0: the interval must be at least 1 step"),
        Some(n) => Ok(n),
        None if scene.output.vtk_every > 0 => Ok(scene.output.vtk_every),
        None if scene.output.timeseries_every > 0 => Ok(scene.output.timeseries_every * 10),
        None => Ok(2000),
    }
}

/// The run state of `--resume` (the output folder's checkpoint, refused when another scene
/// text wrote it) or a fresh one.
fn open_state(
    a: &RunArgs,
    scene: &Scene,
    file: &str,
    text: &str,
    dir: &std::path::Path,
) -> Result<RunState> {
    if a.resume {
        let r = run::resume_dir(dir)?;
        if r.state.scene_text != text {
            bail!(
                "{}: the checkpoint was written by a different scene text than {file}; refusing to mix them",
                r.file.display()
            );
        }
        if let Some(why) = &r.refused {
            eprintln!("{why}");
            let kept = r.settle(dir)?;
            eprintln!(
                "falling back to the previous checkpoint{}",
                kept.map(|k| format!(" (the refused one is kept as {})", k.display()))
                    .unwrap_or_default()
            );
        }
        eprintln!(
            "resuming {} at step {}",
            r.file.display(),
            r.state.world.step
        );
        Ok(r.state)
    } else {
        let (s, _) = run::start(scene, file, text)?;
        Ok(s)
    }
}

/// The text of `summary.txt`: steps, times, speed, compaction and the steady state.
fn summary(scene: &Scene, state: &RunState, wall: f64) -> String {
    let mut summary = format!(
        "scene {}\nsteps {}\nsimulated time {:.6} s\nwall time {:.2} s\nparticle-steps/s {:.3e}\n",
        scene.name,
        state.world.step,
        state.world.time,
        wall,
        state.world.len() as f64 * (state.world.step as f64) / wall.max(1e-9)
    );
    if let Some(c) = state.compaction_steps {
        summary += &format!("compaction steps {c}\n");
    }
    if let Some(steady) = run::steady_state(&state.series, 0.1) {
        summary += &format!(
            "steady state from strain {:.2}: P_w = {:.4e} ± {:.2e} Pa, mu_eff = {:.4} ± {:.4} ({} samples)\n",
            steady.strain,
            steady.p_mean,
            steady.p_std,
            steady.mu_mean,
            steady.mu_std,
            steady.samples
        );
    }
    summary
}

/// A Rerun proxy URL, checked before the run starts (or the window opens).
#[cfg(feature = "rerun")]
pub(super) fn parse_rerun_url(text: &str) -> Result<String, String> {
    crate::record::live::resolve_url(Some(text))
}

/// The live target of `--rerun-connect` / `--rerun-spawn`, if any.
#[cfg(feature = "rerun")]
pub fn live_options(
    connect: Option<&Option<String>>,
    spawn: Option<&Option<u16>>,
    buffer_mb: u64,
) -> Option<crate::record::live::LiveOptions> {
    use crate::record::live::{LiveOptions, LiveTarget};
    let target = match (connect, spawn) {
        (Some(url), _) => LiveTarget::Connect(url.clone()),
        (None, Some(port)) => LiveTarget::Spawn {
            port: port.unwrap_or(rerun::DEFAULT_SERVER_PORT),
        },
        (None, None) => return None,
    };
    Some(LiveOptions {
        buffer_bytes: buffer_mb.max(1).saturating_mul(1024 * 1024),
        ..LiveOptions::new(target)
    })
}

/// [`run::drive`], recording to the Rerun file of `--rerun` and/or streaming to the viewer of
/// `--rerun-connect` / `--rerun-spawn` when given. Recording errors stop the recording (with a
/// warning), not the run; a viewer that cannot be reached or goes away is one line, never a
/// stop. The file is closed and renamed even when the run fails, so it shows the state up to
/// the failure.
#[cfg(feature = "rerun")]
fn drive_recorded(
    state: &mut RunState,
    plan: &OutputPlan,
    a: &RunArgs,
    series_every: u64,
    frames: &mut impl run::RunObserver,
) -> Result<Result<(), run::RunError>> {
    use crate::record::{Coloring, RecordOptions, Recorder, live};
    let live_opts = live_options(
        a.rerun_connect.as_ref(),
        a.rerun_spawn.as_ref(),
        a.rerun_buffer_mb,
    );
    if a.rerun.is_none() && live_opts.is_none() {
        return Ok(run::drive_observed(
            state,
            plan,
            a.steps,
            &mut (Progress::new(!a.quiet), frames),
        ));
    }
    let name = a.rerun_color.as_deref().unwrap_or("spin");
    let coloring = Coloring::from_name(name)
        .with_context(|| format!("--rerun-color {name}: expected `spin` or `vy`"))?;
    let opts = RecordOptions {
        coloring,
        lffs: a.rerun_lffs,
        networks: !a.rerun_no_networks,
    };
    let every = a
        .rerun_every
        .unwrap_or(if series_every > 0 {
            series_every * 10
        } else {
            2000
        })
        .max(1);
    let mut rec = match (&a.rerun, &live_opts) {
        (Some(path), _) => {
            let mut rec = Recorder::create(path)?;
            if let Some(o) = &live_opts {
                eprintln!("{}", rec.add_live(o));
            }
            rec
        }
        (None, Some(o)) => match live::Live::open(o, None) {
            Ok((l, ev)) => {
                eprintln!("{ev}");
                Recorder::live_only(l)
            }
            Err(ev) => {
                eprintln!("{ev}");
                return Ok(run::drive_observed(
                    state,
                    plan,
                    a.steps,
                    &mut (Progress::new(!a.quiet), frames),
                ));
            }
        },
        (None, None) => unreachable!("returned above when neither a file nor a viewer is asked"),
    };
    let mut rows = 0usize;
    let mut last_frame = None;
    let mut log = |rec: &mut Recorder, st: &RunState, force: bool| -> Result<()> {
        for r in &st.series[rows.min(st.series.len())..] {
            rec.log_series(r)?;
        }
        rows = st.series.len();
        let step = st.world.step;
        if (force || step.is_multiple_of(every)) && last_frame != Some(step) {
            rec.log_snapshot(&st.snapshot(), &opts)?;
            last_frame = Some(step);
        }
        for ev in rec.take_events() {
            eprintln!("{ev}");
        }
        Ok(())
    };
    let mut failed = log(&mut rec, state, true).err();
    // It reads the series rows as they come (the driver stops at each) and the state at
    // every `every`-th step.
    let record = run::OnStep(
        |st: &RunState| {
            if failed.is_none() {
                failed = log(&mut rec, st, false).err();
            }
        },
        every,
    );
    let result = run::drive_observed(
        state,
        plan,
        a.steps,
        &mut ((record, Progress::new(!a.quiet)), frames),
    );
    if failed.is_none() {
        failed = log(&mut rec, state, true).err();
    }
    let (frames, nrows) = (rec.frames(), rec.rows());
    let url = rec.live().map(|l| l.url().to_string());
    let done = rec.finish()?;
    for ev in &done.events {
        eprintln!("{ev}");
    }
    if let Some(e) = failed {
        eprintln!("warning: Rerun recording stopped early: {e:#}");
    }
    if let Some(out) = &done.file {
        eprintln!(
            "Rerun recording {} ({frames} frames, {nrows} series rows)",
            out.display()
        );
    }
    if let (Some(url), Some(s)) = (url, done.live) {
        eprintln!(
            "Rerun live stream to {url}: {} messages sent, {} frames left out, {} messages dropped",
            s.sent, s.frames_dropped, s.dropped
        );
    }
    Ok(result)
}

/// The view of `--frames-every`'s pictures: LFFS with the strong network, the spheres shrunk so
/// that it shows.
#[cfg(feature = "render")]
pub fn frame_view_options() -> crate::render::view::ViewOptions {
    use crate::render::view::{ViewOptions, default_sphere_scale};
    ViewOptions {
        show_strong: true,
        sphere_scale: default_sphere_scale(true, false),
        ..ViewOptions::default()
    }
}

/// The PNG pictures of `--frames-every`: one at the start, every `every` steps and at the end
/// (LFFS with the strong network). Without a renderer it says so once and draws nothing.
#[cfg(feature = "render")]
struct Frames {
    renderer: Option<crate::render::Renderer>,
    every: u64,
    dir: PathBuf,
    opts: crate::render::view::ViewOptions,
    last: Option<u64>,
}

#[cfg(feature = "render")]
impl Frames {
    fn open(every: u64, dir: &std::path::Path, state: &RunState) -> Result<Frames> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let renderer = match crate::render::Renderer::new_headless() {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!("no PNG frames: {e}");
                None
            }
        };
        let mut f = Frames {
            renderer,
            every,
            dir: dir.to_path_buf(),
            opts: frame_view_options(),
            last: None,
        };
        f.draw(state);
        Ok(f)
    }

    fn draw(&mut self, state: &RunState) {
        let step = state.world.step;
        if self.last == Some(step) {
            return;
        }
        self.last = Some(step);
        if let Some(r) = self.renderer.as_mut() {
            let path = self.dir.join(format!("frame_{step:010}.png"));
            let s = state.snapshot();
            if let Err(e) = super::render::write_frame(r, &s, &self.opts, (1280, 720), &path) {
                eprintln!("frame at step {step}: {e:#}");
            }
        }
    }
}

#[cfg(feature = "render")]
impl run::RunObserver for Frames {
    fn stepped(&mut self, state: &RunState) {
        if state.world.step.is_multiple_of(self.every) {
            self.draw(state);
        }
    }
    fn next_look(&self, state: &RunState) -> u64 {
        run::next_multiple_after(state.world.step, self.every)
    }
    fn finished(&mut self, state: &RunState) {
        self.draw(state);
    }
}
