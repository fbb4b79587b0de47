//! The interactive explorer (feature `gui`): eframe 0.37 with the wgpu backend.
//!
//! The simulation runs in its own thread ([`sim`]), which owns the world and trades commands
//! for snapshots. The window draws the newest snapshot with [`crate::render::SceneRenderer`]
//! into a wgpu texture that an egui-wgpu paint callback blits into the central panel (`view`);
//! on a software rasterizer the pictures of a moving camera are drawn in a thread with a device
//! of its own (`picture`). The panels live in `controls`, `plots` and `inspector`, the window
//! benchmark in `bench`. All window logic runs from [`ExplorerApp::draw`], which also runs
//! without a GPU (the picture is then skipped), so the state logic can be tested with a bare
//! `egui::Context`.
//!
//! The library parses no flags: `cmd/gui.rs` turns the command line into [`ExplorerOptions`].

pub mod axes;
pub mod bench;
mod blit;
pub mod budget;
mod controls;
mod inspector;
mod keys;
mod picture;
mod plots;
pub mod sim;
pub mod start;
#[cfg(feature = "rerun")]
pub mod stream;
mod view;

pub use inspector::inspector_lines;
pub use keys::KEYS;
pub use plots::vy_profile;

use crate::render::view::{ColorBy, ViewData, ViewOptions};
use crate::render::{Camera, Slab};
use crate::snapshot::Snapshot;
use anyhow::Result;
use bench::Bench;
use budget::CpuBudget;
use egui::{Color32, Vec2};
use sim::{Param, SimCommand, SimFrame, SimHandle, SimStart};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the explorer starts (what `fivefold gui`'s flags say, without the flags).
#[derive(Clone, Debug, Default)]
pub struct ExplorerOptions {
    /// Print window frames/s and simulation steps/s after this many seconds, then quit.
    pub bench_seconds: Option<f64>,
    /// Start paused.
    pub paused: bool,
    /// Simulation steps between published snapshots (default 20).
    pub steps_per_frame: Option<u32>,
    /// Field the view colours by at start.
    pub color_by: Option<ColorBy>,
    /// At most this many new pictures a second of the view while running (default 30).
    pub pictures_per_s: Option<f32>,
    /// The window's share of the machine's CPU while running, in percent (default 8).
    pub window_cpu: Option<f32>,
    /// Start with the controls and plots hidden.
    pub hide_panels: bool,
    /// Report the panel's status line (scene, stage, step, strain) this often, in seconds.
    pub status_every: Option<f64>,
    /// Start with the "stream to Rerun" switch on, to this viewer (empty: the SDK's default).
    #[cfg(feature = "rerun")]
    pub rerun_connect: Option<String>,
}

/// Where the explorer's lines of text go (the window benchmark's figures): the command that
/// opens the window prints them; the library does not.
pub type Report = Box<dyn Fn(&str)>;

/// A share (0..1) as a percentage with one decimal where it has one: "8", "12.5".
fn percent(share: f32) -> String {
    format!("{}", (share * 1000.0).round() / 10.0)
}

/// Whether a display server is named in the environment.
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|k| std::env::var_os(k).is_some_and(|v| !v.is_empty()))
}

