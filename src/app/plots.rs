//! The bottom panel's plots: wall pressure, μ_eff, mean LFFS and kinetic energy against time,
//! and the v_y and LFFS profiles across the gap, each with tick labels and units. A click
//! enlarges a plot into its own window, where its data can be saved as CSV.

use super::ExplorerApp;
use super::axes::{PlotSpec, plot_with_axes};
use crate::analysis::grain::Slab as FlowSlab;
use crate::observe::SeriesRow;
use crate::snapshot::Snapshot;
use std::path::PathBuf;

/// A plot is a few hundred pixels wide: more points than that only cost frame time.
const PLOT_POINTS: usize = 1000;

impl ExplorerApp {
    /// The six plots, with at most `max_points` points per time series (profiles whole).
    pub fn plot_specs(&mut self, max_points: usize) -> Vec<PlotSpec> {
        let vy = self.vy_profile().to_vec();
        let Some(f) = self.frame.as_ref() else {
            return Vec::new();
        };
        let rows = &f.series.rows;
        let series = |g: fn(&SeriesRow) -> f64| -> Vec<[f64; 2]> {
            rows.sampled(max_points).map(|r| [r.time, g(r)]).collect()
        };
        let marks: Vec<(String, f64)> = f
            .series
            .marks
            .iter()
            .map(|m| (m.label.clone(), m.time))
            .collect();
        let time = |title, file, y_label, column, points| PlotSpec {
            title,
            file,
            x_label: "t (s)",
            y_label,
            columns: ["t_s", column],
            points,
            marks: marks.clone(),
        };
        // Profiles: the value on x, the height on y.
        let profile = |title, file, x_label, column, pts: Vec<[f64; 2]>| PlotSpec {
            title,
            file,
            x_label,
            y_label: "z (d)",
            columns: [column, "z_d"],
            points: pts.into_iter().map(|[z, v]| [v, z]).collect(),
            marks: Vec::new(),
        };
        vec![
            time(
                "P_w (Pa)",
                "p_wall",
                "P_w (Pa)",
                "p_wall_Pa",
                series(|r| r.p_wall),
            ),
            time(
                "μ_eff",
                "mu_eff",
                "μ_eff (–)",
                "mu_eff",
                series(|r| r.mu_eff),
            ),
            time(
                "mean LFFS",
                "mean_lffs",
                "mean LFFS (–)",
                "mean_lffs",
                f.series.lffs.sampled(max_points).copied().collect(),
            ),
            time(
                "E_k (J)",
                "kinetic_energy",
                "E_k (J)",
                "kinetic_energy_J",
                series(|r| r.kinetic),
            ),
            profile(
                "z (d) vs v_y (m/s)",
                "vy_profile",
                "v_y (m/s)",
                "v_y_m_s",
                vy,
            ),
            profile(
                "z (d) vs LFFS",
                "lffs_profile",
                "LFFS (–)",
                "lffs",
                f.series.lffs_profile.clone(),
            ),
        ]
    }

    /// The bottom panel: the plots side by side; a click on one enlarges it.
    pub(super) fn plots(&mut self, ui: &mut egui::Ui) {
        if self.frame.is_none() {
            ui.label("waiting for the simulation…");
            return;
        }
        let specs = self.plot_specs(PLOT_POINTS);
        let h = (ui.available_height() - 24.0).max(60.0);
        let mut clicked = None;
        ui.columns(specs.len(), |cols| {
            for (k, spec) in specs.iter().enumerate() {
                let ui = &mut cols[k];
                ui.label(spec.title);
                let size = egui::vec2(ui.available_width(), h);
                let r = plot_with_axes(ui, ("plot", k), spec, size, 11.0).on_hover_text(
                    "click to enlarge; drag to pan, scroll to zoom, double-click to reset",
                );
                if r.clicked() {
                    clicked = Some(k);
                }
            }
        });
        if clicked.is_some() {
            self.enlarged_plot = clicked;
        }
        self.enlarged_plot_window(ui.ctx(), &specs);
    }

    /// The enlarged plot, in its own window, with its data's CSV.
    fn enlarged_plot_window(&mut self, ctx: &egui::Context, specs: &[PlotSpec]) {
        let Some(k) = self.enlarged_plot else {
            return;
        };
        let Some(spec) = specs.get(k) else {
            self.enlarged_plot = None;
            return;
        };
        let mut open = true;
        let mut save = false;
        egui::Window::new(format!("plot: {}", spec.title))
            .id(egui::Id::unique("enlarged plot"))
            .open(&mut open)
            .default_size([760.0, 460.0])
            .resizable(true)
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    ui.label(format!("{} against {}", spec.y_label, spec.x_label));
                    save = ui.button("Save CSV").clicked();
                });
                let size = egui::vec2(
                    ui.available_width().max(300.0),
                    ui.available_height().max(200.0),
                );
                plot_with_axes(ui, ("enlarged", k), spec, size, 14.0);
            });
        if save {
            let all = self.plot_specs(usize::MAX);
            if let Some(r) = all.get(k).map(|s| self.save_plot_csv(s)) {
                self.status = match r {
                    Ok(p) => format!("saved {}", p.display()),
                    Err(e) => format!("could not save the plot: {e}"),
                };
            }
        }
        if !open {
            self.enlarged_plot = None;
        }
    }

    /// Writes a plot's data to `<plots_dir>/<file>_step_<step>.csv` (atomically).
    pub fn save_plot_csv(&self, spec: &PlotSpec) -> std::io::Result<PathBuf> {
        let step = self.snapshot().map_or(0, |s| s.step);
        let path = self
            .plots_dir
            .join(format!("{}_step_{step:010}.csv", spec.file));
        let mut csv = crate::io::Csv::new(&spec.columns);
        for p in &spec.points {
            csv.row(p);
        }
        csv.write(&path)?;
        Ok(path)
    }

    /// The newest frame's v_y profile (computed once a step).
    fn vy_profile(&mut self) -> &[[f64; 2]] {
        if let Some(f) = &self.frame
            && self.vy_profile.0 != f.snapshot.step
        {
            self.vy_profile = (f.snapshot.step, vy_profile(&f.snapshot));
        }
        &self.vy_profile.1
    }
}

/// v_y against height (mean diameters above the bottom plate), one-diameter bins.
pub fn vy_profile(s: &Snapshot) -> Vec<[f64; 2]> {
    if s.n_free == 0 {
        return vec![];
    }
    let slab = FlowSlab::of(s);
    let nb = slab.bins(1.0);
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for i in 0..s.n_free {
        let b = slab.bin(s.pos[i].z, 1.0);
        sum[b] += s.vel[i].y;
        cnt[b] += 1;
    }
    (0..nb)
        .filter(|&b| cnt[b] > 0)
        .map(|b| [b as f64 + 0.5, sum[b] / cnt[b] as f64])
        .collect()
}
