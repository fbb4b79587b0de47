//! The bottom panel's plots: wall pressure, μ_eff, mean LFFS and kinetic energy against time,
//! and the v_y and LFFS profiles across the gap.

use super::ExplorerApp;
use crate::analysis::grain::Slab as FlowSlab;
use crate::observe::SeriesRow;
use crate::snapshot::Snapshot;
use egui_plot::{Line, Plot, VLine};

/// The colour of the marks of parameter changes on the time plots.
const MARK: egui::Color32 = egui::Color32::from_rgb(255, 190, 60);

/// A plot is a few hundred pixels wide: more points than that only cost frame time.
const PLOT_POINTS: usize = 1000;

impl ExplorerApp {
    pub(super) fn plots(&mut self, ui: &mut egui::Ui) {
        let Some(f) = self.frame.clone() else {
            ui.label("waiting for the simulation…");
            return;
        };
        let rows = &f.series.rows;
        let series = |g: fn(&SeriesRow) -> f64| -> Vec<[f64; 2]> {
            rows.sampled(PLOT_POINTS).map(|r| [r.time, g(r)]).collect()
        };
        let vy = self.vy_profile().to_vec();
        let h = (ui.available_height() - 24.0).max(60.0);
        let panels: Vec<(&str, &str, Vec<[f64; 2]>)> = vec![
            ("P_w (Pa)", "t (s)", series(|r| r.p_wall)),
            ("μ_eff", "t (s)", series(|r| r.mu_eff)),
            (
                "mean LFFS",
                "t (s)",
                f.series.lffs.sampled(PLOT_POINTS).copied().collect(),
            ),
            ("E_k (J)", "t (s)", series(|r| r.kinetic)),
            ("z (d) vs v_y (m/s)", "v_y", vy),
            ("z (d) vs LFFS", "LFFS", f.series.lffs_profile.clone()),
        ];
        ui.columns(panels.len(), |cols| {
            for (k, (title, xl, pts)) in panels.into_iter().enumerate() {
                let ui = &mut cols[k];
                ui.label(title);
                let pts = if k >= 4 {
                    // Profiles: value on x, height on y.
                    pts.into_iter().map(|[z, v]| [v, z]).collect()
                } else {
                    pts
                };
                let marks = if k < 4 { &f.series.marks[..] } else { &[] };
                Plot::new(("plot", k))
                    .height(h)
                    .x_axis_label(xl)
                    .show(ui, |p| {
                        p.line(Line::new(title, pts));
                        // Live parameter changes: a line at the moment, named in its tooltip.
                        for m in marks {
                            p.vline(VLine::new(m.label.clone(), m.time).color(MARK));
                        }
                    });
            }
        });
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
