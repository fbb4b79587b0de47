//! `fivefold render`: PNG frames of a simulated scene or of a LAMMPS dump, and optionally a
//! video of them (`--video`, through ffmpeg).

use crate::render::view::{
    ColorBy, ViewOptions, build_view, default_sphere_scale, parse_color_by, parse_slab,
};
use crate::render::{ColorMap, Renderer};
use crate::run::RunState;
use crate::scene::{DEFAULT_SCENE, Scene};
use crate::snapshot::Snapshot;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    /// Scene file (TOML), `default` for the embedded default scene, or a LAMMPS text dump
    /// (recognised by its content: it starts with `ITEM:`).
    pub input: String,
    /// Output folder for the PNG frames.
    #[arg(long)]
    pub out: PathBuf,
    /// Scene: steps between frames.
    #[arg(long, default_value_t = 1000)]
    pub every: u64,
    /// Scene: steps to simulate.
    #[arg(long, default_value_t = 10_000)]
    pub steps: u64,
    /// Field the grains are coloured by.
    #[arg(long, default_value = "lffs", value_parser = parse_color_by)]
    pub color_by: ColorBy,
    /// Colour map: viridis, magma, inferno, plasma, cividis, turbo, coolwarm.
    #[arg(long, default_value = "viridis", value_parser = parse_colormap)]
    pub colormap: ColorMap,
    /// Colour range `lo:hi` (default: 2nd–98th percentile of each frame).
    #[arg(long, value_parser = parse_range)]
    pub range: Option<(f32, f32)>,
    /// Draw the strong force network (normal force above the mean).
    #[arg(long)]
    pub strong: bool,
    /// Draw the weak force network.
    #[arg(long)]
    pub weak: bool,
    /// Show only grains in a slab `axis:center:thickness` (m), e.g. `x:0.05:0.02`.
    #[arg(long, value_parser = parse_slab)]
    pub slab: Option<crate::render::Slab>,
    /// Image size `WxH`.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Drawn sphere radius / true radius, in (0, 1] (default: 0.5 when a network is drawn, so
    /// that it shows between the grains, else 1).
    #[arg(long)]
    pub sphere_scale: Option<f32>,
    /// Hide the plates' glued spheres.
    #[arg(long)]
    pub no_walls: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also encode the frames into a video (e.g. `run.mp4`) with `ffmpeg`, which must be on
    /// the PATH.
    #[arg(long, value_name = "FILE.mp4")]
    pub video: Option<PathBuf>,
    /// Frames per second of the video.
    #[arg(long, default_value_t = 10.0)]
    pub fps: f64,
    /// Dumps: atom types that are wall or plate spheres, e.g. `3` or `2,3` (all others are
    /// grains). Without it the roles are detected and the rule printed.
    #[arg(long, value_parser = super::parse_walls)]
    pub walls: Option<super::Walls>,
}

fn check_scale(a: &RenderArgs) -> Result<()> {
    if let Some(s) = a.sphere_scale
        && !(s > 0.0 && s <= 1.0)
    {
        bail!("--sphere-scale must be in (0, 1], got {s}");
    }
    Ok(())
}

fn parse_colormap(s: &str) -> Result<ColorMap, String> {
    ColorMap::from_name(s).ok_or_else(|| {
        let keys: Vec<&str> = ColorMap::ALL.iter().map(|c| c.name()).collect();
        format!("unknown colour map `{s}`; one of: {}", keys.join(", "))
    })
}

fn parse_range(s: &str) -> Result<(f32, f32), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("range `{s}`: expected lo:hi"))?;
    let p = |x: &str| {
        crate::render::view::finite_f32(x).map_err(|why| format!("range `{s}`: `{x}` {why}"))
    };
    let (lo, hi) = (p(a)?, p(b)?);
    if hi <= lo {
        return Err(format!("range `{s}`: hi must be above lo"));
    }
    Ok((lo, hi))
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .to_ascii_lowercase()
        .split_once('x')
        .map(|(a, b)| (a.trim().parse::<u32>(), b.trim().parse::<u32>()))
        .ok_or_else(|| format!("size `{s}`: expected WxH, e.g. 1280x720"))?;
    match (w, h) {
        (Ok(w), Ok(h)) if (16..=8192).contains(&w) && (16..=8192).contains(&h) => Ok((w, h)),
        _ => Err(format!(
            "size `{s}`: expected WxH with 16 ≤ W, H ≤ 8192, e.g. 1280x720"
        )),
    }
}

impl RenderArgs {
    pub fn view_options(&self) -> ViewOptions {
        ViewOptions {
            color_by: self.color_by,
            colormap: self.colormap,
            range: self.range,
            show_strong: self.strong,
            show_weak: self.weak,
            slab: self.slab,
            show_walls: !self.no_walls,
            sphere_scale: self
                .sphere_scale
                .unwrap_or(default_sphere_scale(self.strong, self.weak)),
            ..ViewOptions::default()
        }
    }
}

/// Renders one snapshot to `path` (printing the view's warning, if any); returns the render
/// wall time in seconds (GPU + readback; PNG encoding excluded).
pub(crate) fn write_frame(
    renderer: &mut Renderer,
    s: &Snapshot,
    opts: &ViewOptions,
    size: (u32, u32),
    path: &Path,
) -> Result<f64> {
    let view = build_view(s, opts);
    if let Some(w) = &view.warning {
        eprintln!("warning: step {}: {w}", s.step);
    }
    Ok(renderer.save_view_png(&view, opts, size, path)?)
}

