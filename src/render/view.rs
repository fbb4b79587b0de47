//! From a [`Snapshot`] to what the renderer draws: per-grain colour values, force-network links,
//! colour range and colour-bar label. Used by `fivefold render` and by the explorer.
//!
//! Only what the chosen field needs is computed: the radical tessellation (through
//! [`crate::analysis::grain::cell_values`]) only for LFFS and φ_local, the contact network only
//! when links are shown.

use super::{Camera, ColorBarLabel, ColorMap, Frame, Link, Slab, Sphere};
use crate::analysis::grain::{
    Slab as FlowSlab, cell_values, grain_elastic_energy, kinetic_fluctuation,
};
use crate::snapshot::Snapshot;
use glam::{DVec3, Vec3};

/// The per-grain field the spheres are coloured by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum ColorBy {
    /// Local fraction of five-edged faces of the radical cell.
    #[default]
    Lffs,
    /// |ω|, rad/s.
    Spin,
    /// δE_k about the local mean flow, J.
    KineticFluctuation,
    /// Elastic energy of the grain's contacts (half of each), J.
    ElasticEnergy,
    /// v_y, m/s (the shear direction).
    VelocityY,
    /// φ_local = grain volume / cell volume.
    LocalPacking,
    /// 0 small, 1 large grains.
    Species,
}

impl ColorBy {
    pub const ALL: [ColorBy; 7] = [
        ColorBy::Lffs,
        ColorBy::Spin,
        ColorBy::KineticFluctuation,
        ColorBy::ElasticEnergy,
        ColorBy::VelocityY,
        ColorBy::LocalPacking,
        ColorBy::Species,
    ];

    /// Title of the colour bar.
    pub fn name(&self) -> &'static str {
        match self {
            ColorBy::Lffs => "LFFS",
            ColorBy::Spin => "|ω|",
            ColorBy::KineticFluctuation => "δE_k",
            ColorBy::ElasticEnergy => "E_el",
            ColorBy::VelocityY => "v_y",
            ColorBy::LocalPacking => "φ_local",
            ColorBy::Species => "species (small / large)",
        }
    }

    /// Printable-ASCII title (the PNG colour bar's bitmap font has no Greek letters).
    pub fn ascii_name(&self) -> &'static str {
        match self {
            ColorBy::Lffs => "LFFS",
            ColorBy::Spin => "spin |w|",
            ColorBy::KineticFluctuation => "dE_k",
            ColorBy::ElasticEnergy => "E_el",
            ColorBy::VelocityY => "v_y",
            ColorBy::LocalPacking => "phi_local",
            ColorBy::Species => "species (small/large)",
        }
    }

    pub fn unit(&self) -> &'static str {
        match self {
            ColorBy::Spin => "rad/s",
            ColorBy::KineticFluctuation | ColorBy::ElasticEnergy => "J",
            ColorBy::VelocityY => "m/s",
            ColorBy::Lffs | ColorBy::LocalPacking | ColorBy::Species => "",
        }
    }

    /// Command-line key (`--color-by`).
    pub fn key(&self) -> &'static str {
        match self {
            ColorBy::Lffs => "lffs",
            ColorBy::Spin => "spin",
            ColorBy::KineticFluctuation => "ke",
            ColorBy::ElasticEnergy => "elastic",
            ColorBy::VelocityY => "vy",
            ColorBy::LocalPacking => "phi",
            ColorBy::Species => "species",
        }
    }

    pub fn from_key(key: &str) -> Option<ColorBy> {
        Self::ALL
            .into_iter()
            .find(|c| c.key().eq_ignore_ascii_case(key))
    }

    /// Whether the field needs the radical tessellation.
    pub fn needs_tessellation(&self) -> bool {
        matches!(self, ColorBy::Lffs | ColorBy::LocalPacking)
    }
}

/// How to turn a snapshot into a picture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewOptions {
    pub color_by: ColorBy,
    pub colormap: ColorMap,
    /// Values at the colour map's ends; `None`: the 2nd and 98th percentile of the shown grains.
    pub range: Option<(f32, f32)>,
    /// Contacts with normal force above `force_threshold` × mean normal force, as thick links.
    pub show_strong: bool,
    /// The other contacts, as thin links.
    pub show_weak: bool,
    /// Strong/weak threshold in units of the mean normal force (1 = the SFN/WFN split).
    pub force_threshold: f32,
    /// Multiplies all link radii.
    pub force_width_scale: f32,
    pub slab: Option<Slab>,
    /// Draw the plates' glued spheres (grey).
    pub show_walls: bool,
    pub show_box: bool,
    /// Drawn sphere radius / true radius (below 1 opens the packing so the network shows; see
    /// [`default_sphere_scale`]).
    pub sphere_scale: f32,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            color_by: ColorBy::Lffs,
            colormap: ColorMap::Viridis,
            range: None,
            show_strong: false,
            show_weak: false,
            force_threshold: 1.0,
            force_width_scale: 1.0,
            slab: None,
            show_walls: true,
            show_box: true,
            sphere_scale: 1.0,
        }
    }
}

