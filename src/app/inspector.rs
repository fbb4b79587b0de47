//! The inspector: the grain (or plate sphere) picked in the view, its state, its fields from
//! the tessellation and its contacts.

use super::ExplorerApp;
use crate::analysis::grain::{FieldOptions, GrainFields, grain_fields};
use crate::render::view::{camera_ray, pick};
use crate::snapshot::Snapshot;

impl ExplorerApp {
    /// Index of the picked sphere in the shown snapshot.
    pub fn picked_index(&self) -> Option<usize> {
        let (id, s) = (self.picked?, self.shown.as_ref()?);
        s.ids.iter().position(|&x| x == id)
    }

    /// Picks the sphere under normalised device coordinates of the 3-D view.
    pub fn pick_at(&mut self, ndc: (f32, f32), aspect: f32) -> Option<usize> {
        let s = self.shown.clone()?;
        let (o, d) = camera_ray(&self.camera, aspect, ndc.0, ndc.1);
        let k = pick(&s, &self.effective_options(), o, d);
        self.picked = k.map(|k| s.ids[k]);
        k
    }

    /// Inspector lines of the picked sphere.
    pub fn inspector(&mut self) -> Vec<(String, String)> {
        let (Some(i), Some(s)) = (self.picked_index(), self.shown.clone()) else {
            return vec![];
        };
        let s = &s;
        if i >= s.len() {
            return vec![];
        }
        if i < s.n_free
            && self
                .picked_fields
                .as_ref()
                .is_none_or(|(st, _)| *st != s.step)
            && let Ok(g) = grain_fields(s, &FieldOptions::default())
        {
            self.picked_fields = Some((s.step, g));
        }
        let fields = self
            .picked_fields
            .as_ref()
            .filter(|(st, _)| *st == s.step)
            .map(|(_, g)| g);
        inspector_lines(s, i, fields)
    }

    /// The inspector's part of the side panel.
    pub(super) fn inspector_panel(&mut self, ui: &mut egui::Ui) {
        ui.label("Inspector (click a grain)");
        let lines = self.inspector();
        if lines.is_empty() {
            ui.weak("nothing picked");
        }
        egui::Grid::new("inspector").striped(true).show(ui, |ui| {
            for (k, v) in lines {
                ui.label(k);
                ui.monospace(v);
                ui.end_row();
            }
        });
    }
}

fn v3(v: glam::DVec3) -> String {
    format!("({:+.4e}, {:+.4e}, {:+.4e})", v.x, v.y, v.z)
}

/// What the inspector shows for sphere `i` (grain fields when given).
pub fn inspector_lines(
    s: &Snapshot,
    i: usize,
    fields: Option<&GrainFields>,
) -> Vec<(String, String)> {
    let mut out = vec![];
    let kind = if i < s.n_free {
        "grain".to_string()
    } else {
        format!("plate sphere (plate {})", s.body[i])
    };
    out.push(("id".into(), format!("{} ({kind})", s.ids[i])));
    out.push(("radius".into(), format!("{:.4e} m", s.radius[i])));
    out.push(("position".into(), v3(s.pos[i])));
    out.push(("velocity".into(), v3(s.vel[i])));
    out.push(("ω".into(), v3(s.omega[i])));
    if i < s.n_free {
        out.push(energies(s, i));
    }
    if let Some(g) = fields
        && i < g.len()
    {
        field_lines(&mut out, g, i);
    }
    contact_lines(&mut out, s, i);
    out
}

/// Translational and rotational kinetic energy of grain `i`.
fn energies(s: &Snapshot, i: usize) -> (String, String) {
    let m = s.mass[i];
    let inertia = 0.4 * m * s.radius[i] * s.radius[i];
    (
        "E_k trans / rot".into(),
        format!(
            "{:.3e} / {:.3e} J",
            0.5 * m * s.vel[i].length_squared(),
            0.5 * inertia * s.omega[i].length_squared()
        ),
    )
}

fn field_lines(out: &mut Vec<(String, String)>, g: &GrainFields, i: usize) {
    let vi = g.voronoi[i];
    out.push(("LFFS".into(), format!("{:.3}", g.lffs[i])));
    out.push((
        "Voronoi index".into(),
        format!("<{},{},{},{}>", vi[0], vi[1], vi[2], vi[3]),
    ));
    out.push(("φ_local".into(), format!("{:.3}", g.phi[i])));
    out.push(("δE_k".into(), format!("{:.3e} J", g.dek[i])));
    out.push(("E_el".into(), format!("{:.3e} J", g.elastic[i])));
    out.push(("shear rate".into(), format!("{:.3} 1/s", g.shear_rate[i])));
}

/// The count of sphere `i`'s contacts, then one line each.
fn contact_lines(out: &mut Vec<(String, String)>, s: &Snapshot, i: usize) {
    let contacts: Vec<_> = s
        .contacts
        .iter()
        .filter(|c| c.i as usize == i || c.j as usize == i)
        .collect();
    out.push(("contacts".into(), contacts.len().to_string()));
    for c in contacts {
        let other = if c.i as usize == i { c.j } else { c.i } as usize;
        out.push((
            format!("  with {}", s.ids[other]),
            format!(
                "F_n {:.3e} N, |F| {:.3e} N, E {:.2e} J",
                c.normal_force,
                c.force.length(),
                c.elastic_energy
            ),
        ));
    }
}
