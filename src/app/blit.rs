//! The 3-D view's texture drawn into the window by an egui-wgpu paint callback: one opaque
//! triangle that reads texels with `textureLoad` (no sampler, no blending, no dithering).
//!
//! On a software rasterizer egui's own textured quad cost about 38 ms of CPU for a 980×717 view
//! (its shader samples, dithers and blends every pixel); this pass costs a fraction of that, and
//! it runs on every window frame that shows the view.

use std::sync::Arc;

const SHADER: &str = r#"
@group(0) @binding(0) var view_tex: texture_2d<f32>;

struct VOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_blit(@builtin(vertex_index) i: u32) -> VOut {
    // One triangle covering the viewport (the callback's rectangle).
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: VOut;
    out.pos = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

fn texel(uv: vec2<f32>) -> vec3<f32> {
    let size = vec2<f32>(textureDimensions(view_tex));
    let at = vec2<i32>(clamp(uv * size, vec2<f32>(0.0), size - 1.0));
    return textureLoad(view_tex, at, 0).rgb;
}

// The texture holds sRGB-encoded values (what egui expects of user textures).
@fragment
fn fs_gamma(in: VOut) -> @location(0) vec4<f32> {
    return vec4<f32>(texel(in.uv), 1.0);
}

// An sRGB target encodes on write: hand it linear values.
@fragment
fn fs_linear(in: VOut) -> @location(0) vec4<f32> {
    let c = texel(in.uv);
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return vec4<f32>(select(hi, lo, c <= vec3<f32>(0.04045)), 1.0);
}
"#;

/// Pipeline for one window target format.
pub struct BlitPipeline {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
}

impl BlitPipeline {
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("fivefold view blit"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fivefold view blit layout"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("fivefold view blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("fivefold view blit"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_blit"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            // eframe's pass as `run_gui` sets it up (and egui_kittest's): one sample, no depth
            // buffer. Turning on `multisampling` or `depth_buffer` there must change this too.
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if target_format.is_srgb() {
                    "fs_linear"
                } else {
                    "fs_gamma"
                }),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        BlitPipeline { pipeline, layout }
    }

    /// What a paint callback needs to draw `view`.
    pub fn source(&self, device: &wgpu::Device, view: &wgpu::TextureView) -> BlitSource {
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("fivefold view blit"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(view),
            }],
        });
        BlitSource(Arc::new((self.pipeline.clone(), bind_group)))
    }
}

/// A paint callback drawing one texture over the callback's rectangle.
#[derive(Clone)]
pub struct BlitSource(Arc<(wgpu::RenderPipeline, wgpu::BindGroup)>);

impl egui_wgpu::CallbackTrait for BlitSource {
    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        _resources: &egui_wgpu::CallbackResources,
    ) {
        render_pass.set_pipeline(&self.0.0);
        render_pass.set_bind_group(0, &self.0.1, &[]);
        render_pass.draw(0..3, 0..1);
    }
}