/// Drawn sphere radius / true radius when a force network is shown: at full size the spheres
/// hide the links between their centres.
pub const NETWORK_SPHERE_SCALE: f32 = 0.5;

/// The sphere scale to draw with unless one is asked for: [`NETWORK_SPHERE_SCALE`] when a
/// network is shown, else full size.
pub fn default_sphere_scale(show_strong: bool, show_weak: bool) -> f32 {
    if show_strong || show_weak {
        NETWORK_SPHERE_SCALE
    } else {
        1.0
    }
}

/// The colour bar's note for spheres drawn at `scale` × their radius (none at full size).
pub fn sphere_note(scale: f32) -> String {
    if scale.is_finite() && scale > 0.0 && scale < 1.0 {
        format!(
            "spheres at {} x radius",
            super::colorbar::format_tick(f64::from(scale))
        )
    } else {
        String::new()
    }
}

/// Colour of strong links: orange at the threshold, red at 4× the mean force and above.
pub const STRONG_LOW: [f32; 4] = [1.0, 0.62, 0.1, 1.0];
pub const STRONG_HIGH: [f32; 4] = [0.85, 0.05, 0.05, 1.0];
/// Colour of weak links.
pub const WEAK_COLOR: [f32; 4] = [0.55, 0.8, 1.0, 1.0];

/// What [`build_view`] produces.
#[derive(Clone, Debug, Default)]
pub struct ViewData {
    /// Grains first (in snapshot order), then the plate spheres when shown (value NaN: grey).
    pub spheres: Vec<Sphere>,
    pub links: Vec<Link>,
    pub range: (f32, f32),
    pub label: Option<ColorBarLabel>,
    /// Value of the field for every flowing grain (NaN where undefined).
    pub values: Vec<f64>,
    /// Mean normal force of the grain contacts, N, and the strong/weak threshold used.
    pub mean_force: f64,
    pub threshold: f64,
    /// Number of strong and weak contacts (whether shown or not).
    pub strong: usize,
    pub weak: usize,
    /// Box drawn around the cell: periodic x, y extent of the domain; z between the plates.
    pub box_lo: [f32; 3],
    pub box_hi: [f32; 3],
    /// A problem computing the field (e.g. the tessellation failed): values are NaN.
    pub warning: Option<String>,
}

impl ViewData {
    /// A frame of this view.
    pub fn frame(&self, opts: &ViewOptions, camera: Camera) -> Frame<'_> {
        Frame {
            spheres: &self.spheres,
            links: &self.links,
            box_lo: self.box_lo,
            box_hi: self.box_hi,
            camera,
            colormap: opts.colormap,
            range: self.range,
            slab: opts.slab,
            colorbar: self.label.clone(),
            background: [0.08, 0.08, 0.1, 1.0],
            draw_box: opts.show_box,
        }
    }

    /// The camera that shows the whole cell.
    pub fn default_camera(&self) -> Camera {
        Camera::default_for_box(self.box_lo, self.box_hi)
    }
}

/// Values of `field` for every flowing grain (0..n_free).
pub fn grain_values(s: &Snapshot, field: ColorBy) -> anyhow::Result<Vec<f64>> {
    let n = s.n_free;
    Ok(match field {
        ColorBy::Lffs => cell_values(s)?.0,
        ColorBy::LocalPacking => cell_values(s)?.1,
        ColorBy::Spin => s.omega[..n].iter().map(|w| w.length()).collect(),
        ColorBy::KineticFluctuation => kinetic_fluctuation(s, &FlowSlab::of(s), 1.0),
        ColorBy::ElasticEnergy => grain_elastic_energy(s),
        ColorBy::VelocityY => s.vel[..n].iter().map(|v| v.y).collect(),
        ColorBy::Species => s.species().into_iter().map(f64::from).collect(),
    })
}

/// `q`-quantile (0..1) of the finite values (NaN when there are none).
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (k, f) = (pos.floor() as usize, pos.fract());
    if k + 1 < v.len() {
        v[k] * (1.0 - f) + v[k + 1] * f
    } else {
        v[k]
    }
}