/// Opens the explorer window on `start` and returns when it closes.
pub fn open_window(start: SimStart, options: ExplorerOptions, report: Report) -> Result<()> {
    let native = eframe::NativeOptions {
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
        native,
        Box::new(move |cc| {
            let ctx = cc.egui_ctx.clone();
            let notify: Box<dyn Fn() + Send> = Box::new(move || ctx.request_repaint());
            let app = ExplorerApp::with_start(start, &options, Some(notify)).with_report(report);
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Most pictures per second of the 3-D view while the simulation runs (default); the window's
/// CPU budget (`budget`) spaces them further where each costs much (a software rasterizer).
pub const DEFAULT_VIEW_RATE: f32 = 30.0;
/// How often the window reads its CPU time while the simulation runs.
const BUDGET_READ: Duration = Duration::from_millis(250);
/// Longest wait for the simulation's next frame when the window has no wake-up from it.
const WAIT_FALLBACK: Duration = Duration::from_secs(1);
/// After the camera last moved, the view renders at half resolution for this long.
const INTERACTIVE: Duration = Duration::from_millis(300);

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
    /// The sphere size follows the networks (half size while one is shown, full size
    /// otherwise) until the user sets it.
    pub sphere_auto: bool,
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
    gpu: Option<view::GpuView>,
    rendered: Option<picture::PictureKey>,
    /// Pictures the view has shown (each a new `rendered`), and how many of them came from
    /// the picture thread.
    pictures_shown: u64,
    threaded_pictures: u64,
    /// On a software rasterizer, pictures are drawn in their own thread on their own device.
    pictures: Option<picture::PictureThread>,
    /// Picked sphere's id (grains are renumbered as they move; ids stay).
    picked: Option<u32>,
    picked_fields: Option<(u64, crate::analysis::grain::GrainFields)>,
    vy_profile: (u64, Vec<[f64; 2]>),
    /// The plot shown enlarged in its own window (index into [`ExplorerApp::plot_specs`]).
    pub enlarged_plot: Option<usize>,
    /// Folder of the plots' CSV files.
    pub plots_dir: std::path::PathBuf,
    pub status: String,
    scene_path: String,
    params: Vec<(Param, f64)>,
    steps_per_frame: u32,
    view_size: Vec2,
    fps: (Instant, u64, f64),
    bench: Option<Bench>,
    report: Report,
    /// The list of keys is shown (`?`).
    pub key_list: bool,
    /// Status lines reported every this often, and when the last one was.
    status_every: Option<(Duration, Instant)>,
    screenshot_renderer: Option<crate::render::Renderer>,
    /// The "stream to Rerun" switch and its stream.
    #[cfg(feature = "rerun")]
    pub rerun: stream::StreamSwitch,
}

impl ExplorerApp {
    /// A window on a scene (its text and the file name it goes by), from its loose start.
    pub fn new(
        scene_text: String,
        file: String,
        options: &ExplorerOptions,
        notify: Option<Box<dyn Fn() + Send>>,
    ) -> ExplorerApp {
        let start = SimStart::Scene {
            text: scene_text,
            file,
        };
        ExplorerApp::with_start(start, options, notify)
    }

    /// A window on `start` (a scene, or a saved state).
    pub fn with_start(
        start: SimStart,
        options: &ExplorerOptions,
        notify: Option<Box<dyn Fn() + Send>>,
    ) -> ExplorerApp {
        // The benchmark starts the simulation itself once the window draws, so that it times
        // the same stretch of the scene as the headless reference (which starts at step 0).
        let running = !options.paused && options.bench_seconds.is_none();
        let sim = SimHandle::spawn_from(start, running, notify);
        let spf = options.steps_per_frame.unwrap_or(20).max(1);
        sim.send(SimCommand::StepsPerFrame(spf));
        ExplorerApp {
            sim,
            frame: None,
            shown: None,
            shown_at: Instant::now(),
            view_rate: options
                .pictures_per_s
                .unwrap_or(DEFAULT_VIEW_RATE)
                .clamp(0.1, 60.0),
            budget: CpuBudget::new(
                options
                    .window_cpu
                    .map_or(budget::DEFAULT_SHARE, |p| p / 100.0),
                std::thread::available_parallelism().map_or(1, |n| n.get()),
            ),
            budget_on: true,
            budget_read_at: Instant::now(),
            panels: !options.hide_panels,
            opts: ViewOptions {
                show_strong: true,
                sphere_scale: crate::render::view::NETWORK_SPHERE_SCALE,
                color_by: options.color_by.unwrap_or(ColorBy::Lffs),
                ..ViewOptions::default()
            },
            sphere_auto: true,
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
            enlarged_plot: None,
            plots_dir: std::path::PathBuf::from("plots"),
            status: String::new(),
            scene_path: String::new(),
            params: vec![],
            steps_per_frame: spf,
            view_size: Vec2::new(1280.0, 720.0),
            fps: (Instant::now(), 0, 0.0),
            bench: options.bench_seconds.map(Bench::new),
            report: Box::new(|_| {}),
            key_list: false,
            status_every: options
                .status_every
                .map(|s| (Duration::from_secs_f64(s.max(0.05)), Instant::now())),
            camera_moved_at: Instant::now() - INTERACTIVE,
            software: false,
            screenshot_renderer: None,
            #[cfg(feature = "rerun")]
            rerun: stream::StreamSwitch::new(options.rerun_connect.as_deref()),
        }
    }

    /// Sends the explorer's lines of text (the window benchmark's figures) to `report`.
    pub fn with_report(mut self, report: Report) -> ExplorerApp {
        self.report = report;
        self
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

    /// The whole window: side panel (controls, inspector), bottom panel (plots), central 3-D
    /// view. `gpu` is eframe's wgpu state (None: no picture, e.g. in tests).
    pub fn draw(&mut self, ui: &mut egui::Ui, gpu: Option<&egui_wgpu::RenderState>) {
        self.poll();
        #[cfg(feature = "rerun")]
        self.sync_rerun();
        self.software =
            gpu.is_some_and(|rs| rs.adapter.get_info().device_type == wgpu::DeviceType::Cpu);
        self.set_feathering(ui.ctx());
        self.count_frame();
        // In an idle pass of the benchmark the window draws nothing until the pass ends.
        let bench_idle = self.bench_frame(ui.ctx());
        self.keys(ui);
        self.sync_sphere_scale();
        self.panels_and_view(ui, gpu);
        self.key_list_overlay(ui.ctx());
        self.error_window(ui.ctx());
        self.report_status();
        self.meter_budget(ui, bench_idle);
        if !bench_idle {
            self.schedule_repaint(ui.ctx());
        }
    }

    /// The automatic sphere size: half size while a network is shown, else full size.
    pub fn sync_sphere_scale(&mut self) {
        if self.sphere_auto {
            self.opts.sphere_scale = crate::render::view::default_sphere_scale(
                self.opts.show_strong,
                self.opts.show_weak,
            );
        }
    }

    /// While the camera moves on a software rasterizer, egui's shapes go without their
    /// feathered (antialiased) edges: 2 ms of rasterizing and 1 ms of tessellating a frame.
    fn set_feathering(&self, ctx: &egui::Context) {
        let feather = !(self.software && self.camera_moving());
        if ctx.tessellation_options(|o| o.feathering) != feather {
            ctx.tessellation_options_mut(|o| o.feathering = feather);
        }
    }

    /// Window frames per second, over the last second.
    fn count_frame(&mut self) {
        self.fps.1 += 1;
        let el = self.fps.0.elapsed().as_secs_f64();
        if el >= 1.0 {
            self.fps = (Instant::now(), 0, self.fps.1 as f64 / el);
        }
    }

    /// The panel's status line through the report, once a `status_every`.
    fn report_status(&mut self) {
        let Some((every, last)) = self.status_every else {
            return;
        };
        if last.elapsed() < every || self.frame.is_none() {
            return;
        }
        self.status_every = Some((every, Instant::now()));
        (self.report)(&format!(
            "status: {}",
            self.status_line().replace('\n', "   ")
        ));
    }

    /// Side panel, bottom panel and the 3-D view in what is left.
    fn panels_and_view(&mut self, ui: &mut egui::Ui, gpu: Option<&egui_wgpu::RenderState>) {
        // Panels leave their fill to the clear colour (the same colour): on a software
        // rasterizer every filled pixel of every frame costs.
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
                .default_size(220.0)
                .min_size(170.0)
                .resizable(true)
                .show(ui, |ui| self.plots(ui));
        }
        // No panel fill under the picture: on a software rasterizer each filled pixel costs.
        egui::CentralPanel::no_frame().show(ui, |ui| self.central(ui, gpu));
    }

    /// The simulation's error, over everything, with a way out.
    fn error_window(&mut self, ctx: &egui::Context) {
        let Some(err) = self.frame.as_ref().and_then(|f| f.error.clone()) else {
            return;
        };
        egui::Window::new("Simulation error")
            .default_pos([400.0, 80.0])
            .show(ctx, |ui| {
                ui.colored_label(Color32::from_rgb(255, 110, 110), err);
                ui.label("The simulation is paused. Reset or load a scene to go on.");
                if ui.button("Reset").clicked() {
                    self.send(SimCommand::Reset);
                }
            });
    }

    /// Every egui frame is a full repaint, which on a software rasterizer costs the
    /// simulation's cores: while running, repaint when the next picture is due; input
    /// repaints at once by itself. The benchmark's orbit phase repaints flat out.
    fn schedule_repaint(&self, ctx: &egui::Context) {
        if self.bench.as_ref().is_some_and(Bench::orbiting) {
            ctx.request_repaint();
        } else if self.running() || self.shown_behind() {
            // Due one picture interval after the last picture, not after this frame.
            let left = self.picture_interval() - self.shown_at.elapsed().as_secs_f32();
            if left > 0.0 {
                ctx.request_repaint_after(Duration::from_secs_f32(left));
            } else if self.shown_behind() || self.sim.want_next() {
                ctx.request_repaint();
            } else {
                // Due, but the simulation is between frames (a slow batch): its next
                // publication wakes the window, instead of a frame every few milliseconds.
                ctx.request_repaint_after(WAIT_FALLBACK);
            }
        }
        if self.camera_moving() {
            // Back to full resolution once the camera rests.
            ctx.request_repaint_after(INTERACTIVE);
        }
        if let Some((every, _)) = self.status_every {
            ctx.request_repaint_after(every);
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
