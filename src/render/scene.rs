//! Scene renderer that draws a [`Frame`] into a caller-provided texture view on a
//! caller-provided device (used by the headless [`super::Renderer`] and by interactive windows).

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

use super::Frame;
use super::cull::{Culler, FULL_RECT};

/// MSAA sample count of the internal colour and depth targets.
pub const MSAA_SAMPLES: u32 = 4;
/// Colour of spheres whose value is NaN (sRGB).
pub const NO_VALUE_COLOR: [u8; 3] = [150, 150, 150];
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Shading constants (shared with the shaders through the uniform buffer).
pub(crate) const AMBIENT: f32 = 0.25;
pub(crate) const SPECULAR: f32 = 0.18;
/// Specular exponent; the shaders compute it as six squarings (`pow64` in common.wgsl).
pub(crate) const SHININESS: f32 = 64.0;
const _: () = assert!(
    SHININESS == 64.0,
    "common.wgsl's pow64 hard-codes the exponent"
);
/// Light direction in camera coordinates (right, up, back-towards-eye), normalised on use.
pub(crate) const LIGHT_CAM: [f32; 3] = [0.3, 0.5, 1.0];

/// Shading of a surface point whose normal points straight at the eye (e.g. the centre of a
/// sphere on the view axis): `(diffuse factor, additive specular)`, so the written colour is
/// `base * factor + specular` (in 0..1, sRGB-encoded target).
pub fn facing_shading() -> (f32, f32) {
    let l = Vec3::from(LIGHT_CAM).normalize();
    let v = Vec3::Z;
    let diff = l.dot(v).max(0.0);
    let h = (l + v).normalize();
    let spec = SPECULAR * h.dot(v).max(0.0).powf(SHININESS);
    (AMBIENT + (1.0 - AMBIENT) * diff, spec)
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    inv_view_proj: [[f32; 4]; 4],
    viewport: [f32; 4],
    eye: [f32; 4],
    cam_up: [f32; 4],
    light: [f32; 4],
    params: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SphereInstance {
    center_radius: [f32; 4],
    color: [u8; 4],
    /// Pixel rectangle [x0, y0, x1, y1) outside which the sphere is certainly hidden.
    rect: [u16; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CapsuleInstance {
    a_radius: [f32; 4],
    b_pad: [f32; 4],
    color: [u8; 4],
    rect: [u16; 4],
}

/// What was drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneStats {
    /// Spheres submitted to the GPU (after slab filter and occlusion culling).
    pub spheres: usize,
    /// Links submitted to the GPU (after slab filter and occlusion culling; box edges excluded).
    pub links: usize,
    /// CPU time spent preparing instances (colour map, culling), microseconds.
    pub prep_micros: u64,
}

/// A vertex buffer that only grows.
struct GrowBuffer {
    label: &'static str,
    buffer: wgpu::Buffer,
}

impl GrowBuffer {
    fn new(device: &wgpu::Device, label: &'static str, size: u64) -> Self {
        let buffer = Self::alloc(device, label, size);
        Self { label, buffer }
    }

    fn alloc(device: &wgpu::Device, label: &'static str, size: u64) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(256).next_power_of_two(),
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, data: &[u8]) {
        if data.len() as u64 > self.buffer.size() {
            self.buffer = Self::alloc(device, self.label, data.len() as u64);
        }
        if !data.is_empty() {
            queue.write_buffer(&self.buffer, 0, data);
        }
    }
}

struct Targets {
    width: u32,
    height: u32,
    color: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
}

/// Draws frames into any single-sample texture view of the format given at construction.
///
/// Owns its pipelines, instance buffers (grown on demand, never shrunk) and the MSAA colour and
/// depth targets (re-created only when the size changes).
pub struct SceneRenderer {
    format: wgpu::TextureFormat,
    /// Samples per pixel of the internal targets (1: no MSAA, drawn straight into the target).
    samples: u32,
    sphere_pipeline: wgpu::RenderPipeline,
    capsule_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    spheres: GrowBuffer,
    capsules: GrowBuffer,
    targets: Option<Targets>,
    sphere_scratch: Vec<SphereInstance>,
    capsule_scratch: Vec<CapsuleInstance>,
    candidates: Vec<SphereInstance>,
    visible: Vec<(u32, [u16; 4])>,
    culler: Culler,
    occlusion_culling: bool,
}

impl SceneRenderer {
    /// `target_format`: format of the views later passed to [`SceneRenderer::render`]
    /// (sRGB formats are handled: colours are converted so the picture looks the same).
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> Self {
        Self::with_samples(device, target_format, MSAA_SAMPLES)
    }

    /// As [`SceneRenderer::new`] with `samples` per pixel (1 or [`MSAA_SAMPLES`]). One sample
    /// costs a quarter of the rasterizer's memory traffic: what a software rasterizer wants
    /// while the camera moves; sphere edges are then aliased.
    pub fn with_samples(
        device: &wgpu::Device,
        target_format: wgpu::TextureFormat,
        samples: u32,
    ) -> Self {
        let samples = if samples <= 1 { 1 } else { MSAA_SAMPLES };
        let common = include_str!("shaders/common.wgsl");
        let sphere_src = format!("{common}\n{}", include_str!("shaders/sphere.wgsl"));
        let capsule_src = format!("{common}\n{}", include_str!("shaders/capsule.wgsl"));
        let sphere_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("fivefold sphere shader"),
            source: wgpu::ShaderSource::Wgsl(sphere_src.into()),
        });
        let capsule_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("fivefold capsule shader"),
            source: wgpu::ShaderSource::Wgsl(capsule_src.into()),
        });

        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fivefold globals layout"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<Globals>() as u64),
                },
                count: None,
            }],
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("fivefold globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("fivefold globals"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("fivefold pipeline layout"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });

        let sphere_attrs = wgpu::vertex_attr_array![0 => Float32x4, 1 => Unorm8x4, 2 => Uint16x4];
        let capsule_attrs =
            wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Unorm8x4, 3 => Uint16x4];
        let make = |label: &str,
                    module: &wgpu::ShaderModule,
                    vs: &str,
                    fs: &str,
                    stride: usize,
                    attrs: &[wgpu::VertexAttribute],
                    topology: wgpu::PrimitiveTopology,
                    cull: Option<wgpu::Face>,
                    a2c: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: stride as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: attrs,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    strip_index_format: None,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: cull,
                    unclipped_depth: false,
                    polygon_mode: wgpu::PolygonMode::Fill,
                    conservative: false,
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    mask: !0,
                    alpha_to_coverage_enabled: a2c && samples > 1,
                },
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &[("SRGB_TARGET", f64::from(u8::from(target_format.is_srgb())))],
                        ..Default::default()
                    },
                    targets: &[Some(wgpu::ColorTargetState {
                        format: target_format,
                        blend: None,
                        // Alpha stays the background's (sphere alpha is edge coverage).
                        write_mask: wgpu::ColorWrites::COLOR,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let sphere_pipeline = make(
            "fivefold spheres",
            &sphere_module,
            "vs_sphere",
            "fs_sphere",
            std::mem::size_of::<SphereInstance>(),
            &sphere_attrs,
            wgpu::PrimitiveTopology::TriangleStrip,
            None,
            true,
        );
        let capsule_pipeline = make(
            "fivefold capsules",
            &capsule_module,
            "vs_capsule",
            "fs_capsule",
            std::mem::size_of::<CapsuleInstance>(),
            &capsule_attrs,
            wgpu::PrimitiveTopology::TriangleStrip,
            None,
            false,
        );

        Self {
            format: target_format,
            samples,
            sphere_pipeline,
            capsule_pipeline,
            globals,
            bind_group,
            spheres: GrowBuffer::new(device, "fivefold sphere instances", 1 << 16),
            capsules: GrowBuffer::new(device, "fivefold capsule instances", 1 << 16),
            targets: None,
            sphere_scratch: Vec::new(),
            capsule_scratch: Vec::new(),
            candidates: Vec::new(),
            visible: Vec::new(),
            culler: Culler::new(),
            occlusion_culling: true,
        }
    }

    /// Enable/disable the conservative CPU occlusion culling (on by default). It never changes
    /// the picture, only skips spheres and links that are certainly hidden by nearer spheres.
    pub fn set_occlusion_culling(&mut self, on: bool) {
        self.occlusion_culling = on;
    }

    pub fn occlusion_culling(&self) -> bool {
        self.occlusion_culling
    }

    /// Format of the target views this renderer was built for.
    pub fn target_format(&self) -> wgpu::TextureFormat {
        self.format
    }

    fn ensure_targets(&mut self, device: &wgpu::Device, width: u32, height: u32) {
        if let Some(t) = &self.targets
            && t.width == width
            && t.height == height
        {
            return;
        }
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let make = |label, format| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size,
                    mip_level_count: 1,
                    sample_count: self.samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                    view_formats: &[],
                })
                .create_view(&wgpu::TextureViewDescriptor::default())
        };
        self.targets = Some(Targets {
            width,
            height,
            // One sample: the target itself takes the colour.
            color: (self.samples > 1).then(|| make("fivefold msaa colour", self.format)),
            depth: make("fivefold depth", DEPTH_FORMAT),
        });
    }

    /// Record the drawing of `frame` into `encoder`; the result is resolved into `target`
    /// (a single-sample `width`×`height` view of [`SceneRenderer::target_format`]).
    /// Buffer uploads go through `queue.write_buffer`, so they land before `encoder` is
    /// submitted. The colour bar is *not* drawn here (see [`super::draw_colorbar`]).
    #[allow(clippy::too_many_arguments)]
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        frame: &Frame,
        width: u32,
        height: u32,
    ) -> SceneStats {
        let t_prep = std::time::Instant::now();
        self.ensure_targets(device, width, height);
        let srgb = self.format.is_srgb();

        // Instances (slab filter + CPU colour map + occlusion culling).
        let slab = frame.slab;
        self.candidates.clear();
        for s in frame.spheres {
            if slab.is_some_and(|sl| !sl.contains(s.center))
                || s.radius.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
                || !s.radius.is_finite()
            {
                continue;
            }
            // NaN: no value (plate spheres, empty cells): neutral grey.
            let c = if s.value.is_nan() {
                NO_VALUE_COLOR
            } else {
                frame.colormap.sample(frame.normalize(s.value))
            };
            self.candidates.push(SphereInstance {
                center_radius: [s.center[0], s.center[1], s.center[2], s.radius],
                color: [c[0], c[1], c[2], 255],
                rect: FULL_RECT,
            });
        }
        self.sphere_scratch.clear();
        if self.occlusion_culling {
            self.culler.begin(&frame.camera, width, height);
            let cand = &self.candidates;
            self.culler.cull_spheres(
                cand.len(),
                |i| {
                    let c = cand[i].center_radius;
                    (Vec3::new(c[0], c[1], c[2]), c[3])
                },
                &mut self.visible,
            );
            self.sphere_scratch
                .extend(self.visible.iter().map(|&(i, rect)| SphereInstance {
                    rect,
                    ..self.candidates[i as usize]
                }));
        } else {
            self.sphere_scratch.extend_from_slice(&self.candidates);
        }
        self.capsule_scratch.clear();
        let to_u8 = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
        for l in frame.links {
            if slab.is_some_and(|sl| !sl.contains(l.a) || !sl.contains(l.b))
                || l.radius.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
                || !l.radius.is_finite()
            {
                continue;
            }
            let rect = if self.occlusion_culling {
                match self
                    .culler
                    .capsule_rect(Vec3::from(l.a), Vec3::from(l.b), l.radius)
                {
                    Some(r) => r,
                    None => continue,
                }
            } else {
                FULL_RECT
            };
            self.capsule_scratch.push(CapsuleInstance {
                a_radius: [l.a[0], l.a[1], l.a[2], l.radius],
                b_pad: [l.b[0], l.b[1], l.b[2], 0.0],
                color: [to_u8(l.color[0]), to_u8(l.color[1]), to_u8(l.color[2]), 255],
                rect,
            });
        }
        let n_links = self.capsule_scratch.len();
        if frame.draw_box {
            let lo = Vec3::from(frame.box_lo);
            let hi = Vec3::from(frame.box_hi);
            let r = 0.0015 * (hi - lo).length();
            let lum = 0.2126 * frame.background[0]
                + 0.7152 * frame.background[1]
                + 0.0722 * frame.background[2];
            let c = if lum > 0.55 {
                [60, 60, 60, 255]
            } else {
                [200, 200, 200, 255]
            };
            let corner = |i: u32| {
                Vec3::new(
                    if i & 1 != 0 { hi.x } else { lo.x },
                    if i & 2 != 0 { hi.y } else { lo.y },
                    if i & 4 != 0 { hi.z } else { lo.z },
                )
            };
            for i in 0..8u32 {
                for bit in [1u32, 2, 4] {
                    if i & bit == 0 {
                        let (a, b) = (corner(i), corner(i | bit));
                        self.capsule_scratch.push(CapsuleInstance {
                            a_radius: [a.x, a.y, a.z, r],
                            b_pad: [b.x, b.y, b.z, 0.0],
                            color: c,
                            rect: FULL_RECT,
                        });
                    }
                }
            }
        }
        self.spheres
            .upload(device, queue, bytemuck::cast_slice(&self.sphere_scratch));
        self.capsules
            .upload(device, queue, bytemuck::cast_slice(&self.capsule_scratch));

        // Globals.
        let cam = &frame.camera;
        let (right, up, _fwd) = cam.basis();
        let back = cam.back();
        let l = Vec3::from(LIGHT_CAM);
        let light = (right * l.x + up * l.y + back * l.z).normalize();
        let eye = cam.eye();
        let vp = cam.view_proj(width as f32 / height.max(1) as f32);
        let globals = Globals {
            view_proj: vp.to_cols_array_2d(),
            inv_view_proj: vp.inverse().to_cols_array_2d(),
            viewport: [width as f32, height as f32, 0.0, 0.0],
            eye: [eye.x, eye.y, eye.z, 1.0],
            cam_up: [up.x, up.y, up.z, 0.0],
            light: [light.x, light.y, light.z, AMBIENT],
            params: [0.0, SPECULAR, 0.0, if self.samples > 1 { 0.0 } else { 0.5 }],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));

        let bg = frame.background.map(|x| x.clamp(0.0, 1.0) as f64);
        let bg = if srgb {
            let lin = |c: f64| {
                if c <= 0.04045 {
                    c / 12.92
                } else {
                    ((c + 0.055) / 1.055).powf(2.4)
                }
            };
            [lin(bg[0]), lin(bg[1]), lin(bg[2]), bg[3]]
        } else {
            bg
        };
        let targets = self.targets.as_ref().expect("targets created above");
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("fivefold scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: targets.color.as_ref().unwrap_or(target),
                    depth_slice: None,
                    resolve_target: targets.color.as_ref().map(|_| target),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0],
                            g: bg[1],
                            b: bg[2],
                            a: bg[3],
                        }),
                        store: if targets.color.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            let ns = self.sphere_scratch.len();
            if ns > 0 {
                let bytes = (ns * std::mem::size_of::<SphereInstance>()) as u64;
                pass.set_pipeline(&self.sphere_pipeline);
                pass.set_vertex_buffer(0, self.spheres.buffer.slice(..bytes));
                pass.draw(0..4, 0..ns as u32);
            }
            let nc = self.capsule_scratch.len();
            if nc > 0 {
                let bytes = (nc * std::mem::size_of::<CapsuleInstance>()) as u64;
                pass.set_pipeline(&self.capsule_pipeline);
                pass.set_vertex_buffer(0, self.capsules.buffer.slice(..bytes));
                pass.draw(0..4, 0..nc as u32);
            }
        }
        SceneStats {
            spheres: self.sphere_scratch.len(),
            links: n_links,
            prep_micros: t_prep.elapsed().as_micros() as u64,
        }
    }
}

