//! The interactive explorer (feature `gui`): eframe 0.37 with the wgpu backend.
//!
//! The simulation runs in its own thread ([`sim_thread`]); the window draws the newest
//! snapshot with [`crate::render::SceneRenderer`] into a wgpu texture that an egui-wgpu paint
//! callback blits into the central panel (`blit`); on a software rasterizer the pictures of a
//! moving camera are drawn in a thread with a device of its own (`picture`). All window logic
//! lives in [`ExplorerApp::draw`], which also runs without a GPU (the picture is then skipped),
//! so the state logic can be tested with a bare `egui::Context`.

mod blit;
pub mod budget;
mod picture;
pub mod sim_thread;

use crate::analysis::grain::{FieldOptions, GrainFields, Slab as FlowSlab, grain_fields};
use crate::render::view::{ColorBy, ViewData, ViewOptions, build_view_with, camera_ray, pick};
use crate::render::{Camera, ColorMap, SceneRenderers, Slab, format_tick};
use crate::scene::DEFAULT_SCENE;
use crate::snapshot::Snapshot;
use anyhow::{Result, bail};
use budget::CpuBudget;
use egui::{Color32, Pos2, Rect, Sense, Vec2};
use egui_plot::{Line, Plot};
use sim_thread::{Param, SimCommand, SimFrame, SimHandle};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use std::time::Instant;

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
}

/// A percentage from 0.1 to 100.
fn parse_percent(text: &str) -> Result<f32, String> {
    match text.trim().trim_end_matches('%').parse::<f32>() {
        Ok(p) if (0.1..=100.0).contains(&p) => Ok(p),
        Ok(p) => Err(format!("{p} is not a share from 0.1 to 100 %")),
        Err(e) => Err(format!("`{text}`: {e}")),
    }
}

/// A share (0..1) as a percentage with one decimal where it has one: "8", "12.5".
fn percent(share: f32) -> String {
    format!("{}", (share * 1000.0).round() / 10.0)
}

fn scene_source(args: &GuiArgs) -> Result<(String, String)> {
    Ok(match &args.scene {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
            p.display().to_string(),
        ),
        None => (DEFAULT_SCENE.to_string(), "default.toml (embedded)".into()),
    })
}

/// Whether a display server is named in the environment.
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|k| std::env::var_os(k).is_some_and(|v| !v.is_empty()))
}

