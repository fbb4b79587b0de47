//! The side panel's controls: run state, rates, scene and parameters, colour, force network,
//! view, then the inspector (`inspector`) below them.

use super::sim::SimCommand;
use super::{ExplorerApp, percent};
use crate::render::ColorMap;
use crate::render::view::ColorBy;
use crate::run::StageKind;
use egui::Color32;
use std::path::PathBuf;

impl ExplorerApp {
    /// The side panel, top to bottom.
    pub(super) fn controls(&mut self, ui: &mut egui::Ui) {
        self.heading(ui);
        let pending = self.run_status(ui);
        self.rates(ui);
        #[cfg(feature = "rerun")]
        self.rerun.ui(ui);
        self.scene_file(ui);
        self.parameters(ui, pending);
        ui.separator();
        self.colour(ui);
        ui.separator();
        self.force_network(ui);
        ui.separator();
        self.slab_controls(ui);
        self.view_buttons(ui);
        ui.separator();
        self.inspector_panel(ui);
    }

    fn heading(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.heading("fivefold");
            if ui
                .small_button("Hide panels")
                .on_hover_text("The view takes the whole window (H shows the panels again)")
                .clicked()
            {
                self.panels = false;
            }
        });
    }

    /// Scene and stage (with the strain target once passed), step and strain: the panel's
    /// status.
    pub fn status_line(&self) -> String {
        let Some(f) = &self.frame else {
            return "scene : starting\nstep 0   γ 0.000".into();
        };
        let stage = match (f.stage, f.past_target, f.strain_target) {
            (Some(StageKind::Shear), true, Some(t)) => {
                format!("shear, past the target γ = {t} (a headless run stops there)")
            }
            (stage, ..) => stage.map_or("finished", StageKind::name).to_string(),
        };
        format!(
            "scene {}: {stage}\nstep {}   γ {:.3}",
            f.scene_name, f.snapshot.step, f.strain
        )
    }

    /// Status, speed, and Run/Pause, Step, the resets; returns whether parameter changes wait
    /// for a reset.
    fn run_status(&mut self, ui: &mut egui::Ui) -> bool {
        let (running, sps, pending, to_state) = match &self.frame {
            Some(f) => (f.running, f.steps_per_s, f.pending_reset, f.resets_to_state),
            None => (false, 0.0, false, false),
        };
        let status = self.status_line();
        for line in status.lines() {
            ui.label(line);
        }
        ui.label(format!(
            "{sps:.0} steps/s   window {:.1} frames/s",
            self.fps.2
        ));
        self.after_change(ui);
        ui.horizontal(|ui| {
            if running {
                if ui.button("Pause").on_hover_text("space").clicked() {
                    self.send(SimCommand::Pause);
                }
            } else if ui.button("Run").on_hover_text("space").clicked() {
                self.send(SimCommand::Run);
            }
            if ui.button("Step").on_hover_text("S").clicked() {
                self.send(SimCommand::Step);
            }
            let hint = if to_state {
                "Back to the state the window opened on"
            } else {
                "Back to the scene's loose start"
            };
            if ui.button("Reset").on_hover_text(hint).clicked() {
                self.send(SimCommand::Reset);
            }
        });
        if to_state
            && ui
                .button("Reset to loose start")
                .on_hover_text("The scene built afresh: its compaction from the loose grains first")
                .clicked()
        {
            self.send(SimCommand::ResetLoose);
        }
        pending
    }

    /// After a live change of P or v_y0: settling, or the new steady state once reached.
    fn after_change(&self, ui: &mut egui::Ui) {
        let Some(f) = &self.frame else {
            return;
        };
        let Some(mark) = f.series.marks.last() else {
            return;
        };
        let text = match &f.series.steady_after_mark {
            None => format!("after {}: settling", mark.label),
            Some(s) => format!(
                "after {}: steady from γ {:.2}: P_w {:.3e} ± {:.1e} Pa, μ_eff {:.3} ± {:.3}",
                mark.label, s.strain, s.p_mean, s.p_std, s.mu_mean, s.mu_std
            ),
        };
        ui.colored_label(Color32::from_rgb(255, 190, 60), text);
    }

    /// Steps a frame, pictures a second, the CPU budget.
    fn rates(&mut self, ui: &mut egui::Ui) {
        let mut spf = self.steps_per_frame;
        if ui
            .add(
                egui::Slider::new(&mut spf, 1..=500)
                    .logarithmic(true)
                    .text("steps/frame"),
            )
            .changed()
        {
            self.steps_per_frame = spf;
            self.send(SimCommand::StepsPerFrame(spf));
        }
        ui.add(
            egui::Slider::new(&mut self.view_rate, 1.0..=60.0)
                .logarithmic(true)
                .text("pictures/s at most"),
        )
        .on_hover_text(
            "How often at most the 3-D view shows a new state while running. Each picture \
             costs CPU taken from the simulation's cores.",
        );
        ui.checkbox(
            &mut self.budget_on,
            format!("window under {} % of the CPU", percent(self.budget.share)),
        )
        .on_hover_text(
            "While the simulation runs, space the pictures so that the window (its layout, \
             its pictures and their rasterizing) takes at most this share of the machine's \
             CPU. On a software rasterizer a picture costs tens of milliseconds.",
        );
        if self.running() {
            let every = self.picture_interval();
            let cost = self.budget.cost().map_or(String::new(), |c| {
                format!(", {:.0} ms of CPU each", c * 1e3)
            });
            ui.label(format!("a picture every {every:.2} s{cost}"));
        }
    }

    fn scene_file(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.scene_path)
                    .hint_text("scene.toml")
                    .desired_width(160.0),
            );
            if ui.button("Load").clicked() && !self.scene_path.is_empty() {
                self.params.clear();
                self.send(SimCommand::Load(PathBuf::from(self.scene_path.trim())));
            }
        });
    }

    /// The scene's parameters: live ones apply at once, the others at the next reset.
    fn parameters(&mut self, ui: &mut egui::Ui, pending: bool) {
        ui.collapsing("Parameters", |ui| {
            let mut changed = vec![];
            for (p, v) in self.params.iter_mut() {
                ui.horizontal(|ui| {
                    let speed = (v.abs() * 0.01).max(1e-4);
                    let r = ui.add(egui::DragValue::new(v).speed(speed).range(0.0..=f64::MAX));
                    ui.label(if p.needs_reset() {
                        format!("{} (at reset)", p.label())
                    } else {
                        format!("{} (live)", p.label())
                    });
                    if r.changed() {
                        changed.push((*p, *v));
                    }
                });
            }
            for (p, v) in changed {
                self.send(SimCommand::SetParam(p, v));
            }
            if pending {
                ui.colored_label(Color32::YELLOW, "changes wait for a reset");
            }
        });
    }

    /// Field, colour map and range.
    fn colour(&mut self, ui: &mut egui::Ui) {
        ui.label("Colour");
        let before = self.opts.color_by;
        egui::ComboBox::from_label("colour by")
            .selected_text(format!("{} {}", before.name(), before.unit()))
            .show_ui(ui, |ui| {
                for c in ColorBy::ALL {
                    ui.selectable_value(
                        &mut self.opts.color_by,
                        c,
                        format!("{} {}", c.name(), c.unit()),
                    );
                }
            });
        if self.opts.color_by != before {
            self.auto_range = true;
        }
        egui::ComboBox::from_label("colour map")
            .selected_text(self.opts.colormap.name())
            .show_ui(ui, |ui| {
                for m in ColorMap::ALL {
                    ui.selectable_value(&mut self.opts.colormap, m, m.name());
                }
            });
        if let Some(step) = self.view_cells_step {
            ui.weak(format!(
                "{} of step {step}, the simulation's last tessellation (exact when paused)",
                self.opts.color_by.name()
            ));
        }
        self.range(ui);
    }

    fn range(&mut self, ui: &mut egui::Ui) {
        ui.checkbox(&mut self.auto_range, "automatic range (2–98 %)");
        if self.auto_range {
            return;
        }
        let (mut lo, mut hi) = self.manual_range;
        let sp = ((hi - lo).abs() * 0.005).max(1e-9);
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(&mut lo).speed(sp).prefix("lo "));
            ui.add(egui::DragValue::new(&mut hi).speed(sp).prefix("hi "));
        });
        if hi > lo {
            self.manual_range = (lo, hi);
        }
    }

    /// Strong and weak chains, sphere size, plates and box.
    fn force_network(&mut self, ui: &mut egui::Ui) {
        ui.label("Force network");
        ui.checkbox(&mut self.opts.show_strong, "strong (F_n > threshold)");
        ui.checkbox(&mut self.opts.show_weak, "weak");
        ui.add(
            egui::Slider::new(&mut self.opts.force_threshold, 0.1..=5.0)
                .text("threshold / mean F_n"),
        );
        ui.add(egui::Slider::new(&mut self.opts.force_width_scale, 0.1..=4.0).text("width"));
        if let Some((_, _, v)) = &self.view {
            ui.label(format!(
                "mean F_n {:.3e} N: {} strong, {} weak",
                v.mean_force, v.strong, v.weak
            ));
        }
        self.sync_sphere_scale();
        let size =
            ui.add(egui::Slider::new(&mut self.opts.sphere_scale, 0.2..=1.0).text("sphere size"));
        if size.changed() {
            self.sphere_auto = false;
        }
        ui.checkbox(&mut self.sphere_auto, "auto size (0.5 with a network)");
        ui.checkbox(&mut self.opts.show_walls, "plates");
        ui.checkbox(&mut self.opts.show_box, "box");
    }

    fn slab_controls(&mut self, ui: &mut egui::Ui) {
        ui.checkbox(&mut self.slab_on, "slab");
        if !self.slab_on {
            return;
        }
        let (lo, hi) = self
            .view
            .as_ref()
            .map(|(_, _, v)| (v.box_lo, v.box_hi))
            .unwrap_or(([0.0; 3], [0.1; 3]));
        ui.horizontal(|ui| {
            for (k, n) in ["x", "y", "z"].iter().enumerate() {
                ui.selectable_value(&mut self.slab.axis, k, *n);
            }
        });
        let a = self.slab.axis.min(2);
        ui.add(egui::Slider::new(&mut self.slab.center, lo[a]..=hi[a]).text("centre (m)"));
        ui.add(
            egui::Slider::new(&mut self.slab.thickness, 0.001..=(hi[a] - lo[a]).max(0.002))
                .text("thickness (m)"),
        );
    }

    /// Reset view, Save PNG, and what the view has to say.
    fn view_buttons(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if ui.button("Reset view").clicked() {
                self.reset_view();
            }
            if ui.button("Save PNG").clicked() {
                self.status = match self.save_screenshot() {
                    Ok(p) => format!("saved {}", p.display()),
                    Err(e) => format!("screenshot failed: {e:#}"),
                };
            }
        });
        if !self.status.is_empty() {
            ui.label(&self.status);
        }
        if let Some(w) = self.view.as_ref().and_then(|v| v.2.warning.clone()) {
            ui.colored_label(Color32::YELLOW, w);
        }
    }
}
