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

/// Error bars of a curve's points: ± a half-width each, or an interval [lo, hi] each (e.g. a
/// bootstrap interval, not symmetric about the estimate).
#[derive(Clone, Debug, PartialEq)]
pub enum ErrorBars {
    Symmetric(Vec<f64>),
    Interval(Vec<f64>, Vec<f64>),
}

impl ErrorBars {
    /// The bar of point `k`: its low and high end around `v` (None without a finite bar).
    pub fn ends(&self, k: usize, v: f64) -> Option<(f64, f64)> {
        let (lo, hi) = match self {
            ErrorBars::Symmetric(e) => {
                let e = *e.get(k)?;
                (v - e, v + e)
            }
            ErrorBars::Interval(lo, hi) => (*lo.get(k)?, *hi.get(k)?),
        };
        (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
    }
}

/// Half-widths, one per point.
impl FromIterator<f64> for ErrorBars {
    fn from_iter<I: IntoIterator<Item = f64>>(iter: I) -> Self {
        ErrorBars::Symmetric(iter.into_iter().collect())
    }
}

/// One curve: points with optional error bars (on y, or on x when the panel is `transposed`).
#[derive(Clone, Debug, Default)]
pub struct Curve {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub err: Option<ErrorBars>,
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
    // The ranges hold the error bars too.
    let ends = |c: &Curve, along_x: bool| -> Vec<f64> {
        let mut v = Vec::new();
        for (k, (&x, &y)) in c.x.iter().zip(&c.y).enumerate() {
            let value = if along_x { x } else { y };
            v.push(value);
            if p.transposed == along_x
                && let Some((lo, hi)) = c.err.as_ref().and_then(|e| e.ends(k, value))
            {
                v.extend([lo, hi]);
            }
        }
        v
    };
    let xr = range(p.curves.iter().flat_map(|c| ends(c, true)));
    let yr = range(p.curves.iter().flat_map(|c| ends(c, false)));
    // The legend goes under the chart, never over the data.
    let named: Vec<(usize, &str)> = p
        .curves
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.name.is_empty())
        .map(|(k, c)| (k, c.name.as_str()))
        .collect();
    let (area_w, area_h) = area.dim_in_pixel();
    // Two columns when the longest name fits in one (about 7 px a character at 13 px).
    let longest = named
        .iter()
        .map(|(_, n)| n.chars().count())
        .max()
        .unwrap_or(0) as u32;
    let legend_cols = if named.len() > 2 && 2 * (7 * longest + 40) + 100 <= area_w {
        2
    } else {
        1
    };
    let legend_rows = named.len().div_ceil(legend_cols) as u32;
    let legend_h = if named.is_empty() {
        0
    } else {
        8 + 18 * legend_rows
    };
    let (chart_area, legend_area) = area.split_vertically(area_h.saturating_sub(legend_h));
    let mut chart = ChartBuilder::on(&chart_area)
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
        if c.points {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, y)| Circle::new((x, y), 3, color.filled())),
                )
                .map_err(pe)?;
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(pe)?;
        }
        if let Some(err) = &c.err {
            let bars: Vec<PathElement<(f64, f64)>> =
                c.x.iter()
                    .zip(&c.y)
                    .enumerate()
                    .filter(|(_, (x, y))| finite(**x, **y))
                    .filter_map(|(k, (&x, &y))| {
                        let (lo, hi) = err.ends(k, if p.transposed { x } else { y })?;
                        let style = color.stroke_width(1);
                        Some(if p.transposed {
                            let cap = 0.008 * (yr.1 - yr.0);
                            vec![
                                PathElement::new(vec![(lo, y), (hi, y)], style),
                                PathElement::new(vec![(lo, y - cap), (lo, y + cap)], style),
                                PathElement::new(vec![(hi, y - cap), (hi, y + cap)], style),
                            ]
                        } else {
                            let cap = 0.008 * (xr.1 - xr.0);
                            vec![
                                PathElement::new(vec![(x, lo), (x, hi)], style),
                                PathElement::new(vec![(x - cap, lo), (x + cap, lo)], style),
                                PathElement::new(vec![(x - cap, hi), (x + cap, hi)], style),
                            ]
                        })
                    })
                    .flatten()
                    .collect();
            chart.draw_series(bars).map_err(pe)?;
        }
    }
    draw_legend(&legend_area, p, &named, legend_cols)?;
    Ok(())
}

/// The legend in its strip under the chart: a line (or a dot, for markers; with a bar when
/// the curve has error bars) and the curve's name, in `cols` columns.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
    named: &[(usize, &str)],
    cols: usize,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.dim_in_pixel();
    let col_w = (w as i32 - 100) / cols.max(1) as i32;
    let font = ("sans-serif", 13).into_font();
    for (slot, &(k, name)) in named.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let c = &p.curves[k];
        let x = 90 + (slot % cols) as i32 * col_w;
        let y = 4 + (slot / cols) as i32 * 18 + 9;
        if c.points {
            area.draw(&Circle::new((x + 9, y), 3, color.filled()))
                .map_err(pe)?;
        } else {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 18, y)],
                color.stroke_width(2),
            ))
            .map_err(pe)?;
        }
        if c.err.is_some() {
            area.draw(&PathElement::new(
                vec![(x + 9, y - 6), (x + 9, y + 6)],
                color.stroke_width(1),
            ))
            .map_err(pe)?;
        }
        area.draw(&Text::new(name.to_string(), (x + 24, y - 7), font.clone()))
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
    let t = format!("{v:.decimals$}");
    // A tick that rounds to zero reads 0, not −0.00.
    match t.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => t,
    }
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
            // Headroom above the bars for the legend in the upper right.
            .build_cartesian_2d(0.0..n as f64, lo.min(0.0)..1.3 * hi.max(1.0))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_bars_give_their_ends() {
        let s: ErrorBars = [0.1, f64::NAN].into_iter().collect();
        assert_eq!(s.ends(0, 1.0), Some((0.9, 1.1)));
        assert_eq!(s.ends(1, 1.0), None);
        assert_eq!(s.ends(2, 1.0), None);
        let i = ErrorBars::Interval(vec![-0.5], vec![0.1]);
        assert_eq!(i.ends(0, 0.0), Some((-0.5, 0.1)));
    }

    #[test]
    fn a_tick_that_rounds_to_zero_reads_zero() {
        assert_eq!(fmt_tick(-1e-9, 1.0), "0.0");
        assert_eq!(fmt_tick(-0.25, 1.0), "-0.2");
        assert_eq!(fmt_tick(-0.3, 0.5), "-0.30");
    }
}
