//! Command-line interface: one function per subcommand.

use crate::run::{self, OutputPlan, RunState};
use crate::scene::{DEFAULT_SCENE, Scene};
use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "fivefold",
    version,
    about = "Plane shear of frictional spheres: DEM, radical tessellation, analysis, rendering"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scene headless (the embedded default when no file is given).
    Run(RunArgs),
    /// Error of the analytic benchmarks against theory for several time steps, with wall time.
    Convergence {
        /// Output folder for convergence.csv.
        #[arg(long, default_value = "out/convergence")]
        out: PathBuf,
    },
    /// Engine benchmark: particle-steps per second with 1 and 2 threads.
    Bench(BenchArgs),
    /// PNG frames of a simulated scene (or `default`) or of a LAMMPS dump.
    #[cfg(feature = "render")]
    Render(crate::render_cmd::RenderArgs),
    /// Open the interactive explorer (the default without a subcommand).
    #[cfg(feature = "gui")]
    Gui(crate::app::GuiArgs),
}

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
    /// Also write a PNG picture (LFFS) into `<out>/frames` every this many steps.
    #[cfg(feature = "render")]
    #[arg(long)]
    pub frames_every: Option<u64>,
}

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Which benchmark: `engine` (periodic box), `shear` (paper-size sheared cell).
    #[arg(default_value = "engine")]
    pub which: String,
    /// Steps to time per thread count.
    #[arg(long, default_value_t = 400)]
    pub steps: u64,
    /// Number of grains.
    #[arg(long, default_value_t = 18_000)]
    pub grains: usize,
    /// Checkpoint of a sheared run (the `shear` benchmark); default out/paper/checkpoint.bin.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
}

pub fn main_with(cli: Cli) -> Result<()> {
    match cli.command {
        None => no_subcommand(),
        #[cfg(feature = "render")]
        Some(Command::Render(a)) => crate::render_cmd::cmd_render(&a),
        #[cfg(feature = "gui")]
        Some(Command::Gui(a)) => crate::app::run_gui(a),
        Some(Command::Run(a)) => cmd_run(a),
        Some(Command::Convergence { out }) => crate::convergence::cmd_convergence(&out),
        Some(Command::Bench(a)) => {
            crate::bench::cmd_bench(&a.which, a.steps, a.grains, a.checkpoint.as_deref())
        }
    }
}

/// `fivefold` alone: the explorer on the default scene when there is a display; otherwise one
/// line saying so and the default scene headless, with a few PNG frames.
fn no_subcommand() -> Result<()> {
    #[cfg(feature = "gui")]
    {
        match crate::app::run_gui(crate::app::GuiArgs::default()) {
            Ok(()) => return Ok(()),
            Err(e) => eprintln!("no window ({e:#}); running the default scene headless instead"),
        }
    }
    let a = RunArgs {
        #[cfg(feature = "render")]
        frames_every: Some(5000),
        ..RunArgs::default()
    };
    cmd_run(a)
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

pub fn cmd_run(a: RunArgs) -> Result<()> {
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
    let plan = OutputPlan {
        dir: dir.clone(),
        series_every: scene.output.timeseries_every,
        dump_every: scene.output.dump_every,
        checkpoint_every: scene.output.checkpoint_every,
        progress: !a.quiet,
    };
    let t0 = std::time::Instant::now();
    #[cfg(feature = "render")]
    let result = match a.frames_every.filter(|&n| n > 0) {
        Some(every) => drive_with_frames(&mut state, &plan, a.steps, every, &dir.join("frames")),
        None => run::drive(&mut state, &plan, a.steps),
    };
    #[cfg(not(feature = "render"))]
    let result = run::drive(&mut state, &plan, a.steps);
    let wall = t0.elapsed().as_secs_f64();
    if let Err(e) = &result {
        // Keep what was computed: the series so far and the last state.
        let _ = state.series_csv().write(&dir.join("timeseries.csv"));
        bail!(
            "{e}\n(last checkpoint and the time series so far are in {})",
            dir.display()
        );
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
            if let Err(e) = crate::render_cmd::render_snapshot(r, &s, &opts, (1280, 720), &path) {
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