/// Opens the explorer (or runs the headless benchmark).
pub fn run_gui(args: GuiArgs) -> Result<()> {
    let (text, file) = scene_source(&args)?;
    if args.headless {
        let secs = args.bench_seconds.unwrap_or(10.0);
        let sim = SimHandle::spawn(text, file, false, None);
        if let Some(n) = args.steps_per_frame {
            sim.send(SimCommand::StepsPerFrame(n));
        }
        let f0 = sim
            .wait_for(std::time::Duration::from_secs(600), |_| true)
            .ok_or_else(|| anyhow::anyhow!("the simulation thread published nothing"))?;
        let s0 = f0.snapshot.step;
        // Nobody takes frames while it runs, as with no window: the simulation alone.
        sim.send(SimCommand::Run);
        let t0 = Instant::now();
        std::thread::sleep(Duration::from_secs_f64(secs));
        sim.send(SimCommand::Pause);
        let last = sim
            .wait_for(Duration::from_secs(60), |f| !f.running)
            .ok_or_else(|| anyhow::anyhow!("the simulation thread did not pause"))?;
        let el = t0.elapsed().as_secs_f64();
        let steps = last.snapshot.step - s0;
        println!(
            "headless: {steps} steps in {el:.2} s = {:.1} steps/s ({} grains, {} thread(s))",
            steps as f64 / el,
            last.snapshot.n_free,
            rayon::current_num_threads()
        );
        return Ok(());
    }
    if !display_available() {
        bail!("no display: DISPLAY and WAYLAND_DISPLAY are unset");
    }
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        // egui's dithering against banding costs 1 ms a frame on a software rasterizer, and
        // the window has no smooth gradients to band.
        dithering: false,
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title("fivefold explorer"),
        ..Default::default()
    };
    eframe::run_native(
        "fivefold explorer",
        options,
        Box::new(move |cc| {
            let ctx = cc.egui_ctx.clone();
            let notify: Box<dyn Fn() + Send> = Box::new(move || ctx.request_repaint());
            let app = ExplorerApp::new(text, file, &args, Some(notify));
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
}

/// The GPU side of the 3-D view.
struct GpuView {
    /// 4× MSAA for every picture on a GPU and for still ones on a software rasterizer; one
    /// sample for live ones there, where MSAA costs 15 ms a picture.
    scene: SceneRenderers,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    blit: blit::BlitPipeline,
    /// Draws `view` into the window (rebuilt with the texture).
    source: blit::BlitSource,
    size: (u32, u32),
}

impl GpuView {
    /// Makes the view texture `size` pixels (a new texture when the size changes).
    fn resize(&mut self, device: &wgpu::Device, size: (u32, u32)) {
        if self.size != size {
            (self.texture, self.view) = make_texture(device, size);
            self.source = self.blit.source(device, &self.view);
            self.size = size;
        }
    }
}

/// The view texture holds sRGB-encoded values in a non-sRGB format (what the scene renderer
/// writes into non-sRGB targets); the blit decodes them for sRGB windows.
const TEXTURE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

fn make_texture(device: &wgpu::Device, size: (u32, u32)) -> (wgpu::Texture, wgpu::TextureView) {
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("fivefold explorer view"),
        size: wgpu::Extent3d {
            width: size.0,
            height: size.1,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: TEXTURE_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    (texture, view)
}

/// What the view texture shows: step, options, camera, size, antialiased.
type RenderKey = picture::PictureKey;

/// Most pictures per second of the 3-D view while the simulation runs (default); the window's
/// CPU budget (`budget`) spaces them further where each costs much (a software rasterizer).
pub const DEFAULT_VIEW_RATE: f32 = 30.0;
/// How often the window reads its CPU time while the simulation runs.
const BUDGET_READ: Duration = Duration::from_millis(250);
/// Longest wait for the simulation's next frame when the window has no wake-up from it.
const WAIT_FALLBACK: Duration = Duration::from_secs(1);
/// After the camera last moved, the view renders at half resolution for this long.
const INTERACTIVE: Duration = Duration::from_millis(300);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BenchPhase {
    /// The window as a user leaves it: pictures at `view_rate` within the CPU budget.
    Watch,
    /// The camera orbits every frame, repainting as fast as the window can.
    Orbit,
}

/// The watching phase is four runs of the whole scene, each from a reset (the same seed: the
/// same work), in the order idle, watching, watching, idle. In an idle pass the window draws
/// nothing, as with no window. The machine's drift over tens of seconds (often ±10 %) falls on
/// both kinds alike, and the scene's own change of speed as it goes (compaction runs about 1.7
/// times as many steps a second as shear) cannot bias either.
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

struct Bench {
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

impl Bench {
    /// Pass `k` (from 1) is an idle one: 1, 4, 5, 8, …
    fn idle_pass(k: u32) -> bool {
        matches!(k % 4, 1 | 0)
    }
}

/// The explorer window's state.
pub struct ExplorerApp {
    sim: SimHandle,
    /// Newest frame from the simulation thread (status, plots).
    pub frame: Option<Arc<SimFrame>>,
    /// The snapshot the 3-D view shows, picks in and inspects: the newest one, but while the
    /// simulation runs once a `picture_interval` (each new picture costs CPU that would
    /// otherwise be the simulation's).
    shown: Option<Arc<Snapshot>>,
    shown_at: Instant,
    /// Most new pictures per second while running.
    pub view_rate: f32,
    /// Spaces pictures of a running simulation to keep the window's CPU share (when on).
    pub budget: CpuBudget,
    pub budget_on: bool,
    budget_read_at: Instant,
    /// The controls and plots are shown (hidden, the view has the whole window, and on a
    /// software rasterizer each picture costs less).
    pub panels: bool,
    /// When the user (or the benchmark) last moved the camera.
    camera_moved_at: Instant,
    /// The window draws with a software rasterizer (set each frame from eframe's adapter).
    software: bool,
    pub opts: ViewOptions,
    /// Slab settings kept while the slab is off.
    pub slab_on: bool,
    pub slab: Slab,
    pub auto_range: bool,
    pub manual_range: (f32, f32),
    view: Option<(u64, ViewOptions, Arc<ViewData>)>,
    /// The view's LFFS / φ_local come from the simulation's tessellation of this step (while
    /// running), not from the shown snapshot's own.
    view_cells_step: Option<u64>,
    pub camera: Camera,
    /// Follow the cell (default camera) until the user moves the camera.
    pub auto_camera: bool,
    gpu: Option<GpuView>,
    rendered: Option<RenderKey>,
    /// Pictures the view has shown (each a new `rendered`), and how many of them came from
    /// the picture thread.
    pictures_shown: u64,
    threaded_pictures: u64,
    /// On a software rasterizer, pictures are drawn in their own thread on their own device.
    pictures: Option<picture::PictureThread>,
    /// Picked sphere's id (grains are renumbered as they move; ids stay).
    picked: Option<u32>,
    picked_fields: Option<(u64, GrainFields)>,
    vy_profile: (u64, Vec<[f64; 2]>),
    pub status: String,
    scene_path: String,
    params: Vec<(Param, f64)>,
    steps_per_frame: u32,
    view_size: Vec2,
    fps: (Instant, u64, f64),
    bench: Option<Bench>,
    screenshot_renderer: Option<crate::render::Renderer>,
}

impl ExplorerApp {
    pub fn new(
        scene_text: String,
        file: String,
        args: &GuiArgs,
        notify: Option<Box<dyn Fn() + Send>>,
    ) -> ExplorerApp {
        // The benchmark starts the simulation itself once the window draws, so that it times
        // the same stretch of the scene as the headless reference (which starts at step 0).
        let running = !args.paused && args.bench_seconds.is_none();
        let sim = SimHandle::spawn(scene_text, file, running, notify);
        let spf = args.steps_per_frame.unwrap_or(20).max(1);
        sim.send(SimCommand::StepsPerFrame(spf));
        ExplorerApp {
            sim,
            frame: None,
            shown: None,
            shown_at: Instant::now(),
            view_rate: args
                .pictures_per_s
                .unwrap_or(DEFAULT_VIEW_RATE)
                .clamp(0.1, 60.0),
            budget: CpuBudget::new(
                args.window_cpu.map_or(budget::DEFAULT_SHARE, |p| p / 100.0),
                std::thread::available_parallelism().map_or(1, |n| n.get()),
            ),
            budget_on: true,
            budget_read_at: Instant::now(),
            panels: !args.hide_panels,
            opts: ViewOptions {
                show_strong: true,
                color_by: args.color_by.unwrap_or(ColorBy::Lffs),
                ..ViewOptions::default()
            },
            slab_on: false,
            slab: Slab {
                axis: 0,
                center: 0.05,
                thickness: 0.02,
            },
            auto_range: true,
            manual_range: (0.0, 1.0),
            view: None,
            view_cells_step: None,
            camera: Camera::default(),
            auto_camera: true,
            gpu: None,
            rendered: None,
            pictures_shown: 0,
            threaded_pictures: 0,
            pictures: None,
            picked: None,
            picked_fields: None,
            vy_profile: (u64::MAX, vec![]),
            status: String::new(),
            scene_path: String::new(),
            params: vec![],
            steps_per_frame: spf,
            view_size: Vec2::new(1280.0, 720.0),
            fps: (Instant::now(), 0, 0.0),
            bench: args.bench_seconds.map(|seconds| Bench {
                seconds,
                phase: BenchPhase::Watch,
                start: None,
                frames: 0,
                pictures0: 0,
                cpu0: None,
                pass: 0,
                totals: [PassTotals::default(); 2],
                restarted_at: 0,
            }),
            camera_moved_at: Instant::now() - INTERACTIVE,
            software: false,
            screenshot_renderer: None,
        }
    }

    pub fn send(&self, c: SimCommand) {
        self.sim.send(c);
    }

    /// Takes the newest simulation frame (if any); returns whether there was one.
    pub fn poll(&mut self) -> bool {
        match self.sim.take() {
            Some(f) => {
                if self.params.is_empty() {
                    self.params = Param::ALL.iter().map(|p| (*p, p.get(&f.scene))).collect();
                }
                self.frame = Some(f);
                self.update_shown();
                true
            }
            None => {
                self.update_shown();
                false
            }
        }
    }

    /// Moves the view to the newest snapshot when it is due: at once while paused (a single
    /// step must show), otherwise once a `picture_interval`.
    fn update_shown(&mut self) {
        let newer = self.shown_behind();
        let Some(f) = &self.frame else {
            return;
        };
        let due = !f.running
            || self.shown.is_none()
            || self.shown_at.elapsed().as_secs_f32() >= self.picture_interval();
        if newer && due {
            self.shown = Some(f.snapshot.clone());
            self.shown_at = Instant::now();
        }
    }

    /// Seconds between new pictures of a running simulation: `view_rate`'s, or longer to keep
    /// the window within its CPU budget while the camera rests (a moving camera wants every
    /// frame).
    pub fn picture_interval(&self) -> f32 {
        let least = 1.0 / self.view_rate.max(0.1);
        if self.budget_on && !self.camera_moving() {
            least.max(self.budget.min_interval())
        } else {
            least
        }
    }

    /// Reads the window's CPU time while the simulation runs and the camera rests (the
    /// frames the budget is for); other frames interrupt the reading. So do frames with
    /// input: a pointer moving over the panels repaints the window without a new picture, and
    /// charging those frames to the pictures would space them ever further.
    fn meter_budget(&mut self, ui: &egui::Ui, idle: bool) {
        let watching = self.running() && !self.camera_moving();
        let input = ui.input(|i| !i.events.is_empty());
        if !watching || idle || input {
            self.budget.interrupt();
            return;
        }
        if self.budget_read_at.elapsed() < BUDGET_READ {
            return;
        }
        self.budget_read_at = Instant::now();
        if let Some(cpu) = budget::window_cpu_ns() {
            self.budget
                .observe(self.budget_read_at, cpu, self.pictures_shown);
        }
    }

    /// Whether the simulation runs (as of its newest frame).
    fn running(&self) -> bool {
        self.frame.as_ref().is_some_and(|f| f.running)
    }

    /// The snapshot the view shows.
    pub fn snapshot(&self) -> Option<&Arc<Snapshot>> {
        self.shown.as_ref()
    }

    /// Index of the picked sphere in the shown snapshot.
    pub fn picked_index(&self) -> Option<usize> {
        let (id, s) = (self.picked?, self.shown.as_ref()?);
        s.ids.iter().position(|&x| x == id)
    }

    /// The view options in effect (slab and range from their controls).
    pub fn effective_options(&self) -> ViewOptions {
        ViewOptions {
            slab: self.slab_on.then_some(self.slab),
            range: (!self.auto_range).then_some(self.manual_range),
            ..self.opts
        }
    }

    /// The view of the current snapshot (rebuilt when the snapshot or the options change).
    pub fn current_view(&mut self) -> Option<&ViewData> {
        let s = self.shown.clone()?;
        let opts = self.effective_options();
        let running = self.running();
        let stale = match &self.view {
            // Borrowed tessellation values are replaced by exact ones once the run stops.
            Some((step, o, _)) => {
                *step != s.step || *o != opts || (!running && self.view_cells_step.is_some())
            }
            None => true,
        };
        if stale {
            // While running, LFFS and φ_local come from the simulation's latest tessellation
            // (at most `tess_every` steps older than the positions) instead of a second one.
            let shared = self.frame.as_ref().filter(|f| f.running).and_then(|f| {
                let c = f.cells.as_ref()?;
                let recent = c.step <= s.step && s.step - c.step <= f.tess_every;
                recent.then(|| c.values_for(&s, opts.color_by).map(|v| (c.step, v)))?
            });
            self.view_cells_step = shared.as_ref().map(|(step, _)| *step);
            let v = build_view_with(&s, &opts, shared.map(|(_, v)| v));
            if self.auto_camera {
                self.camera = v.default_camera();
            }
            if self.auto_range {
                self.manual_range = v.range;
            }
            self.view = Some((s.step, opts, Arc::new(v)));
        }
        self.view.as_ref().map(|v| &*v.2)
    }

    /// The camera moved within the last `INTERACTIVE`: pictures are drawn the cheap way.
    fn camera_moving(&self) -> bool {
        self.camera_moved_at.elapsed() < INTERACTIVE
    }

    /// Whether a newer snapshot waits for its turn in the view.
    fn shown_behind(&self) -> bool {
        match (&self.frame, &self.shown) {
            (Some(f), Some(s)) => !Arc::ptr_eq(&f.snapshot, s),
            (Some(_), None) => true,
            _ => false,
        }
    }

    /// Picks the sphere under normalised device coordinates of the 3-D view.
    pub fn pick_at(&mut self, ndc: (f32, f32), aspect: f32) -> Option<usize> {
        let s = self.shown.clone()?;
        let (o, d) = camera_ray(&self.camera, aspect, ndc.0, ndc.1);
        let k = pick(&s, &self.effective_options(), o, d);
        self.picked = k.map(|k| s.ids[k]);
        k
    }

    /// Inspector lines of the picked sphere.
    pub fn inspector(&mut self) -> Vec<(String, String)> {
        let (Some(i), Some(s)) = (self.picked_index(), self.shown.clone()) else {
            return vec![];
        };
        let s = &s;
        if i >= s.len() {
            return vec![];
        }
        if i < s.n_free
            && self
                .picked_fields
                .as_ref()
                .is_none_or(|(st, _)| *st != s.step)
            && let Ok(g) = grain_fields(s, &FieldOptions::default())
        {
            self.picked_fields = Some((s.step, g));
        }
        let fields = self
            .picked_fields
            .as_ref()
            .filter(|(st, _)| *st == s.step)
            .map(|(_, g)| g);
        inspector_lines(s, i, fields)
    }

    fn vy_profile(&mut self) -> &[[f64; 2]] {
        if let Some(f) = &self.frame
            && self.vy_profile.0 != f.snapshot.step
        {
            self.vy_profile = (f.snapshot.step, vy_profile(&f.snapshot));
        }
        &self.vy_profile.1
    }

    /// Renders the current view headless (own device) with its colour bar.
    pub fn render_rgba(&mut self, width: u32, height: u32) -> Result<image::RgbaImage> {
        if self.screenshot_renderer.is_none() {
            self.screenshot_renderer = Some(crate::render::Renderer::new_headless()?);
        }
        let opts = self.effective_options();
        let camera = self.camera;
        let Some(view) = self.current_view().cloned() else {
            bail!("no snapshot yet");
        };
        let frame = view.frame(&opts, camera);
        let r = self.screenshot_renderer.as_mut().expect("created above");
        Ok(r.render_rgba(&frame, width, height)?)
    }

    fn save_screenshot(&mut self) -> Result<PathBuf> {
        let step = self.snapshot().map_or(0, |s| s.step);
        let w = (self.view_size.x as u32).clamp(320, 4096);
        let h = (self.view_size.y as u32).clamp(240, 4096);
        let img = self.render_rgba(w, h)?;
        let dir = PathBuf::from("screenshots");
        std::fs::create_dir_all(&dir)?;
        let path = dir.join(format!(
            "fivefold_{}_step_{step:010}.png",
            self.opts.color_by.key()
        ));
        crate::render::save_png_atomic(&img, &path)?;
        Ok(path)
    }

    /// The whole window: side panel (controls, inspector), bottom panel (plots), central 3-D
    /// view. `gpu` is eframe's wgpu state (None: no picture, e.g. in tests).
    pub fn draw(&mut self, ui: &mut egui::Ui, gpu: Option<&egui_wgpu::RenderState>) {
        self.poll();
        // While the camera moves on a software rasterizer, egui's shapes go without their
        // feathered (antialiased) edges: 2 ms of rasterizing and 1 ms of tessellating a frame.
        self.software =
            gpu.is_some_and(|rs| rs.adapter.get_info().device_type == wgpu::DeviceType::Cpu);
        let feather = !(self.software && self.camera_moving());
        if ui.ctx().tessellation_options(|o| o.feathering) != feather {
            ui.ctx()
                .tessellation_options_mut(|o| o.feathering = feather);
        }
        // Frame counter and benchmark.
        self.fps.1 += 1;
        let el = self.fps.0.elapsed().as_secs_f64();
        if el >= 1.0 {
            self.fps = (Instant::now(), 0, self.fps.1 as f64 / el);
        }
        // In an idle pass of the benchmark the window draws nothing until the pass ends.
        let mut bench_idle = false;
        if let Some(b) = self.bench.as_mut()
            && let Some(f) = &self.frame
        {
            if b.phase == BenchPhase::Watch {
                b.frames += 1;
                let done = f.ran_for.filter(|r| b.pass > 0 && r.0 == b.pass);
                if b.pass == 0 && f.error.is_some() {
                    println!(
                        "window benchmark: the scene does not run ({})",
                        f.error.as_deref().unwrap_or("")
                    );
                    ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                    self.bench = None;
                } else if b.pass == 0 || done.is_some() {
                    if let Some((_, steps, took)) = done {
                        println!(
                            "window benchmark pass {} ({}): {steps} steps in {:.2} s = {:.1} steps/s",
                            b.pass,
                            if Bench::idle_pass(b.pass) {
                                "idle"
                            } else {
                                "watching"
                            },
                            took.as_secs_f64(),
                            steps as f64 / took.as_secs_f64()
                        );
                        let t = &mut b.totals[usize::from(Bench::idle_pass(b.pass))];
                        t.seconds += took.as_secs_f64();
                        t.steps += steps;
                        t.frames += b.frames;
                        t.pictures += self.pictures_shown - b.pictures0;
                        if let (Some(a), Some(z)) = (b.cpu0, budget::window_cpu_ns()) {
                            t.window_cpu_ns += z.saturating_sub(a);
                        }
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
                        let [w, i] = b.totals;
                        let idle_rate = i.steps as f64 / i.seconds;
                        let rate = w.steps as f64 / w.seconds;
                        let cores = self.budget.cores();
                        let share =
                            100.0 * w.window_cpu_ns as f64 * 1e-9 / (w.seconds * cores as f64);
                        println!(
                            "window, idle (as with no window): simulation {idle_rate:.1} steps/s (the whole scene, {} steps, twice)",
                            i.steps / u64::from(BENCH_PASSES / 2),
                        );
                        println!(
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
                        );
                        b.phase = BenchPhase::Orbit;
                        self.sim.send(SimCommand::Reset);
                        self.sim.send(SimCommand::Run);
                    }
                } else if Bench::idle_pass(b.pass) {
                    // Idle pass: nothing is drawn until the simulation says the pass is over.
                    bench_idle = true;
                }
            } else {
                match b.start {
                    None if f.running => {
                        b.start = Some((Instant::now(), self.sim.steps_run()));
                        b.frames = 0;
                        b.pictures0 = self.pictures_shown;
                    }
                    None if f.error.is_some() || f.stage.is_none() => {
                        println!(
                            "window benchmark: the scene does not run ({})",
                            f.error.as_deref().unwrap_or("finished")
                        );
                        ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                        self.bench = None;
                    }
                    None => {}
                    // The default scene runs about 15 s: the benchmark starts it again when it ends.
                    Some(_) if f.stage.is_none() => {
                        // Once per finished frame: later frames repeat it until the reset lands.
                        let at = Arc::as_ptr(&f.snapshot) as usize;
                        if b.restarted_at != at {
                            b.restarted_at = at;
                            self.sim.send(SimCommand::Reset);
                            self.sim.send(SimCommand::Run);
                        }
                    }
                    Some((t0, s0)) => {
                        b.frames += 1;
                        self.camera.orbit(0.02, 0.0);
                        self.auto_camera = false;
                        self.camera_moved_at = Instant::now();
                        let el = t0.elapsed().as_secs_f64();
                        if el >= b.seconds {
                            println!(
                                "window, orbiting the camera every frame: {} frames in {el:.2} s = {:.1} frames/s, {:.1} new pictures/s; simulation {:.1} steps/s ({} grains, view {}×{} px)",
                                b.frames,
                                b.frames as f64 / el,
                                (self.pictures_shown - b.pictures0) as f64 / el,
                                (self.sim.steps_run() - s0) as f64 / el,
                                f.snapshot.n_free,
                                self.view_size.x as u32,
                                self.view_size.y as u32,
                            );
                            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                            self.bench = None;
                        }
                    }
                }
            }
        }

        // Panels leave their fill to the clear colour (the same colour): on a software
        // rasterizer every filled pixel of every frame costs.
        if !ui.ctx().egui_wants_keyboard_input() && ui.input(|i| i.key_pressed(egui::Key::H)) {
            self.panels = !self.panels;
        }
        let panel_frame = egui::Frame::side_top_panel(ui.style()).fill(Color32::TRANSPARENT);
        if self.panels {
            egui::Panel::left("controls")
                .frame(panel_frame)
                .default_size(300.0)
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
                });
            egui::Panel::bottom("plots")
                .frame(panel_frame)
                .default_size(200.0)
                .resizable(true)
                .show(ui, |ui| self.plots(ui));
        }
        // No panel fill under the picture: on a software rasterizer each filled pixel costs.
        egui::CentralPanel::no_frame().show(ui, |ui| self.central(ui, gpu));

        if let Some(err) = self.frame.as_ref().and_then(|f| f.error.clone()) {
            egui::Window::new("Simulation error")
                .default_pos([400.0, 80.0])
                .show(ui.ctx(), |ui| {
                    ui.colored_label(Color32::from_rgb(255, 110, 110), err);
                    ui.label("The simulation is paused. Reset or load a scene to go on.");
                    if ui.button("Reset").clicked() {
                        self.send(SimCommand::Reset);
                    }
                });
        }
        // Every egui frame is a full repaint, which on a software rasterizer costs the
        // simulation's cores: while running, repaint when the next picture is due; input
        // repaints at once by itself. The benchmark's orbit phase repaints flat out.
        let orbiting = self
            .bench
            .as_ref()
            .is_some_and(|b| b.phase == BenchPhase::Orbit);
        self.meter_budget(ui, bench_idle);
        if bench_idle {
            return;
        }
        if orbiting {
            ui.ctx().request_repaint();
        } else if self.running() || self.shown_behind() {
            // Due one picture interval after the last picture, not after this frame.
            let left = self.picture_interval() - self.shown_at.elapsed().as_secs_f32();
            if left > 0.0 {
                ui.ctx()
                    .request_repaint_after(Duration::from_secs_f32(left));
            } else if self.shown_behind() || self.sim.want_next() {
                ui.ctx().request_repaint();
            } else {
                // Due, but the simulation is between frames (a slow batch): its next
                // publication wakes the window, instead of a frame every few milliseconds.
                ui.ctx().request_repaint_after(WAIT_FALLBACK);
            }
        }
        if self.camera_moving() {
            // Back to full resolution once the camera rests.
            ui.ctx().request_repaint_after(INTERACTIVE);
        }
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.heading("fivefold");
            if ui
                .small_button("Hide panels")
                .on_hover_text("The view takes the whole window (H shows the panels again)")
                .clicked()
            {
                self.panels = false;
            }
        });
        let (running, step, stage, strain, sps, name, pending) = match &self.frame {
            Some(f) => (
                f.running,
                f.snapshot.step,
                f.stage.map_or("finished", crate::observe::StageKind::name),
                f.strain,
                f.steps_per_s,
                f.scene_name.clone(),
                f.pending_reset,
            ),
            None => (false, 0, "starting", 0.0, 0.0, String::new(), false),
        };
        ui.label(format!("scene {name}: {stage}"));
        ui.label(format!("step {step}   γ {strain:.3}"));
        ui.label(format!(
            "{sps:.0} steps/s   window {:.1} frames/s",
            self.fps.2
        ));
        ui.horizontal(|ui| {
            if running {
                if ui.button("Pause").clicked() {
                    self.send(SimCommand::Pause);
                }
            } else if ui.button("Run").clicked() {
                self.send(SimCommand::Run);
            }
            if ui.button("Step").clicked() {
                self.send(SimCommand::Step);
            }
            if ui.button("Reset").clicked() {
                self.send(SimCommand::Reset);
            }
        });
        let mut spf = self.steps_per_frame;
        if ui
            .add(
                egui::Slider::new(&mut spf, 1..=500)
                    .logarithmic(true)
                    .text("steps/frame"),
            )
            .changed()
        {
            self.steps_per_frame = spf;
            self.send(SimCommand::StepsPerFrame(spf));
        }
        ui.add(
            egui::Slider::new(&mut self.view_rate, 1.0..=60.0)
                .logarithmic(true)
                .text("pictures/s at most"),
        )
        .on_hover_text(
            "How often at most the 3-D view shows a new state while running. Each picture \
             costs CPU taken from the simulation's cores.",
        );
        ui.checkbox(
            &mut self.budget_on,
            format!("window under {} % of the CPU", percent(self.budget.share)),
        )
        .on_hover_text(
            "While the simulation runs, space the pictures so that the window (its layout, \
             its pictures and their rasterizing) takes at most this share of the machine's \
             CPU. On a software rasterizer a picture costs tens of milliseconds.",
        );
        if running {
            let every = self.picture_interval();
            let cost = self.budget.cost().map_or(String::new(), |c| {
                format!(", {:.0} ms of CPU each", c * 1e3)
            });
            ui.label(format!("a picture every {every:.2} s{cost}"));
        }
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.scene_path)
                    .hint_text("scene.toml")
                    .desired_width(160.0),
            );
            if ui.button("Load").clicked() && !self.scene_path.is_empty() {
                self.params.clear();
                self.send(SimCommand::Load(PathBuf::from(self.scene_path.trim())));
            }
        });

        ui.collapsing("Parameters", |ui| {
            let mut changed = vec![];
            for (p, v) in self.params.iter_mut() {
                ui.horizontal(|ui| {
                    let speed = (v.abs() * 0.01).max(1e-4);
                    let r = ui.add(egui::DragValue::new(v).speed(speed).range(0.0..=f64::MAX));
                    ui.label(if p.needs_reset() {
                        format!("{} (at reset)", p.label())
                    } else {
                        format!("{} (live)", p.label())
                    });
                    if r.changed() {
                        changed.push((*p, *v));
                    }
                });
            }
            for (p, v) in changed {
                self.send(SimCommand::SetParam(p, v));
            }
            if pending {
                ui.colored_label(Color32::YELLOW, "changes wait for a reset");
            }
        });

        ui.separator();
        ui.label("Colour");
        let before = self.opts.color_by;
        egui::ComboBox::from_label("colour by")
            .selected_text(format!("{} {}", before.name(), before.unit()))
            .show_ui(ui, |ui| {
                for c in ColorBy::ALL {
                    ui.selectable_value(
                        &mut self.opts.color_by,
                        c,
                        format!("{} {}", c.name(), c.unit()),
                    );
                }
            });
        if self.opts.color_by != before {
            self.auto_range = true;
        }
        egui::ComboBox::from_label("colour map")
            .selected_text(self.opts.colormap.name())
            .show_ui(ui, |ui| {
                for m in ColorMap::ALL {
                    ui.selectable_value(&mut self.opts.colormap, m, m.name());
                }
            });
        if let Some(step) = self.view_cells_step {
            ui.weak(format!(
                "{} of step {step}, the simulation's last tessellation (exact when paused)",
                self.opts.color_by.name()
            ));
        }
        ui.checkbox(&mut self.auto_range, "automatic range (2–98 %)");
        if !self.auto_range {
            let (mut lo, mut hi) = self.manual_range;
            let sp = ((hi - lo).abs() * 0.005).max(1e-9);
            ui.horizontal(|ui| {
                ui.add(egui::DragValue::new(&mut lo).speed(sp).prefix("lo "));
                ui.add(egui::DragValue::new(&mut hi).speed(sp).prefix("hi "));
            });
            if hi > lo {
                self.manual_range = (lo, hi);
            }
        }

        ui.separator();
        ui.label("Force network");
        ui.checkbox(&mut self.opts.show_strong, "strong (F_n > threshold)");
        ui.checkbox(&mut self.opts.show_weak, "weak");
        ui.add(
            egui::Slider::new(&mut self.opts.force_threshold, 0.1..=5.0)
                .text("threshold / mean F_n"),
        );
        ui.add(egui::Slider::new(&mut self.opts.force_width_scale, 0.1..=4.0).text("width"));
        if let Some((_, _, v)) = &self.view {
            ui.label(format!(
                "mean F_n {:.3e} N: {} strong, {} weak",
                v.mean_force, v.strong, v.weak
            ));
        }
        ui.add(egui::Slider::new(&mut self.opts.sphere_scale, 0.2..=1.0).text("sphere size"));
        ui.checkbox(&mut self.opts.show_walls, "plates");
        ui.checkbox(&mut self.opts.show_box, "box");

        ui.separator();
        ui.checkbox(&mut self.slab_on, "slab");
        if self.slab_on {
            let (lo, hi) = self
                .view
                .as_ref()
                .map(|(_, _, v)| (v.box_lo, v.box_hi))
                .unwrap_or(([0.0; 3], [0.1; 3]));
            ui.horizontal(|ui| {
                for (k, n) in ["x", "y", "z"].iter().enumerate() {
                    ui.selectable_value(&mut self.slab.axis, k, *n);
                }
            });
            let a = self.slab.axis.min(2);
            ui.add(egui::Slider::new(&mut self.slab.center, lo[a]..=hi[a]).text("centre (m)"));
            ui.add(
                egui::Slider::new(&mut self.slab.thickness, 0.001..=(hi[a] - lo[a]).max(0.002))
                    .text("thickness (m)"),
            );
        }
        ui.horizontal(|ui| {
            if ui.button("Reset view").clicked() {
                self.auto_camera = true;
                self.view = None;
            }
            if ui.button("Save PNG").clicked() {
                self.status = match self.save_screenshot() {
                    Ok(p) => format!("saved {}", p.display()),
                    Err(e) => format!("screenshot failed: {e:#}"),
                };
            }
        });
        if !self.status.is_empty() {
            ui.label(&self.status);
        }
        if let Some(w) = self.view.as_ref().and_then(|v| v.2.warning.clone()) {
            ui.colored_label(Color32::YELLOW, w);
        }

        ui.separator();
        ui.label("Inspector (click a grain)");
        let lines = self.inspector();
        if lines.is_empty() {
            ui.weak("nothing picked");
        }
        egui::Grid::new("inspector").striped(true).show(ui, |ui| {
            for (k, v) in lines {
                ui.label(k);
                ui.monospace(v);
                ui.end_row();
            }
        });
    }

    fn plots(&mut self, ui: &mut egui::Ui) {
        let Some(f) = self.frame.clone() else {
            ui.label("waiting for the simulation…");
            return;
        };
        // A plot is a few hundred pixels wide: more points than that only cost frame time.
        const PLOT_POINTS: usize = 1000;
        let rows = &f.series.rows;
        let series = |g: fn(&crate::run::SeriesRow) -> f64| -> Vec<[f64; 2]> {
            rows.sampled(PLOT_POINTS).map(|r| [r.time, g(r)]).collect()
        };
        let vy = self.vy_profile().to_vec();
        let h = (ui.available_height() - 24.0).max(60.0);
        let panels: Vec<(&str, &str, Vec<[f64; 2]>)> = vec![
            ("P_w (Pa)", "t (s)", series(|r| r.p_wall)),
            ("μ_eff", "t (s)", series(|r| r.mu_eff)),
            (
                "mean LFFS",
                "t (s)",
                f.series.lffs.sampled(PLOT_POINTS).copied().collect(),
            ),
            ("E_k (J)", "t (s)", series(|r| r.kinetic)),
            ("z (d) vs v_y (m/s)", "v_y", vy),
            ("z (d) vs LFFS", "LFFS", f.series.lffs_profile.clone()),
        ];
        ui.columns(panels.len(), |cols| {
            for (k, (title, xl, pts)) in panels.into_iter().enumerate() {
                let ui = &mut cols[k];
                ui.label(title);
                let pts = if k >= 4 {
                    // Profiles: value on x, height on y.
                    pts.into_iter().map(|[z, v]| [v, z]).collect()
                } else {
                    pts
                };
                Plot::new(("plot", k))
                    .height(h)
                    .x_axis_label(xl)
                    .show(ui, |p| p.line(Line::new(title, pts)));
            }
        });
    }

    fn central(&mut self, ui: &mut egui::Ui, gpu: Option<&egui_wgpu::RenderState>) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        // Named for screen readers and for the UI tests, which click it.
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Canvas, true, "3-D view"));
        self.view_size = rect.size();
        // Camera.
        let d = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Primary) && d != Vec2::ZERO {
            self.camera.orbit(-d.x * 0.008, d.y * 0.008);
            self.auto_camera = false;
            self.camera_moved_at = Instant::now();
        } else if (response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle))
            && d != Vec2::ZERO
        {
            let k = 2.0 * (0.5 * self.camera.fov_y).tan() / rect.height().max(1.0);
            self.camera.pan(-d.x * k, d.y * k);
            self.auto_camera = false;
            self.camera_moved_at = Instant::now();
        }
        if response.hovered() {
            let s = ui.input(|i| i.smooth_scroll_delta.y);
            if s != 0.0 {
                self.camera.zoom((-s * 0.003).exp());
                self.auto_camera = false;
                self.camera_moved_at = Instant::now();
            }
        }
        if response.double_clicked() {
            self.auto_camera = true;
            self.view = None;
        } else if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            let ndc = (
                (p.x - rect.min.x) / rect.width() * 2.0 - 1.0,
                1.0 - (p.y - rect.min.y) / rect.height() * 2.0,
            );
            self.pick_at(ndc, rect.width() / rect.height().max(1.0));
        }
        if self.current_view().is_none() {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "building the scene…",
                egui::FontId::proportional(18.0),
                Color32::GRAY,
            );
            return;
        }
        // Half resolution while the camera moves: a quarter of the pixels to rasterize.
        let scale = if self.camera_moving() { 0.5 } else { 1.0 };
        let ppp = ui.ctx().pixels_per_point() * scale;
        let size = (
            ((rect.width() * ppp) as u32).max(1),
            ((rect.height() * ppp) as u32).max(1),
        );
        if let Some(rs) = gpu {
            self.render_texture(ui, rs, size);
            if let Some(g) = &self.gpu {
                ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                    rect,
                    g.source.clone(),
                ));
            }
        }
        self.overlays(ui, rect);
        if !self.panels {
            let at = Rect::from_min_size(rect.min + Vec2::splat(8.0), Vec2::new(110.0, 22.0));
            if ui
                .put(at, egui::Button::new("Show panels"))
                .on_hover_text("Controls and plots (H)")
                .clicked()
            {
                self.panels = true;
            }
        }
    }

    fn render_texture(&mut self, ui: &egui::Ui, rs: &egui_wgpu::RenderState, size: (u32, u32)) {
        let opts = self.effective_options();
        let step = self.snapshot().map_or(0, |s| s.step);
        // Antialiased unless a software rasterizer draws a live picture (the simulation runs or
        // the camera moves); a picture that stays is redrawn antialiased.
        let live = self.running() || self.camera_moving();
        let fine = !(live && self.software);
        let key = (step, opts, self.camera, size, fine);
        let device = &rs.device;
        if self.gpu.is_none() {
            let (texture, view) = make_texture(device, size);
            let blit = blit::BlitPipeline::new(device, rs.target_format);
            let source = blit.source(device, &view);
            self.gpu = Some(GpuView {
                scene: SceneRenderers::new(TEXTURE_FORMAT),
                texture,
                view,
                blit,
                source,
                size,
            });
        }
        // While the camera moves, a software rasterizer draws the pictures in the picture
        // thread, off the window frame's critical path; a picture that stays (or one a frame
        // per new snapshot while watching) costs less drawn in the frame, where it takes one
        // window frame instead of two.
        if self.software
            && (self.camera_moving() || !self.picture_ready())
            && !self.pictures.as_ref().is_some_and(|p| p.failed())
        {
            self.show_picture(ui, rs, key);
            return;
        }
        if self.rendered.as_ref() == Some(&key) && self.gpu.as_ref().is_some_and(|g| g.size == size)
        {
            return;
        }
        let camera = self.camera;
        let Some((_, _, view)) = self.view.as_ref() else {
            return;
        };
        let frame = view.frame(&opts, camera);
        let g = self.gpu.as_mut().expect("created above");
        g.resize(device, size);
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("fivefold explorer frame"),
        });
        let samples = if fine { crate::render::MSAA_SAMPLES } else { 1 };
        g.scene.get(device, samples).render(
            device,
            &rs.queue,
            &mut encoder,
            &g.view,
            &frame,
            size.0,
            size.1,
        );
        rs.queue.submit([encoder.finish()]);
        self.rendered = Some(key);
        self.pictures_shown += 1;
    }

    /// Software rasterizer: shows the newest picture from the picture thread and asks it for
    /// `key` when that is not what the view shows.
    fn show_picture(&mut self, ui: &egui::Ui, rs: &egui_wgpu::RenderState, key: RenderKey) {
        let pictures = self.pictures.get_or_insert_with(|| {
            let ctx = ui.ctx().clone();
            // A zero-delay request repaints twice (egui lets responses settle); one is enough.
            picture::PictureThread::spawn(Box::new(move || {
                ctx.request_repaint_after(Duration::from_millis(1))
            }))
        });
        if let Some(p) = pictures.take()
            && let Ok(img) = &p.image
            && let Some(g) = self.gpu.as_mut()
        {
            g.resize(&rs.device, img.dimensions());
            rs.queue.write_texture(
                g.texture.as_image_copy(),
                img.as_raw(),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * img.width()),
                    rows_per_image: None,
                },
                wgpu::Extent3d {
                    width: img.width(),
                    height: img.height(),
                    depth_or_array_layers: 1,
                },
            );
            self.rendered = Some(p.key);
            self.pictures_shown += 1;
            self.threaded_pictures += 1;
        }
        if self.rendered.as_ref() != Some(&key)
            && let Some((_, _, view)) = self.view.as_ref()
        {
            pictures.request(key, view);
        }
    }

    /// Pictures drawn in the picture thread and shown so far.
    pub fn threaded_pictures(&self) -> u64 {
        self.threaded_pictures
    }

    /// Whether the view shows what it should (no picture pending in the picture thread).
    pub fn picture_ready(&self) -> bool {
        !self.pictures.as_ref().is_some_and(|p| p.busy())
    }

    /// Colour bar and the picked grain's outline, painted by egui over the picture.
    fn overlays(&mut self, ui: &mut egui::Ui, rect: Rect) {
        let Some((_, opts, view)) = self.view.as_ref() else {
            return;
        };
        let painter = ui.painter_at(rect);
        // Colour bar.
        let bar = Rect::from_min_size(
            Pos2::new(rect.max.x - 90.0, rect.min.y + 0.15 * rect.height()),
            Vec2::new(18.0, 0.6 * rect.height()),
        );
        let n = 64;
        for k in 0..n {
            let t0 = k as f32 / n as f32;
            let c = opts.colormap.sample(1.0 - (t0 as f64 + 0.5 / n as f64));
            let y0 = bar.min.y + t0 * bar.height();
            painter.rect_filled(
                Rect::from_min_max(
                    Pos2::new(bar.min.x, y0),
                    Pos2::new(bar.max.x, y0 + bar.height() / n as f32 + 0.5),
                ),
                0.0,
                Color32::from_rgb(c[0], c[1], c[2]),
            );
        }
        let (lo, hi) = view.range;
        for k in 0..=4 {
            let t = k as f32 / 4.0;
            let v = lo + (hi - lo) * t;
            painter.text(
                Pos2::new(bar.max.x + 4.0, bar.max.y - t * bar.height()),
                egui::Align2::LEFT_CENTER,
                format_tick(v as f64),
                egui::FontId::proportional(12.0),
                Color32::WHITE,
            );
        }
        {
            let c = opts.color_by;
            let title = if c.unit().is_empty() {
                c.name().to_string()
            } else {
                format!("{} ({})", c.name(), c.unit())
            };
            painter.text(
                Pos2::new(bar.center().x, bar.min.y - 10.0),
                egui::Align2::CENTER_BOTTOM,
                title,
                egui::FontId::proportional(13.0),
                Color32::WHITE,
            );
        }
        // Picked grain.
        if let (Some(i), Some(s)) = (self.picked_index(), self.shown.as_ref())
            && i < s.len()
        {
            let aspect = rect.width() / rect.height().max(1.0);
            let vp = self.camera.view_proj(aspect);
            let c = s.pos[i].as_vec3();
            let q = vp.project_point3(c);
            let (_, up, _) = self.camera.basis();
            let q2 = vp.project_point3(c + up * s.radius[i] as f32);
            if q.z > 0.0 && q.z < 1.0 {
                let to_px = |x: f32, y: f32| {
                    Pos2::new(
                        rect.min.x + (x + 1.0) * 0.5 * rect.width(),
                        rect.min.y + (1.0 - y) * 0.5 * rect.height(),
                    )
                };
                let p = to_px(q.x, q.y);
                let r = (to_px(q2.x, q2.y) - p).length().max(4.0);
                painter.circle_stroke(p, r + 2.0, egui::Stroke::new(2.0, Color32::WHITE));
            }
        }
    }
}