/// Automatic colour range of `values`: 2nd–98th percentile, widened when degenerate.
pub fn auto_range(values: &[f64]) -> (f32, f32) {
    let lo = quantile(values, 0.02);
    let hi = quantile(values, 0.98);
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi > lo {
        (lo as f32, hi as f32)
    } else {
        let pad = if lo.abs() > 0.0 { 0.05 * lo.abs() } else { 1.0 };
        ((lo - pad) as f32, (hi + pad) as f32)
    }
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn mix(a: [f32; 4], b: [f32; 4], t: f32) -> [f32; 4] {
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2, 3].map(|k| a[k] + (b[k] - a[k]) * t)
}

/// Everything the renderer needs for a snapshot under `opts`.
pub fn build_view(s: &Snapshot, opts: &ViewOptions) -> ViewData {
    build_view_with(s, opts, None)
}

/// As [`build_view`], with the colour values of the grains given (`values[i]` for grain `i`
/// of `s`; computed from `s` when `None` or of the wrong length).
pub fn build_view_with(s: &Snapshot, opts: &ViewOptions, values: Option<Vec<f64>>) -> ViewData {
    let n = s.n_free;
    let mut out = ViewData::default();
    let values = match values.filter(|v| v.len() == n) {
        Some(v) => v,
        None => match grain_values(s, opts.color_by) {
            Ok(v) => v,
            Err(e) => {
                out.warning = Some(format!("{}: {e:#}", opts.color_by.name()));
                vec![f64::NAN; n]
            }
        },
    };
    out.range = match opts.range {
        Some(r) => r,
        None if opts.color_by == ColorBy::Species => (0.0, 1.0),
        None => {
            let shown: Vec<f64> = (0..n)
                .filter(|&i| opts.slab.is_none_or(|sl| sl.contains(f32x3(s.pos[i]))))
                .map(|i| values[i])
                .collect();
            auto_range(&shown)
        }
    };
    out.spheres.reserve(s.len());
    let scale = if opts.sphere_scale > 0.0 && opts.sphere_scale.is_finite() {
        opts.sphere_scale
    } else {
        1.0
    };
    out.label = Some(ColorBarLabel {
        title: opts.color_by.ascii_name().into(),
        unit: opts.color_by.unit().into(),
        note: sphere_note(scale),
    });
    for (i, v) in values.iter().enumerate().take(n) {
        out.spheres.push(Sphere {
            center: f32x3(s.pos[i]),
            radius: scale * s.radius[i] as f32,
            value: *v as f32,
        });
    }
    if opts.show_walls {
        for i in n..s.len() {
            out.spheres.push(Sphere {
                center: f32x3(s.pos[i]),
                radius: scale * s.radius[i] as f32,
                value: f32::NAN,
            });
        }
    }
    out.values = values;

    // Box: periodic extent in x, y; in z the span of all spheres' centres (plates included).
    let d = &s.domain;
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &s.pos {
        zlo = zlo.min(p.z);
        zhi = zhi.max(p.z);
    }
    if !(zlo.is_finite() && zhi > zlo) {
        (zlo, zhi) = (d.lo.z, d.hi.z);
    }
    out.box_lo = [d.lo.x as f32, d.lo.y as f32, zlo as f32];
    out.box_hi = [d.hi.x as f32, d.hi.y as f32, zhi as f32];

    // Force network over the contacts that involve a flowing grain.
    let nf = n as u32;
    let grain_contacts = || s.contacts.iter().filter(move |c| c.i < nf || c.j < nf);
    let count = grain_contacts().count();
    out.mean_force = if count > 0 {
        grain_contacts().map(|c| c.normal_force).sum::<f64>() / count as f64
    } else {
        0.0
    };
    out.threshold = out.mean_force * opts.force_threshold.max(0.0) as f64;
    out.strong = grain_contacts()
        .filter(|c| c.normal_force > out.threshold)
        .count();
    out.weak = count - out.strong;
    if (opts.show_strong || opts.show_weak) && out.mean_force > 0.0 {
        let r_mean = s.radius[..n].iter().sum::<f64>() / n.max(1) as f64;
        let w = opts.force_width_scale.max(0.0);
        for c in grain_contacts() {
            let strong = c.normal_force > out.threshold;
            if (strong && !opts.show_strong) || (!strong && !opts.show_weak) {
                continue;
            }
            if !opts.show_walls && (c.i >= nf || c.j >= nf) {
                continue;
            }
            let rel = (c.normal_force / out.mean_force) as f32;
            let (radius, color) = if strong {
                (
                    (r_mean as f32) * w * (0.12 + 0.08 * rel.min(6.0)),
                    mix(STRONG_LOW, STRONG_HIGH, (rel - 1.0) / 3.0),
                )
            } else {
                ((r_mean as f32) * w * 0.06, WEAK_COLOR)
            };
            let (pi, pj) = (s.pos[c.i as usize], s.pos[c.j as usize]);
            let direct = (pj - pi - c.branch).length() < 1e-9 * (1.0 + c.branch.length());
            if direct {
                out.links.push(Link {
                    a: f32x3(pi),
                    b: f32x3(pj),
                    radius,
                    color,
                });
            } else {
                // Across a periodic boundary: half a link at each end.
                for (a, b) in [(pi, pi + 0.5 * c.branch), (pj, pj - 0.5 * c.branch)] {
                    out.links.push(Link {
                        a: f32x3(a),
                        b: f32x3(b),
                        radius,
                        color,
                    });
                }
            }
        }
    }
    out
}

