//! PNG figures with plotters (bitmap backend, ab_glyph text).
//!
//! Text uses DejaVu Sans (assets/fonts/DejaVuSans.ttf, from Debian's fonts-dejavu-core; the
//! DejaVu fonts are free software under the Bitstream Vera / Arev licence, which allows
//! embedding and redistribution), registered once as "sans-serif".

use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn ensure_font() -> anyhow::Result<()> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    anyhow::ensure!(ok, "cannot register the embedded font");
    Ok(())
}

fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting: {e:?}")
}

pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// One curve: points with optional symmetric error bars (on y, or on x when the panel is
/// `transposed`).
#[derive(Clone, Debug, Default)]
pub struct Curve {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub err: Option<Vec<f64>>,
    /// Draw markers (and no line).
    pub points: bool,
}

#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub curves: Vec<Curve>,
    /// Error bars run along x (profiles: value on x, height on y).
    pub transposed: bool,
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-300 + 1e-12 * lo.abs().max(hi.abs()) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn finite(x: f64, y: f64) -> bool {
    x.is_finite() && y.is_finite()
}

/// Writes `panels` on a grid of `cols` columns to `path` (atomically: drawn to a temporary
/// file, then renamed).
pub fn panels(path: &Path, title: &str, panels: &[Panel], cols: usize) -> anyhow::Result<()> {
    ensure_font()?;
    let cols = cols.max(1).min(panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let (w, h) = (520 * cols as u32, 420 * rows as u32 + 40);
    let tmp = tmp_png(path);
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let root = root
            .titled(title, ("sans-serif", 24).into_font())
            .map_err(pe)?;
        let areas = root.split_evenly((rows, cols));
        for (p, area) in panels.iter().zip(areas) {
            draw_panel(&area, p)?;
        }
        root.present().map_err(pe)?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

fn tmp_png(path: &Path) -> std::path::PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{stem}.tmp.png"))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let xs = p.curves.iter().flat_map(|c| {
        let e = c.err.clone().unwrap_or_default();
        c.x.iter()
            .enumerate()
            .flat_map(move |(k, &x)| {
                let d = if p.transposed {
                    e.get(k).copied().unwrap_or(0.0)
                } else {
                    0.0
                };
                let d = if d.is_finite() { d } else { 0.0 };
                [x - d, x + d]
            })
            .collect::<Vec<_>>()
    });
    let xr = range(xs);
    let ys = p.curves.iter().flat_map(|c| {
        let e = c.err.clone().unwrap_or_default();
        c.y.iter()
            .enumerate()
            .flat_map(move |(k, &y)| {
                let d = if p.transposed {
                    0.0
                } else {
                    e.get(k).copied().unwrap_or(0.0)
                };
                let d = if d.is_finite() { d } else { 0.0 };
                [y - d, y + d]
            })
            .collect::<Vec<_>>()
    });
    let yr = range(ys);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18).into_font())
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(78)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", 13).into_font())
        .axis_desc_style(("sans-serif", 15).into_font())
        .x_label_formatter(&|v| fmt_tick(*v, xr.1 - xr.0))
        .y_label_formatter(&|v| fmt_tick(*v, yr.1 - yr.0))
        .draw()
        .map_err(pe)?;
    for (k, c) in p.curves.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let pts: Vec<(f64, f64)> =
            c.x.iter()
                .zip(&c.y)
                .filter(|(x, y)| finite(**x, **y))
                .map(|(x, y)| (*x, *y))
                .collect();
        let series = if c.points {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, y)| Circle::new((x, y), 3, color.filled())),
                )
                .map_err(pe)?
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(pe)?
        };
        if !c.name.is_empty() {
            series.label(c.name.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
        if let Some(err) = &c.err {
            let bars: Vec<PathElement<(f64, f64)>> =
                c.x.iter()
                    .zip(&c.y)
                    .zip(err)
                    .filter(|((x, y), e)| finite(**x, **y) && e.is_finite())
                    .flat_map(|((&x, &y), &e)| {
                        let style = color.stroke_width(1);
                        if p.transposed {
                            let cap = 0.008 * (yr.1 - yr.0);
                            vec![
                                PathElement::new(vec![(x - e, y), (x + e, y)], style),
                                PathElement::new(vec![(x - e, y - cap), (x - e, y + cap)], style),
                                PathElement::new(vec![(x + e, y - cap), (x + e, y + cap)], style),
                            ]
                        } else {
                            let cap = 0.008 * (xr.1 - xr.0);
                            vec![
                                PathElement::new(vec![(x, y - e), (x, y + e)], style),
                                PathElement::new(vec![(x - cap, y - e), (x + cap, y - e)], style),
                                PathElement::new(vec![(x - cap, y + e), (x + cap, y + e)], style),
                            ]
                        }
                    })
                    .collect();
            chart.draw_series(bars).map_err(pe)?;
        }
    }
    if p.curves.iter().any(|c| !c.name.is_empty()) {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 13).into_font())
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(pe)?;
    }
    Ok(())
}

/// Tick label with as many digits as the axis span needs.
fn fmt_tick(v: f64, span: f64) -> String {
    let a = v.abs().max(span.abs());
    if v == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) || (span > 0.0 && span < 1e-4 * v.abs()) {
        // Scientific, with enough mantissa digits to tell neighbouring ticks apart.
        let digits = if span > 0.0 && v != 0.0 {
            ((v.abs() / span).log10().ceil() as i64 + 1).clamp(2, 8) as usize
        } else {
            2
        };
        return format!("{v:.digits$e}");
    }
    let decimals = if span > 0.0 {
        (1 - span.log10().floor() as i64).clamp(0, 8) as usize
    } else {
        2
    };
    format!("{v:.decimals$}")
}

/// Grouped bar chart: one group per category, one bar per series within it; values in [0, 1]
/// (shares) or any range.
pub fn bars(
    path: &Path,
    title: &str,
    y_label: &str,
    categories: &[&str],
    series: &[(&str, Vec<f64>)],
) -> anyhow::Result<()> {
    ensure_font()?;
    let tmp = tmp_png(path);
    {
        let root = BitMapBackend::new(&tmp, (900, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let vals = series.iter().flat_map(|s| s.1.iter().copied());
        let (lo, hi) = range(vals.chain([0.0]));
        let n = categories.len().max(1);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22).into_font())
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n as f64, lo.min(0.0)..hi.max(1.0))
            .map_err(pe)?;
        let cats: Vec<String> = categories.iter().map(|s| s.to_string()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n * 2 + 1)
            .x_label_formatter(&|v| {
                let k = v.floor() as usize;
                if (v - k as f64 - 0.5).abs() < 0.26 && k < cats.len() {
                    cats[k].clone()
                } else {
                    String::new()
                }
            })
            .y_desc(y_label)
            .x_desc("quantity")
            .label_style(("sans-serif", 14).into_font())
            .axis_desc_style(("sans-serif", 15).into_font())
            .draw()
            .map_err(pe)?;
        let m = series.len().max(1) as f64;
        for (si, (name, v)) in series.iter().enumerate() {
            let color = PALETTE[si % PALETTE.len()];
            let w = 0.8 / m;
            chart
                .draw_series(
                    v.iter()
                        .enumerate()
                        .filter(|(_, y)| y.is_finite())
                        .map(|(k, &y)| {
                            let x0 = k as f64 + 0.1 + si as f64 * w;
                            Rectangle::new([(x0, 0.0), (x0 + w * 0.95, y)], color.filled())
                        }),
                )
                .map_err(pe)?
                .label(*name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 14).into_font())
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(pe)?;
        root.present().map_err(pe)?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}
