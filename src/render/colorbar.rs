//! CPU-drawn colour bar (gradient strip + title + 5 tick labels + an optional note below).

use image::{Rgba, RgbaImage};

use super::font::{GLYPH_H, draw_text, text_width};
use super::{ColorBarLabel, ColorMap};

/// Where the colour bar goes in a `width`×`height` image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ColorBarLayout {
    /// Gradient strip, half-open pixel rectangle `[x0, x1) × [y0, y1)`; row `y0` is the top (t = 1).
    pub x0: u32,
    pub x1: u32,
    pub y0: u32,
    pub y1: u32,
    /// Integer font scale.
    pub scale: u32,
}

impl ColorBarLayout {
    /// Colour-map coordinate of strip row `y` (1 at the top row, 0 at the bottom row).
    pub fn t_at_row(&self, y: u32) -> f64 {
        let span = (self.y1 - 1 - self.y0).max(1) as f64;
        ((self.y1 - 1).saturating_sub(y) as f64 / span).clamp(0.0, 1.0)
    }

    /// Row of colour-map coordinate `t`.
    pub fn row_at_t(&self, t: f64) -> u32 {
        let span = (self.y1 - 1 - self.y0) as f64;
        (self.y1 - 1) - (t.clamp(0.0, 1.0) * span).round() as u32
    }
}

/// Widest tick label the layout reserves room for.
const LABEL_RESERVE: &str = "-8.88e-88";

/// Layout of the colour bar for an image size (None if the image is too small).
pub fn colorbar_layout(width: u32, height: u32) -> Option<ColorBarLayout> {
    let scale = ((height as f32 / 360.0).round() as u32).clamp(1, 4);
    let strip_w = (width / 55).clamp(8, 40);
    let tick = 4 * scale;
    let reserve = text_width(LABEL_RESERVE, scale) + tick + 3 * scale + 6 * scale;
    let x1 = width.checked_sub(reserve)?;
    let x0 = x1.checked_sub(strip_w)?;
    let y0 = (height as f32 * 0.16).round() as u32;
    let y1 = (height as f32 * 0.86).round() as u32;
    if x0 < width / 3 || y1 < y0 + 8 {
        return None;
    }
    Some(ColorBarLayout {
        x0,
        x1,
        y0,
        y1,
        scale,
    })
}

/// Compact tick label: up to 3 significant digits, exponent notation outside 0.01..1e4.
pub fn format_tick(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-2..1e4).contains(&a) {
        let mag = a.log10().floor() as i32;
        let digits = (2 - mag).clamp(0, 4) as usize;
        let s = format!("{v:.digits$}");
        let s = trim_zeros(&s);
        if s == "-0" { "0".into() } else { s }
    } else {
        let mut e = a.log10().floor() as i32;
        let mut m = v / 10f64.powi(e);
        if (m.abs() * 10.0).round() >= 100.0 {
            e += 1;
            m = v / 10f64.powi(e);
        }
        format!("{}e{e}", trim_zeros(&format!("{m:.1}")))
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

fn blend(img: &mut RgbaImage, x: u32, y: u32, c: [u8; 3], a: f32) {
    let p = img.get_pixel_mut(x, y);
    for (ch, &ck) in p.0.iter_mut().zip(c.iter()) {
        *ch = (*ch as f32 * (1.0 - a) + ck as f32 * a).round() as u8;
    }
}

fn fill(img: &mut RgbaImage, x0: u32, y0: u32, x1: u32, y1: u32, c: [u8; 4]) {
    for y in y0..y1.min(img.height()) {
        for x in x0..x1.min(img.width()) {
            img.put_pixel(x, y, Rgba(c));
        }
    }
}

/// Draw the colour bar for `colormap` over `range` into `img` (background colour is used to
/// pick a legible text colour and for a translucent panel behind the bar).
pub fn draw_colorbar(
    img: &mut RgbaImage,
    colormap: ColorMap,
    range: (f32, f32),
    label: &ColorBarLabel,
    background: [f32; 4],
) {
    let Some(l) = colorbar_layout(img.width(), img.height()) else {
        return;
    };
    let s = l.scale;
    let bg = [0, 1, 2].map(|k| (background[k].clamp(0.0, 1.0) * 255.0).round() as u8);
    let lum = 0.2126 * bg[0] as f32 + 0.7152 * bg[1] as f32 + 0.0722 * bg[2] as f32;
    let fg: [u8; 4] = if lum > 140.0 {
        [0, 0, 0, 255]
    } else {
        [255, 255, 255, 255]
    };

    let title = match (label.title.is_empty(), label.unit.is_empty()) {
        (_, true) => label.title.clone(),
        (true, false) => format!("({})", label.unit),
        (false, false) => format!("{} ({})", label.title, label.unit),
    };
    let tw = text_width(&title, s);
    let title_y = l.y0.saturating_sub(GLYPH_H * s + 8 * s);

    // Translucent panel so labels stay legible over the scene.
    let strip_c = (l.x0 + l.x1) as i64 / 2;
    let title_x = (strip_c - tw as i64 / 2).clamp(2, (img.width() as i64 - tw as i64 - 2).max(2));
    let px0 = (l.x0 as i64 - 6 * s as i64)
        .min(title_x - 3 * s as i64)
        .max(0) as u32;
    let py0 = title_y.saturating_sub(4 * s);
    let note_w = text_width(&label.note, s);
    let note_y = l.y1 + 5 * s + GLYPH_H * s;
    let note_x =
        (strip_c - note_w as i64 / 2).clamp(2, (img.width() as i64 - note_w as i64 - 2).max(2));
    let px0 = if label.note.is_empty() {
        px0
    } else {
        px0.min((note_x - 3 * s as i64).max(0) as u32)
    };
    let py1 = if label.note.is_empty() {
        l.y1 + 5 * s + GLYPH_H * s / 2
    } else {
        note_y + GLYPH_H * s + 4 * s
    }
    .min(img.height());
    for y in py0..py1 {
        for x in px0..img.width() {
            blend(img, x, y, bg, 0.7);
        }
    }

    // Border (1 px outside the strip), then the gradient rows.
    fill(img, l.x0 - 1, l.y0 - 1, l.x1 + 1, l.y0, fg);
    fill(img, l.x0 - 1, l.y1, l.x1 + 1, l.y1 + 1, fg);
    fill(img, l.x0 - 1, l.y0, l.x0, l.y1, fg);
    fill(img, l.x1, l.y0, l.x1 + 1, l.y1, fg);
    for y in l.y0..l.y1 {
        let c = colormap.sample(l.t_at_row(y));
        fill(img, l.x0, y, l.x1, y + 1, [c[0], c[1], c[2], 255]);
    }

    draw_text(img, title_x as i32, title_y as i32, &title, s, fg);
    if !label.note.is_empty() {
        draw_text(img, note_x as i32, note_y as i32, &label.note, s, fg);
    }

    let (lo, hi) = (range.0 as f64, range.1 as f64);
    for i in 0..5 {
        let t = i as f64 / 4.0;
        let y = l.row_at_t(t);
        fill(
            img,
            l.x1 + 1,
            y.saturating_sub(s / 2),
            l.x1 + 1 + 4 * s,
            y + s.div_ceil(2),
            fg,
        );
        let text = format_tick(lo + t * (hi - lo));
        let ty = y as i32 - (GLYPH_H * s / 2) as i32;
        draw_text(img, (l.x1 + 1 + 4 * s + 3 * s) as i32, ty, &text, s, fg);
    }
}