impl eframe::App for ExplorerApp {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let rs = frame.wgpu_render_state().cloned();
        self.draw(ui, rs.as_ref());
    }
}

/// v_y against height (mean diameters above the bottom plate), one-diameter bins.
pub fn vy_profile(s: &Snapshot) -> Vec<[f64; 2]> {
    if s.n_free == 0 {
        return vec![];
    }
    let slab = FlowSlab::of(s);
    let nb = slab.bins(1.0);
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for i in 0..s.n_free {
        let b = slab.bin(s.pos[i].z, 1.0);
        sum[b] += s.vel[i].y;
        cnt[b] += 1;
    }
    (0..nb)
        .filter(|&b| cnt[b] > 0)
        .map(|b| [b as f64 + 0.5, sum[b] / cnt[b] as f64])
        .collect()
}

fn v3(v: glam::DVec3) -> String {
    format!("({:+.4e}, {:+.4e}, {:+.4e})", v.x, v.y, v.z)
}

/// What the inspector shows for sphere `i` (grain fields when given).
pub fn inspector_lines(
    s: &Snapshot,
    i: usize,
    fields: Option<&GrainFields>,
) -> Vec<(String, String)> {
    let mut out = vec![];
    let kind = if i < s.n_free {
        "grain".to_string()
    } else {
        format!("plate sphere (plate {})", s.body[i])
    };
    out.push(("id".into(), format!("{} ({kind})", s.ids[i])));
    out.push(("radius".into(), format!("{:.4e} m", s.radius[i])));
    out.push(("position".into(), v3(s.pos[i])));
    out.push(("velocity".into(), v3(s.vel[i])));
    out.push(("ω".into(), v3(s.omega[i])));
    if i < s.n_free {
        let m = s.mass[i];
        let inertia = 0.4 * m * s.radius[i] * s.radius[i];
        out.push((
            "E_k trans / rot".into(),
            format!(
                "{:.3e} / {:.3e} J",
                0.5 * m * s.vel[i].length_squared(),
                0.5 * inertia * s.omega[i].length_squared()
            ),
        ));
    }
    if let Some(g) = fields
        && i < g.len()
    {
        let vi = g.voronoi[i];
        out.push(("LFFS".into(), format!("{:.3}", g.lffs[i])));
        out.push((
            "Voronoi index".into(),
            format!("<{},{},{},{}>", vi[0], vi[1], vi[2], vi[3]),
        ));
        out.push(("φ_local".into(), format!("{:.3}", g.phi[i])));
        out.push(("δE_k".into(), format!("{:.3e} J", g.dek[i])));
        out.push(("E_el".into(), format!("{:.3e} J", g.elastic[i])));
        out.push(("shear rate".into(), format!("{:.3} 1/s", g.shear_rate[i])));
    }
    let contacts: Vec<_> = s
        .contacts
        .iter()
        .filter(|c| c.i as usize == i || c.j as usize == i)
        .collect();
    out.push(("contacts".into(), contacts.len().to_string()));
    for c in contacts {
        let other = if c.i as usize == i { c.j } else { c.i } as usize;
        out.push((
            format!("  with {}", s.ids[other]),
            format!(
                "F_n {:.3e} N, |F| {:.3e} N, E {:.2e} J",
                c.normal_force,
                c.force.length(),
                c.elastic_energy
            ),
        ));
    }
    out
}
