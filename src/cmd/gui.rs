//! `fivefold gui`: the interactive explorer's flags, turned into the app's
//! [`ExplorerOptions`] and its start; the headless benchmark's figures printed; the default
//! scene's compacted start made again (`--write-compacted`).

use crate::app::sim::SimStart;
use crate::app::start::{DEFAULT_FILE, compacted_default, write_compacted};
use crate::app::{self, ExplorerOptions};
use crate::render::view::ColorBy;
use crate::run;
use crate::scene::DEFAULT_SCENE;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone, Default)]
pub struct GuiArgs {
    /// Scene file (TOML); omitted: the embedded default scene.
    pub scene: Option<PathBuf>,
    /// Print window frames/s and simulation steps/s after this many seconds, then quit.
    #[arg(long)]
    pub bench_seconds: Option<f64>,
    /// With --bench-seconds: no window, only the simulation thread (the headless reference).
    #[arg(long)]
    pub headless: bool,
    /// Start paused.
    #[arg(long)]
    pub paused: bool,
    /// Simulation steps between published snapshots (default 20).
    #[arg(long)]
    pub steps_per_frame: Option<u32>,
    /// Field the view colours by at start (lffs, spin, ke, elastic, vy, phi, species).
    #[arg(long, value_parser = crate::render::view::parse_color_by)]
    pub color_by: Option<ColorBy>,
    /// At most this many new pictures a second of the view while running (default 30).
    #[arg(long)]
    pub pictures_per_s: Option<f32>,
    /// While running, the window (its pictures above all) takes at most this share of the
    /// machine's CPU, in percent, and spaces its pictures to stay under it (default 8).
    #[arg(long, value_parser = parse_percent, allow_negative_numbers = true)]
    pub window_cpu: Option<f32>,
    /// Start with the controls and plots hidden (the H key or the view's button shows them).
    #[arg(long)]
    pub hide_panels: bool,
    /// Open on the checkpoint of a run folder (its `checkpoint.bin`, with the scene it holds)
    /// instead of a scene's loose start.
    #[arg(long, value_name = "DIR", conflicts_with = "scene")]
    pub resume: Option<PathBuf>,
    /// Open on the scene's loose start (compaction first), not on the default scene's
    /// compacted state.
    #[arg(long)]
    pub loose: bool,
    /// No window: run the scene (default: the default scene) until its compaction ends and
    /// save that state into DIR as a run folder (how `assets/default-compacted` is made).
    #[arg(long, value_name = "DIR")]
    pub write_compacted: Option<PathBuf>,
    /// Print the panel's status (scene, stage, step, strain) every this many seconds.
    #[arg(long, value_name = "SECONDS")]
    pub status_every: Option<f64>,
    /// Start with the "stream to Rerun" switch on: every picture the view takes goes to the
    /// Rerun viewer or proxy at URL (rerun+http://HOST:PORT/proxy; without URL the SDK's
    /// default, rerun+http://127.0.0.1:9876/proxy).
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "URL", num_args = 0..=1, value_parser = super::run::parse_rerun_url)]
    pub rerun_connect: Option<Option<String>>,
}

impl GuiArgs {
    /// What the app needs of the flags.
    pub fn options(&self) -> ExplorerOptions {
        ExplorerOptions {
            bench_seconds: self.bench_seconds,
            paused: self.paused,
            steps_per_frame: self.steps_per_frame,
            color_by: self.color_by,
            pictures_per_s: self.pictures_per_s,
            window_cpu: self.window_cpu,
            hide_panels: self.hide_panels,
            status_every: self.status_every,
            #[cfg(feature = "rerun")]
            rerun_connect: self.rerun_connect.clone().map(Option::unwrap_or_default),
        }
    }
}

/// A percentage from 0.1 to 100.
fn parse_percent(text: &str) -> Result<f32, String> {
    match text.trim().trim_end_matches('%').parse::<f32>() {
        Ok(p) if (0.1..=100.0).contains(&p) => Ok(p),
        Ok(p) => Err(format!("{p} is not a share from 0.1 to 100 %")),
        Err(e) => Err(format!("`{text}`: {e}")),
    }
}

/// The scene's text and the name it goes by.
fn scene_source(args: &GuiArgs) -> Result<(String, String)> {
    Ok(match &args.scene {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
            p.display().to_string(),
        ),
        None => (DEFAULT_SCENE.to_string(), DEFAULT_FILE.into()),
    })
}

/// What the window opens on: a checkpoint (`--resume`), the default scene's compacted state
/// (no scene given), or a scene's loose start.
fn window_start(args: &GuiArgs, text: String, file: String) -> Result<SimStart> {
    if let Some(dir) = &args.resume {
        let state = run::resume(&run::checkpoint_path(dir))
            .with_context(|| format!("--resume {}", dir.display()))?;
        return Ok(SimStart::State(Box::new(state)));
    }
    if args.scene.is_none() && !args.loose && args.bench_seconds.is_none() {
        match compacted_default() {
            Ok(state) => return Ok(SimStart::State(Box::new(state))),
            Err(e) => eprintln!("starting loose: {e:#}"),
        }
    }
    Ok(SimStart::Scene { text, file })
}

/// Opens the explorer (or runs the headless benchmark, or writes a compacted state).
pub fn run(args: GuiArgs) -> Result<()> {
    let (text, file) = scene_source(&args)?;
    if let Some(dir) = &args.write_compacted {
        let state = write_compacted(&text, &file, dir)?;
        println!(
            "{}: compacted after {} steps (t = {:.4} s)",
            run::checkpoint_path(dir).display(),
            state.world.step,
            state.world.time
        );
        return Ok(());
    }
    if args.headless {
        let secs = args.bench_seconds.unwrap_or(10.0);
        let r = app::bench::headless(text, file, secs, args.steps_per_frame)?;
        println!(
            "headless: {} steps in {:.2} s = {:.1} steps/s ({} grains, {} thread(s))",
            r.steps,
            r.seconds,
            r.steps as f64 / r.seconds,
            r.grains,
            r.threads
        );
        return Ok(());
    }
    if !app::display_available() {
        bail!("no display: DISPLAY and WAYLAND_DISPLAY are unset");
    }
    let start = window_start(&args, text, file)?;
    app::open_window(start, args.options(), Box::new(|line| println!("{line}")))
}
