//! `fivefold run`: a scene headless, with its checkpoint, time series, summary and optional
//! Rerun recording and PNG frames.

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
            Scene::parse(DEFAULT_SCENE, "default.toml (embedded)")?,
            "default.toml (embedded)".into(),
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
    let mut state: RunState = if a.resume {
        let cp = run::checkpoint_path(&dir);
        let s = run::resume(&cp)?;
        if s.scene_text != text {
            bail!(
                "{}: the checkpoint was written by a different scene text than {file}; refusing to mix them",
                cp.display()
            );
        }
        eprintln!("resuming {} at step {}", cp.display(), s.world.step);
        s
    } else {
        let (s, _) = run::start(&scene, &file, &text)?;
        s
    };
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
    let plan = OutputPlan::from_scene(&scene, dir.clone(), !a.quiet);
    run::install_interrupt_handler();
    let t0 = std::time::Instant::now();
    #[cfg(feature = "render")]
    let frames_every = a.frames_every.filter(|&n| n > 0);
    #[cfg(not(feature = "render"))]
    let frames_every: Option<u64> = None;
    let result = match frames_every {
        #[cfg(feature = "render")]
        Some(every) => drive_with_frames(&mut state, &plan, a.steps, every, &dir.join("frames")),
        _ => {
            #[cfg(feature = "rerun")]
            let r = drive_recorded(&mut state, &plan, &a, scene.output.timeseries_every)?;
            #[cfg(not(feature = "rerun"))]
            let r = run::drive(&mut state, &plan, a.steps);
            r
        }
    };
    let wall = t0.elapsed().as_secs_f64();
    if let Err(e) = &result {
        if matches!(e, run::RunError::Interrupted { .. }) {
            bail!("{e} (output in {})", dir.display());
        }
        // The checkpoint and timeseries.csv hold the last good state; the state at the failure
        // goes beside them for diagnosis.
        let crash = dir.join("crash.dump.txt");
        let _ = crate::io::atomic_write(&crash, crate::io::dump_text(&state.snapshot()).as_bytes());
        bail!("{e}\n(the state at the failure is in {})", crash.display());
    }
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
    if let Some(ss) = run::steady_state(&state.series, 0.1) {
        summary += &format!(
            "steady state from strain {:.2}: P_w = {:.4e} ± {:.2e} Pa, mu_eff = {:.4} ± {:.4} ({} samples)\n",
            ss.strain, ss.p_mean, ss.p_std, ss.mu_mean, ss.mu_std, ss.samples
        );
    }
    crate::io::atomic_write(&dir.join("summary.txt"), summary.as_bytes())?;
    eprint!("{summary}");
    Ok(())
}

/// [`run::drive`], recording to the Rerun file of `--rerun` when given. Recording errors stop
/// the recording (with a warning), not the run; the file is closed and renamed even when the
/// run fails, so it shows the state up to the failure.
#[cfg(feature = "rerun")]
fn drive_recorded(
    state: &mut RunState,
    plan: &OutputPlan,
    a: &RunArgs,
    series_every: u64,
) -> Result<Result<(), run::RunError>> {
    use crate::record::{Coloring, RecordOptions, Recorder};
    let Some(path) = &a.rerun else {
        return Ok(run::drive(state, plan, a.steps));
    };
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
    let mut rec = Recorder::create(path)?;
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
        Ok(())
    };
    let mut failed = log(&mut rec, state, true).err();
    let mut observer = |st: &RunState| {
        if failed.is_none() {
            failed = log(&mut rec, st, false).err();
        }
    };
    let result = run::drive_observed(state, plan, a.steps, Some(&mut observer));
    if failed.is_none() {
        failed = log(&mut rec, state, true).err();
    }
    let (frames, nrows) = (rec.frames(), rec.rows());
    let out = rec.finish()?;
    if let Some(e) = failed {
        eprintln!("warning: Rerun recording stopped early: {e:#}");
    }
    eprintln!(
        "Rerun recording {} ({frames} frames, {nrows} series rows)",
        out.display()
    );
    Ok(result)
}

/// `run::drive` in chunks of `every` steps with an LFFS picture after each.
#[cfg(feature = "render")]
fn drive_with_frames(
    state: &mut RunState,
    plan: &OutputPlan,
    max_steps: Option<u64>,
    every: u64,
    frames: &std::path::Path,
) -> Result<(), run::RunError> {
    use crate::render::view::ViewOptions;
    let io = |e: std::io::Error| run::RunError::Io {
        path: frames.display().to_string(),
        source: e,
    };
    std::fs::create_dir_all(frames).map_err(io)?;
    let mut renderer = match crate::render::Renderer::new_headless() {
        Ok(r) => Some(r),
        Err(e) => {
            eprintln!("no PNG frames: {e}");
            None
        }
    };
    let opts = ViewOptions {
        show_strong: true,
        ..ViewOptions::default()
    };
    let mut done = 0u64;
    loop {
        if let Some(r) = renderer.as_mut() {
            let s = state.snapshot();
            let path = frames.join(format!("frame_{:010}.png", s.step));
            if let Err(e) = super::render::write_frame(r, &s, &opts, (1280, 720), &path) {
                eprintln!("frame at step {}: {e:#}", s.step);
            }
        }
        if state.finished || max_steps.is_some_and(|m| done >= m) {
            break;
        }
        let chunk = max_steps.map_or(every, |m| every.min(m - done));
        run::drive(state, plan, Some(chunk))?;
        done += chunk;
    }
    Ok(())
}
