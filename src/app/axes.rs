//! A line plot with readable axes: egui_plot draws the data (zoom, pan, hover) and grid lines,
//! and the tick labels and the x-axis title are egui labels placed beside it, at the grid's
//! values, so they are legible at any size and screen readers (and UI tests) find them.

use egui::{Align, Layout, Rect, RichText, Sense, UiBuilder, Vec2, pos2, vec2};
use egui_plot::{GridInput, GridMark, Line, Plot, VLine};

/// What one plot shows.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotSpec {
    /// Heading above the plot (the quantity and its unit).
    pub title: &'static str,
    /// Stem of the CSV file the data is saved to.
    pub file: &'static str,
    /// Axis titles with units.
    pub x_label: &'static str,
    pub y_label: &'static str,
    /// CSV column names of x and y.
    pub columns: [&'static str; 2],
    /// (x, y) in plot coordinates.
    pub points: Vec<[f64; 2]>,
    /// Vertical marks at x (live parameter changes), named in their tooltips.
    pub marks: Vec<(String, f64)>,
}

/// Colour of the marks of parameter changes.
pub const MARK: egui::Color32 = egui::Color32::from_rgb(255, 190, 60);

/// A "nice" step (1, 2 or 5 × 10^k) giving at most `max_ticks` ticks over `lo..hi`.
pub fn nice_step(lo: f64, hi: f64, max_ticks: usize) -> Option<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return None;
    }
    let raw = span / max_ticks.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let count = |s: f64| ((hi / s).floor() - (lo / s).ceil()) as i64 + 1;
    [1.0, 2.0, 5.0, 10.0, 20.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&s| count(s) <= max_ticks.max(2) as i64)
}

/// Tick values (multiples of the nice step) inside `lo..=hi`, with their step.
pub fn nice_ticks(lo: f64, hi: f64, max_ticks: usize) -> (Vec<f64>, f64) {
    let Some(step) = nice_step(lo, hi, max_ticks) else {
        return (Vec::new(), 0.0);
    };
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            // −0 and 1e-17 read as 0.
            if v.abs() < step * 1e-9 { 0.0 } else { v }
        })
        .collect();
    (ticks, step)
}

/// The label of tick `v` on an axis with tick `step`: as many decimals as the step needs, in
/// exponent notation when the axis' magnitude lies outside 0.01…10⁴.
pub fn tick_label(v: f64, step: f64, axis_max: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let step_mag = step.abs().log10().floor() as i32;
    let mag = axis_max.abs().max(v.abs()).log10().floor() as i32;
    if (-2..4).contains(&mag) {
        let decimals = (-step_mag).clamp(0, 6) as usize;
        format!("{v:.decimals$}")
    } else {
        let digits = (v.abs().log10().floor() as i32 - step_mag).clamp(0, 4) as usize;
        let text = format!("{v:.digits$e}");
        match text.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => text,
        }
    }
}

/// Grid lines at the tick values.
fn spacer(max_ticks: usize) -> impl Fn(GridInput) -> Vec<GridMark> {
    move |input: GridInput| {
        let (ticks, step) = nice_ticks(input.bounds.0, input.bounds.1, max_ticks);
        ticks
            .into_iter()
            .map(|value| GridMark {
                value,
                step_size: step,
            })
            .collect()
    }
}

/// A label of `font` size in `rect`, laid out by `layout`.
fn label_in(ui: &mut egui::Ui, rect: Rect, layout: Layout, text: &str, font: f32) {
    ui.scope_builder(UiBuilder::new().max_rect(rect).layout(layout), |ui| {
        ui.add(egui::Label::new(RichText::new(text).size(font)).extend());
    });
}