/// World-space ray (origin, unit direction) through normalised device coordinates
/// (`ndc_x`, `ndc_y` in −1..1, y up) of a `camera` view with the given aspect ratio.
pub fn camera_ray(camera: &Camera, aspect: f32, ndc_x: f32, ndc_y: f32) -> (Vec3, Vec3) {
    let inv = camera.view_proj(aspect).inverse();
    let near = inv.project_point3(Vec3::new(ndc_x, ndc_y, 0.0));
    let far = inv.project_point3(Vec3::new(ndc_x, ndc_y, 1.0));
    (near, (far - near).normalize_or_zero())
}

/// The nearest sphere hit by the ray among those drawn (slab and wall visibility as in the
/// view): index into the snapshot.
pub fn pick(s: &Snapshot, opts: &ViewOptions, origin: Vec3, dir: Vec3) -> Option<usize> {
    let o = origin.as_dvec3();
    let d = dir.as_dvec3().normalize_or_zero();
    let last = if opts.show_walls { s.len() } else { s.n_free };
    let mut best: Option<(f64, usize)> = None;
    for i in 0..last {
        if opts.slab.is_some_and(|sl| !sl.contains(f32x3(s.pos[i]))) {
            continue;
        }
        let r = s.radius[i] * opts.sphere_scale.clamp(1e-3, 1.0) as f64;
        let oc = o - s.pos[i];
        let b = oc.dot(d);
        let c = oc.length_squared() - r * r;
        let disc = b * b - c;
        if disc < 0.0 {
            continue;
        }
        let t = -b - disc.sqrt();
        let t = if t > 0.0 { t } else { -b + disc.sqrt() };
        if t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, i));
        }
    }
    best.map(|(_, i)| i)
}

/// Parses a `--color-by` key (see [`ColorBy::key`]), naming the known ones when it is not one.
pub fn parse_color_by(s: &str) -> Result<ColorBy, String> {
    ColorBy::from_key(s).ok_or_else(|| {
        let keys: Vec<&str> = ColorBy::ALL.iter().map(|c| c.key()).collect();
        format!("unknown field `{s}`; one of: {}", keys.join(", "))
    })
}

/// A finite `f32` from a flag's text, or why not: "is not a number", "is not finite", or, for a
/// finite number that `f32` cannot hold, "is beyond the range of a picture's values (±3.4e38)".
pub fn finite_f32(s: &str) -> Result<f32, &'static str> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) if s.trim().parse::<f64>().is_ok_and(f64::is_finite) => {
            Err("is beyond the range of a picture's values (±3.4e38)")
        }
        Ok(_) => Err("is not finite"),
        Err(_) => Err("is not a number"),
    }
}

/// Parses `axis:center:thickness`, e.g. `x:0.05:0.02` (axis x, y, z or 0, 1, 2; lengths in m).
pub fn parse_slab(text: &str) -> Result<Slab, String> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() != 3 {
        return Err(format!(
            "slab `{text}`: expected axis:center:thickness, e.g. x:0.05:0.02"
        ));
    }
    let axis = match parts[0].trim().to_ascii_lowercase().as_str() {
        "x" | "0" => 0,
        "y" | "1" => 1,
        "z" | "2" => 2,
        a => return Err(format!("slab `{text}`: axis `{a}` is not x, y or z")),
    };
    let num = |s: &str, what: &str| -> Result<f32, String> {
        finite_f32(s).map_err(|why| format!("slab `{text}`: {what} `{s}` {why}"))
    };
    let center = num(parts[1], "center")?;
    let thickness = num(parts[2], "thickness")?;
    if thickness <= 0.0 {
        return Err(format!("slab `{text}`: thickness must be > 0"));
    }
    Ok(Slab {
        axis,
        center,
        thickness,
    })
}
