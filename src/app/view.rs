//! The central 3-D view: camera input, the view of the shown snapshot, its picture (drawn in
//! the frame into a texture, or on a software rasterizer by the picture thread while the
//! camera moves), the colour bar and the picked grain's outline over it, and screenshots.

use super::{ExplorerApp, blit, picture};
use crate::render::view::{ViewData, ViewOptions, build_view_with};
use crate::render::{SceneRenderers, format_tick};
use anyhow::{Result, bail};
use egui::{Color32, Pos2, Rect, Sense, Vec2};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The GPU side of the 3-D view.
pub(super) struct GpuView {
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
    fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat, size: (u32, u32)) -> Self {
        let (texture, view) = make_texture(device, size);
        let blit = blit::BlitPipeline::new(device, target_format);
        let source = blit.source(device, &view);
        GpuView {
            scene: SceneRenderers::new(TEXTURE_FORMAT),
            texture,
            view,
            blit,
            source,
            size,
        }
    }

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

impl ExplorerApp {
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
            self.view = Some((s.step, opts, std::sync::Arc::new(v)));
        }
        self.view.as_ref().map(|v| &*v.2)
    }

    /// Back to the default camera, which follows the cell.
    pub fn reset_view(&mut self) {
        self.auto_camera = true;
        self.view = None;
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

    pub(super) fn save_screenshot(&mut self) -> Result<PathBuf> {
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

    /// The central panel: camera input, the picture, what is painted over it.
    pub(super) fn central(&mut self, ui: &mut egui::Ui, gpu: Option<&egui_wgpu::RenderState>) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        // Named for screen readers and for the UI tests, which click it.
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Canvas, true, "3-D view"));
        self.view_size = rect.size();
        self.camera_input(ui, &response, rect);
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

    /// Orbit (left drag), pan (right or middle drag), zoom (wheel), default view (double
    /// click), pick (click).
    fn camera_input(&mut self, ui: &egui::Ui, response: &egui::Response, rect: Rect) {
        let d = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Primary) && d != Vec2::ZERO {
            self.camera.orbit(-d.x * 0.008, d.y * 0.008);
            self.camera_moved();
        } else if (response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle))
            && d != Vec2::ZERO
        {
            let k = 2.0 * (0.5 * self.camera.fov_y).tan() / rect.height().max(1.0);
            self.camera.pan(-d.x * k, d.y * k);
            self.camera_moved();
        }
        if response.hovered() {
            let s = ui.input(|i| i.smooth_scroll_delta.y);
            if s != 0.0 {
                self.camera.zoom((-s * 0.003).exp());
                self.camera_moved();
            }
        }
        if response.double_clicked() {
            self.reset_view();
        } else if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            let ndc = (
                (p.x - rect.min.x) / rect.width() * 2.0 - 1.0,
                1.0 - (p.y - rect.min.y) / rect.height() * 2.0,
            );
            self.pick_at(ndc, rect.width() / rect.height().max(1.0));
        }
    }

    /// The user moved the camera: it stops following the cell, and pictures go cheap.
    fn camera_moved(&mut self) {
        self.auto_camera = false;
        self.camera_moved_at = Instant::now();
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
            self.gpu = Some(GpuView::new(device, rs.target_format, size));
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
    fn show_picture(
        &mut self,
        ui: &egui::Ui,
        rs: &egui_wgpu::RenderState,
        key: picture::PictureKey,
    ) {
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
        colour_bar(&painter, rect, opts, view);
        self.picked_outline(&painter, rect);
    }

    /// A white ring around the picked sphere, where it is in front of the camera.
    fn picked_outline(&self, painter: &egui::Painter, rect: Rect) {
        let (Some(i), Some(s)) = (self.picked_index(), self.shown.as_ref()) else {
            return;
        };
        if i >= s.len() {
            return;
        }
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

/// The colour bar at the view's right: the map, five ticks of the range, the field's name, and
/// under it the note that the spheres are drawn shrunk.
fn colour_bar(painter: &egui::Painter, rect: Rect, opts: &ViewOptions, view: &ViewData) {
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
    if let Some(note) = view
        .label
        .as_ref()
        .map(|l| &l.note)
        .filter(|n| !n.is_empty())
    {
        painter.text(
            Pos2::new(rect.max.x - 6.0, bar.max.y + 14.0),
            egui::Align2::RIGHT_TOP,
            note,
            egui::FontId::proportional(12.0),
            Color32::WHITE,
        );
    }
}
