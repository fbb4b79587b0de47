//! Headless renderer: own instance/device, render → resolve → read back → colour bar.

use std::path::Path;
use std::sync::mpsc;

use super::colorbar::draw_colorbar;
use super::scene::{SceneRenderers, SceneStats};
use super::view::{ViewData, ViewOptions};
use super::{Frame, RenderError};

const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

struct Readback {
    width: u32,
    height: u32,
    padded_bytes_per_row: u32,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    buffer: wgpu::Buffer,
}

/// Offscreen renderer with its own wgpu device (hardware GPU or Mesa lavapipe / llvmpipe).
pub struct Renderer {
    adapter: wgpu::Adapter,
    device: wgpu::Device,
    queue: wgpu::Queue,
    scene: SceneRenderers,
    readback: Option<Readback>,
    last_stats: SceneStats,
    // Kept alive for the lifetime of the device.
    _instance: wgpu::Instance,
}

impl Renderer {
    /// Create a renderer on the first available adapter: native backends (Vulkan/Metal/DX12)
    /// first, then GL; each first without, then with `force_fallback_adapter`.
    /// `WGPU_BACKEND` (e.g. `vulkan`, `gl`) overrides the backend choice.
    pub fn new_headless() -> Result<Self, RenderError> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Self, RenderError> {
        // Native backends first (Vulkan: lavapipe on machines without GPU); GL only if none.
        let backend_sets = match wgpu::Backends::from_env() {
            Some(b) => vec![b],
            None => vec![wgpu::Backends::PRIMARY, wgpu::Backends::SECONDARY],
        };
        let mut errors = Vec::new();
        let mut found = None;
        'search: for backends in backend_sets {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            desc.backends = backends;
            let instance = wgpu::Instance::new(desc);
            for force_fallback_adapter in [false, true] {
                match instance
                    .request_adapter(&wgpu::RequestAdapterOptions {
                        power_preference: wgpu::PowerPreference::HighPerformance,
                        force_fallback_adapter,
                        compatible_surface: None,
                        ..Default::default()
                    })
                    .await
                {
                    Ok(a) => {
                        found = Some((instance, a));
                        break 'search;
                    }
                    Err(e) => errors.push(format!(
                        "{backends:?}, force_fallback_adapter={force_fallback_adapter}: {e}"
                    )),
                }
            }
        }
        let Some((instance, adapter)) = found else {
            return Err(RenderError::NoAdapter(errors.join("; ")));
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("fivefold headless renderer"),
                required_features: wgpu::Features::empty(),
                required_limits: wgpu::Limits::downlevel_defaults()
                    .using_resolution(adapter.limits()),
                memory_hints: wgpu::MemoryHints::Performance,
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::RequestDevice(e.to_string()))?;
        Ok(Self {
            adapter,
            device,
            queue,
            scene: SceneRenderers::new(FORMAT),
            readback: None,
            last_stats: SceneStats::default(),
            _instance: instance,
        })
    }

    /// Adapter name, backend and driver, e.g. `"llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu, llvmpipe)"`.
    pub fn adapter_info(&self) -> String {
        let i = self.adapter.get_info();
        let mut s = format!("{} ({:?}, {:?}", i.name, i.backend, i.device_type);
        if !i.driver.is_empty() {
            s.push_str(", ");
            s.push_str(&i.driver);
        }
        if !i.driver_info.is_empty() {
            s.push(' ');
            s.push_str(&i.driver_info);
        }
        s.push(')');
        s
    }

    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// See [`crate::render::SceneRenderer::set_occlusion_culling`].
    pub fn set_occlusion_culling(&mut self, on: bool) {
        self.scene.set_occlusion_culling(on);
    }

    /// Counts of what the last frame drew (after slab filtering; box edges excluded).
    pub fn last_stats(&self) -> SceneStats {
        self.last_stats
    }

    fn ensure_readback(&mut self, width: u32, height: u32) {
        if let Some(r) = &self.readback
            && r.width == width
            && r.height == height
        {
            return;
        }
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("fivefold resolve target"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let padded_bytes_per_row =
            wgpu::util::align_to(width * 4, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("fivefold readback"),
            size: padded_bytes_per_row as u64 * height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        self.readback = Some(Readback {
            width,
            height,
            padded_bytes_per_row,
            texture,
            view,
            buffer,
        });
    }

    /// Render `frame` at `width`×`height` and read it back (colour bar included).
    pub fn render_rgba(
        &mut self,
        frame: &Frame,
        width: u32,
        height: u32,
    ) -> Result<image::RgbaImage, RenderError> {
        self.render_rgba_samples(frame, width, height, super::MSAA_SAMPLES)
    }

    /// As [`Renderer::render_rgba`] with `samples` per pixel: 1 (no antialiasing, a quarter
    /// of the rasterizer's work) or [`super::MSAA_SAMPLES`].
    pub fn render_rgba_samples(
        &mut self,
        frame: &Frame,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<image::RgbaImage, RenderError> {
        let max = self.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::InvalidSize(width, height));
        }
        self.ensure_readback(width, height);
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let rb = self.readback.as_ref().expect("readback created above");
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("fivefold frame"),
            });
        self.last_stats = self.scene.get(&self.device, samples).render(
            &self.device,
            &self.queue,
            &mut encoder,
            &rb.view,
            frame,
            width,
            height,
        );
        encoder.copy_texture_to_buffer(
            rb.texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &rb.buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(rb.padded_bytes_per_row),
                    rows_per_image: None,
                },
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([encoder.finish()]);
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Gpu(err.to_string()));
        }

        let slice = rb.buffer.slice(..);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut pixels = Vec::with_capacity(width as usize * height as usize * 4);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            let row = width as usize * 4;
            for chunk in data
                .chunks(rb.padded_bytes_per_row as usize)
                .take(height as usize)
            {
                pixels.extend_from_slice(&chunk[..row]);
            }
        }
        rb.buffer.unmap();
        let mut img = image::RgbaImage::from_raw(width, height, pixels)
            .ok_or_else(|| RenderError::Readback("short pixel buffer".into()))?;
        if let Some(label) = &frame.colorbar {
            draw_colorbar(
                &mut img,
                frame.colormap,
                frame.range,
                label,
                frame.background,
            );
        }
        Ok(img)
    }

    /// Render and write a PNG atomically (`<path>.tmp`, then rename).
    pub fn render_png(
        &mut self,
        frame: &Frame,
        width: u32,
        height: u32,
        path: impl AsRef<Path>,
    ) -> Result<(), RenderError> {
        let img = self.render_rgba(frame, width, height)?;
        save_png_atomic(&img, path.as_ref())
    }

    /// Draws `view` (built under `opts`) from its default camera at `size` and writes it as a
    /// PNG atomically; returns the wall time of the drawing and readback alone (PNG encoding
    /// excluded).
    pub fn save_view_png(
        &mut self,
        view: &ViewData,
        opts: &ViewOptions,
        size: (u32, u32),
        path: &Path,
    ) -> Result<f64, RenderError> {
        let frame = view.frame(opts, view.default_camera());
        let t0 = std::time::Instant::now();
        let img = self.render_rgba(&frame, size.0, size.1)?;
        let dt = t0.elapsed().as_secs_f64();
        save_png_atomic(&img, path)?;
        Ok(dt)
    }
}

/// Write `img` as PNG to `path` via `path.tmp` + rename.
pub fn save_png_atomic(img: &image::RgbaImage, path: &Path) -> Result<(), RenderError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        img.write_to(&mut w, image::ImageFormat::Png)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