/// Draws `spec` into a `size` rectangle: the plot, the tick labels of both axes and the x-axis
/// title (the y axis' title is the caller's heading). Returns the plot's response (clicks on
/// the plot area).
pub fn plot_with_axes(
    ui: &mut egui::Ui,
    id: impl egui::AsIdSalt,
    spec: &PlotSpec,
    size: Vec2,
    font: f32,
) -> egui::Response {
    let (rect, _) = ui.allocate_exact_size(size, Sense::hover());
    let row = font + 4.0;
    let y_width = 4.0 * font + 6.0;
    let plot_rect = Rect::from_min_max(
        pos2(rect.min.x + y_width, rect.min.y + 0.5 * row),
        pos2(rect.max.x - 0.5 * font, rect.max.y - 2.0 * row),
    );
    if plot_rect.width() < 20.0 || plot_rect.height() < 20.0 {
        return ui.interact(rect, ui.scope_id().with("too small"), Sense::hover());
    }
    let nx = ((plot_rect.width() / (4.5 * font)) as usize).clamp(3, 10);
    let ny = ((plot_rect.height() / (2.2 * font)) as usize).clamp(3, 10);
    let shown = ui
        .scope_builder(UiBuilder::new().max_rect(plot_rect), |ui| {
            Plot::new(id)
                .width(plot_rect.width())
                .height(plot_rect.height())
                .show_axes(false)
                .x_grid_spacer(spacer(nx))
                .y_grid_spacer(spacer(ny))
                .show(ui, |p| {
                    p.line(Line::new(spec.title, spec.points.clone()));
                    for (name, x) in &spec.marks {
                        p.vline(VLine::new(name.clone(), *x).color(MARK));
                    }
                })
        })
        .inner;
    let t = &shown.transform;
    let (lo, hi) = (t.bounds().min(), t.bounds().max());
    let frame = *t.frame();
    let (xt, xs) = nice_ticks(lo[0], hi[0], nx);
    let x_max = lo[0].abs().max(hi[0].abs());
    for v in xt {
        let x = t.position_from_point_x(v);
        let r = Rect::from_center_size(
            pos2(x, frame.max.y + 0.5 * row + 1.0),
            vec2(5.0 * font, row),
        );
        label_in(
            ui,
            r,
            Layout::top_down(Align::Center),
            &tick_label(v, xs, x_max),
            font,
        );
    }
    let (yt, ys) = nice_ticks(lo[1], hi[1], ny);
    let y_max = lo[1].abs().max(hi[1].abs());
    for v in yt {
        let y = t.position_from_point_y(v);
        let r = Rect::from_min_max(
            pos2(rect.min.x, y - 0.5 * row),
            pos2(frame.min.x - 3.0, y + 0.5 * row),
        );
        label_in(
            ui,
            r,
            Layout::right_to_left(Align::Center),
            &tick_label(v, ys, y_max),
            font,
        );
    }
    let title = Rect::from_min_max(
        pos2(frame.min.x, frame.max.y + row),
        pos2(frame.max.x, frame.max.y + 2.0 * row),
    );
    label_in(
        ui,
        title,
        Layout::top_down(Align::Center),
        spec.x_label,
        font,
    );
    let name = format!("plot of {} against {}", spec.y_label, spec.x_label);
    shown
        .response
        .widget_info(|| egui::WidgetInfo::labeled(egui::Role::Figure, true, &name));
    shown.response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        let (t, s) = nice_ticks(0.013, 0.587, 5);
        assert_eq!(s, 0.1);
        assert_eq!(t.len(), 5);
        assert!((t[0] - 0.1).abs() < 1e-12 && (t[4] - 0.5).abs() < 1e-12);
        let (t, s) = nice_ticks(9_100.0, 10_900.0, 4);
        assert_eq!(s, 500.0);
        assert_eq!(t, vec![9_500.0, 10_000.0, 10_500.0]);
        let (t, _) = nice_ticks(-1.0, 1.0, 3);
        assert_eq!(t, vec![-1.0, 0.0, 1.0]);
        assert!(nice_ticks(1.0, 1.0, 4).0.is_empty());
        assert!(nice_ticks(0.0, f64::NAN, 4).0.is_empty());
        for n in 2..10 {
            assert!(nice_ticks(0.0, 7.3, n).0.len() <= n);
        }
    }

    #[test]
    fn tick_labels_carry_the_digits_the_step_needs() {
        assert_eq!(tick_label(0.2, 0.1, 0.6), "0.2");
        assert_eq!(tick_label(0.25, 0.05, 0.6), "0.25");
        assert_eq!(tick_label(3.0, 1.0, 5.0), "3");
        assert_eq!(tick_label(0.0, 0.1, 1.0), "0");
        assert_eq!(tick_label(10_500.0, 500.0, 10_900.0), "1.05e4");
        assert_eq!(tick_label(10_000.0, 500.0, 10_900.0), "1e4");
        assert_eq!(tick_label(9_500.0, 500.0, 10_900.0), "9.5e3");
        assert_eq!(tick_label(2e-5, 1e-5, 5e-5), "2e-5");
        assert_eq!(tick_label(-1.5e-3, 5e-4, 2e-3), "-1.5e-3");
    }
}