fn bar(len: u64, quiet: bool, what: &str) -> Option<indicatif::ProgressBar> {
    if quiet {
        return None;
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what:>8} [{{bar:36}}] {{pos}}/{{len}}  {{per_sec}}  ETA {{eta}}  {{msg}}"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    Some(b)
}

/// `fivefold render`: frames of a dump or of a simulated scene, and their render times.
pub fn run(a: &RenderArgs) -> Result<()> {
    check_scale(a)?;
    // Before any simulating: a missing ffmpeg is said at once, not after the frames.
    let ffmpeg = match &a.video {
        Some(v) => {
            crate::render::video::check_fps(a.fps)?;
            Some(
                crate::render::video::locate("ffmpeg")
                    .with_context(|| format!("--video {}", v.display()))?,
            )
        }
        None => None,
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let mut renderer = Renderer::new_headless()?;
    eprintln!("renderer: {}", renderer.adapter_info());
    let path = PathBuf::from(&a.input);
    let written = if a.input != "default" && (crate::io::dump::is_dump(&path) || path.is_dir()) {
        render_dump(a, &path, &mut renderer)?
    } else {
        render_scene(a, &path, &mut renderer)?
    };
    let times: Vec<f64> = written.iter().map(|(_, t)| *t).collect();
    if !times.is_empty() {
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        eprintln!(
            "{} frame(s) in {}; render time per frame (render + readback, {}×{}): mean {:.1} ms, min {:.1} ms",
            times.len(),
            a.out.display(),
            a.size.0,
            a.size.1,
            1e3 * mean,
            1e3 * times.iter().cloned().fold(f64::INFINITY, f64::min)
        );
    }
    if let (Some(video), Some(ffmpeg)) = (&a.video, &ffmpeg) {
        let frames: Vec<PathBuf> = written.into_iter().map(|(p, _)| p).collect();
        crate::render::video::encode_png_frames(ffmpeg, &frames, a.fps, video)?;
        eprintln!(
            "video {} ({} frames at {} frames/s)",
            video.display(),
            frames.len(),
            a.fps
        );
    }
    Ok(())
}

/// Every frame of the dump at `path`, or of the run folder `path` (an exported LAMMPS run, or
/// fivefold's own), read as `analyze` reads it: roles detected or given, the material from the
/// folder's `scene.toml` or the seed's. Returns the files and render times.
fn render_dump(
    a: &RenderArgs,
    path: &Path,
    renderer: &mut Renderer,
) -> Result<Vec<(PathBuf, f64)>> {
    let opts = a.view_options();
    let mut times = Vec::new();
    let inputs = crate::analysis::inputs::load_inputs(
        &[path.to_path_buf()],
        a.walls.as_ref().map(|w| w.0.as_slice()),
    )?;
    if inputs.snapshots.is_empty() {
        bail!("{}: no frames", path.display());
    }
    for (p, roles, source) in &inputs.roles {
        eprintln!("{}: {roles}; {source}", p.display());
    }
    for note in &inputs.notes {
        eprintln!("{note}");
    }
    let frames = &inputs.snapshots;
    let b = bar(frames.len() as u64, a.quiet, "frames");
    for (k, s) in frames.iter().enumerate() {
        let out = a.out.join(format!("frame_{k:05}_step_{:010}.png", s.step));
        let t = write_frame(renderer, s, &opts, a.size, &out)?;
        times.push((out, t));
        if let Some(b) = &b {
            b.inc(1);
        }
    }
    if let Some(b) = b {
        b.finish();
    }
    Ok(times)
}

/// The scene at `path` (or the default) simulated for `--steps`, a frame every `--every`
/// steps and at the start and end; returns the files and render times.
fn render_scene(
    a: &RenderArgs,
    path: &Path,
    renderer: &mut Renderer,
) -> Result<Vec<(PathBuf, f64)>> {
    let opts = a.view_options();
    let mut times = Vec::new();
    if a.every == 0 {
        bail!("--every must be at least 1");
    }
    let (scene, file, text) = if a.input == "default" {
        (
            Scene::parse(DEFAULT_SCENE, crate::scene::DEFAULT_SCENE_FILE)?,
            crate::scene::DEFAULT_SCENE_FILE.to_string(),
            DEFAULT_SCENE.to_string(),
        )
    } else {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        (Scene::parse(&text, &a.input)?, a.input.clone(), text)
    };
    let (mut state, _) = crate::run::start(&scene, &file, &text)?;
    let b = bar(a.steps, a.quiet, "steps");
    let mut write = |state: &RunState, times: &mut Vec<(PathBuf, f64)>| -> Result<()> {
        let s = state.snapshot();
        let out = a.out.join(format!("frame_{:010}.png", s.step));
        let t = write_frame(renderer, &s, &opts, a.size, &out)?;
        times.push((out, t));
        Ok(())
    };
    write(&state, &mut times)?;
    for k in 1..=a.steps {
        let going = state
            .advance()
            .with_context(|| format!("step {}", state.world.step))?;
        if let Some(b) = &b {
            b.set_position(k);
            if k % 100 == 0 {
                let r = state.row();
                b.set_message(format!("P_w {:.3e} Pa  γ {:.3}", r.p_wall, r.strain));
            }
        }
        if k % a.every == 0 || !going {
            write(&state, &mut times)?;
        }
        if !going {
            break;
        }
    }
    if let Some(b) = b {
        b.finish();
    }
    Ok(times)
}