/// A 4× MSAA and a one-sample [`SceneRenderer`] for one target format, each made on first use:
/// still pictures take the first, live ones on a software rasterizer the second.
pub struct SceneRenderers {
    format: wgpu::TextureFormat,
    occlusion_culling: bool,
    /// [MSAA, one sample].
    renderers: [Option<SceneRenderer>; 2],
}

impl SceneRenderers {
    pub fn new(format: wgpu::TextureFormat) -> Self {
        Self {
            format,
            occlusion_culling: true,
            renderers: [None, None],
        }
    }

    /// The renderer for `samples` per pixel (1, or more for [`MSAA_SAMPLES`]).
    pub fn get(&mut self, device: &wgpu::Device, samples: u32) -> &mut SceneRenderer {
        let one = samples <= 1;
        let (format, culling) = (self.format, self.occlusion_culling);
        self.renderers[usize::from(one)].get_or_insert_with(|| {
            let mut r =
                SceneRenderer::with_samples(device, format, if one { 1 } else { MSAA_SAMPLES });
            r.set_occlusion_culling(culling);
            r
        })
    }

    /// See [`SceneRenderer::set_occlusion_culling`]; applies to both renderers.
    pub fn set_occlusion_culling(&mut self, on: bool) {
        self.occlusion_culling = on;
        for r in self.renderers.iter_mut().flatten() {
            r.set_occlusion_culling(on);
        }
    }
}
