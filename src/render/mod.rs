//! Headless (and embeddable) renderer for granular packings.
//!
//! Spheres are drawn as ray-cast impostors on instanced camera-facing quads,
//! force-network links as ray-cast capsule impostors on instanced bounding
//! boxes, both writing exact `frag_depth`. Rendering goes to a 4× MSAA colour +
//! depth target that is resolved into the caller's texture ([`SceneRenderer`])
//! or read back into an [`image::RgbaImage`] ([`Renderer`]), on which the
//! colour bar is drawn on the CPU.
//!
//! The drawing code is self-contained; [`view`] turns a [`crate::snapshot::Snapshot`] into a
//! [`Frame`] (fields, force network, picking).

mod camera;
mod colorbar;
mod colormap;
mod cull;
mod font;
mod headless;
mod scene;
pub mod video;
pub mod view;

#[cfg(test)]
mod tests;

pub use camera::Camera;
pub use colorbar::{ColorBarLayout, colorbar_layout, draw_colorbar, format_tick};
pub use colormap::ColorMap;
pub use font::{draw_text, text_width};
pub use headless::{Renderer, save_png_atomic};
pub use scene::{
    MSAA_SAMPLES, NO_VALUE_COLOR, SceneRenderer, SceneRenderers, SceneStats, facing_shading,
};

/// One particle (a NaN `value` is drawn grey). `value` is mapped to a colour through [`Frame::colormap`] and [`Frame::range`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub center: [f32; 3],
    pub radius: f32,
    pub value: f32,
}

/// One force-network link, drawn as a capsule from `a` to `b` in `color` (alpha ignored).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    pub a: [f32; 3],
    pub b: [f32; 3],
    pub radius: f32,
    pub color: [f32; 4],
}

/// Only spheres whose centre lies within `|x[axis] - center| <= thickness / 2`
/// are drawn (and links with both ends in it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    pub axis: usize,
    pub center: f32,
    pub thickness: f32,
}

impl Slab {
    /// Whether a point lies within the slab (an invalid axis keeps everything).
    pub fn contains(&self, p: [f32; 3]) -> bool {
        match p.get(self.axis) {
            Some(&x) => (x - self.center).abs() <= 0.5 * self.thickness,
            None => true,
        }
    }
}

/// Title and unit of the colour bar, e.g. `"LFFS"` and `"rad/s"` (unit may be empty).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ColorBarLabel {
    pub title: String,
    pub unit: String,
    /// A line under the bar (e.g. that the spheres are drawn shrunk); empty: none.
    pub note: String,
}

/// Everything needed to draw one picture.
#[derive(Clone, Debug)]
pub struct Frame<'a> {
    pub spheres: &'a [Sphere],
    pub links: &'a [Link],
    pub box_lo: [f32; 3],
    pub box_hi: [f32; 3],
    pub camera: Camera,
    pub colormap: ColorMap,
    /// Values mapped to the colour map's ends (`range.0` → t = 0, `range.1` → t = 1).
    pub range: (f32, f32),
    pub slab: Option<Slab>,
    pub colorbar: Option<ColorBarLabel>,
    /// RGBA in 0..1, sRGB-encoded as it should appear in the picture (alpha is kept).
    pub background: [f32; 4],
    pub draw_box: bool,
}

impl Frame<'_> {
    /// Normalised colour-map coordinate of `value` (clamped to 0..1; NaN → 0).
    pub fn normalize(&self, value: f32) -> f64 {
        normalize_value(value, self.range)
    }
}

pub(crate) fn normalize_value(value: f32, range: (f32, f32)) -> f64 {
    let (lo, hi) = (range.0 as f64, range.1 as f64);
    let span = hi - lo;
    let t = if span.abs() > 0.0 && span.is_finite() {
        (value as f64 - lo) / span
    } else {
        0.5
    };
    if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) }
}

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "no graphics adapter found ({0}); install a GPU driver or, for software rendering, \
         Mesa's lavapipe Vulkan driver (`apt-get install mesa-vulkan-drivers`)"
    )]
    NoAdapter(String),
    #[error("could not create a wgpu device: {0}")]
    RequestDevice(String),
    #[error("invalid image size {0}×{1}")]
    InvalidSize(u32, u32),
    #[error("reading the rendered image back failed: {0}")]
    Readback(String),
    #[error("wgpu error: {0}")]
    Gpu(String),
    #[error("PNG encoding failed: {0}")]
    Image(#[from] image::ImageError),
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
}
