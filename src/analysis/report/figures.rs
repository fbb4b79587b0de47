//! The report's PNG figures: profiles, dynamics by LFFS bin, the time series against strain,
//! g(r), the coordination distribution, the force networks' shares and the fabric.

use super::{DYNAMIC_FIELDS, Report};
use crate::analysis::network::NetworkStats;
use crate::analysis::plot::{self, Curve, Panel};
use crate::analysis::series::SnapshotRow;
use crate::observe::{SeriesRow, StageKind};
use std::path::PathBuf;

/// Writes every figure; `put` names each file (and lists it).
pub(super) fn write_all(
    r: &Report,
    series: Option<&[SeriesRow]>,
    put: &mut impl FnMut(&str) -> PathBuf,
) -> anyhow::Result<()> {
    plot::panels(
        &put("profiles.png"),
        "Profiles across the gap (steady snapshots)",
        &profile_panels(r),
        4,
    )?;
    plot::panels(
        &put("lffs_bins.png"),
        "Dynamics conditioned on LFFS (bulk, steady)",
        &lffs_bin_panels(r),
        2,
    )?;
    plot::panels(
        &put("timeseries.png"),
        "Against shear strain",
        &TimeSeries::new(r, series).panels(),
        4,
    )?;
    structure_figures(r, put)?;
    network_figures(r, put)
}

/// Value on x, height on y, ± sd.
fn profile_panels(r: &Report) -> Vec<Panel> {
    r.profile
        .fields
        .iter()
        .map(|(f, m)| Panel {
            title: format!("{} profile", f.label),
            x_label: format!("{} ({})", f.label, f.unit),
            y_label: "z / d".into(),
            curves: vec![Curve {
                name: "mean ± sd".into(),
                x: m.iter().map(|m| m.mean).collect(),
                y: r.profile.z.clone(),
                err: Some(m.iter().map(|m| m.sd).collect()),
                points: false,
            }],
            transposed: true,
        })
        .collect()
}

fn lffs_bin_panels(r: &Report) -> Vec<Panel> {
    let x: Vec<f64> = r.lffs_bins.iter().map(|b| b.lffs.mean).collect();
    DYNAMIC_FIELDS
        .iter()
        .enumerate()
        .map(|(k, f)| Panel {
            title: format!("{} by LFFS quantile", f.label),
            x_label: "LFFS, bin mean (1)".into(),
            y_label: format!("{} ({})", f.label, f.unit),
            curves: vec![Curve {
                name: "bin mean ± s.e.".into(),
                x: x.clone(),
                y: r.lffs_bins.iter().map(|b| b.fields[k].1.mean).collect(),
                err: Some(r.lffs_bins.iter().map(|b| b.fields[k].1.sem).collect()),
                points: true,
            }],
            transposed: false,
        })
        .collect()
}

/// Curves against shear strain: the snapshots' rows, and the run's shearing rows when known.
struct TimeSeries<'a> {
    rows: &'a [SnapshotRow],
    strain: Vec<f64>,
    shear_rows: Vec<&'a SeriesRow>,
}

impl<'a> TimeSeries<'a> {
    fn new(r: &'a Report, series: Option<&'a [SeriesRow]>) -> Self {
        TimeSeries {
            rows: &r.rows,
            strain: r.rows.iter().map(|w| w.strain).collect(),
            shear_rows: series
                .map(|s| s.iter().filter(|w| w.stage == StageKind::Shear).collect())
                .unwrap_or_default(),
        }
    }

    fn curve(&self, name: &str, f: &dyn Fn(&SnapshotRow) -> f64) -> Curve {
        Curve {
            name: name.into(),
            x: self.strain.clone(),
            y: self.rows.iter().map(f).collect(),
            err: None,
            points: self.rows.len() < 3,
        }
    }

    /// `curves` and, when the run's series has shearing rows, its curve of `f`.
    fn with_run(
        &self,
        mut curves: Vec<Curve>,
        name: &str,
        f: &dyn Fn(&SeriesRow) -> f64,
    ) -> Vec<Curve> {
        let run = Curve {
            name: name.into(),
            x: self.shear_rows.iter().map(|w| w.strain).collect(),
            y: self.shear_rows.iter().map(|w| f(w)).collect(),
            err: None,
            points: false,
        };
        if !run.x.is_empty() {
            curves.push(run);
        }
        curves
    }

    fn panel(title: &str, y: &str, curves: Vec<Curve>) -> Panel {
        Panel {
            title: title.into(),
            x_label: "shear strain γ (1)".into(),
            y_label: y.into(),
            curves,
            transposed: false,
        }
    }

    fn panels(&self) -> Vec<Panel> {
        let mut panels = self.structure_panels();
        panels.extend(self.mechanics_panels());
        panels
    }

    fn structure_panels(&self) -> Vec<Panel> {
        vec![
            Self::panel(
                "LFFS",
                "LFFS (1)",
                vec![
                    self.curve("mean", &|w| w.lffs_mean),
                    self.curve("spatial sd", &|w| w.lffs_sd),
                ],
            ),
            Self::panel(
                "Packing fraction",
                "φ (1)",
                self.with_run(
                    vec![
                        self.curve("local mean", &|w| w.phi_local_mean),
                        self.curve("global", &|w| w.phi_global),
                    ],
                    "run series",
                    &|w| w.phi,
                ),
            ),
            Self::panel(
                "Coordination",
                "Z (1)",
                self.with_run(
                    vec![self.curve("bulk mean", &|w| w.coordination)],
                    "run series",
                    &|w| w.coordination,
                ),
            ),
            Self::panel(
                "Pentagonal faces",
                "share of faces (1)",
                vec![self.curve("n5 / faces", &|w| w.pentagon_share)],
            ),
        ]
    }

    fn mechanics_panels(&self) -> Vec<Panel> {
        vec![
            Self::panel(
                "Wall pressure",
                "P_w (Pa)",
                self.with_run(
                    vec![self.curve("snapshots", &|w| w.p_wall)],
                    "run series",
                    &|w| w.p_wall,
                ),
            ),
            Self::panel(
                "Friction",
                "μ_eff (1)",
                self.with_run(
                    vec![self.curve("snapshots", &|w| w.mu_eff)],
                    "run series",
                    &|w| w.mu_eff,
                ),
            ),
            Self::panel(
                "Kinetic energy",
                "E_k (J)",
                self.with_run(
                    vec![self.curve("snapshots", &|w| w.kinetic)],
                    "run series (translational)",
                    &|w| w.kinetic,
                ),
            ),
            Self::panel(
                "Elastic energy",
                "E_el (J)",
                vec![self.curve("Σ contacts", &|w| w.elastic)],
            ),
        ]
    }
}

/// g(r) and the coordination distribution.
fn structure_figures(r: &Report, put: &mut impl FnMut(&str) -> PathBuf) -> anyhow::Result<()> {
    plot::panels(
        &put("gr.png"),
        "Pair distribution function (steady snapshots)",
        &[Panel {
            title: "g(r)".into(),
            x_label: "r / d".into(),
            y_label: "g(r) (1)".into(),
            curves: vec![Curve {
                name: "flowing grains".into(),
                x: r.gr.r.clone(),
                y: r.gr.g.clone(),
                err: None,
                points: false,
            }],
            transposed: false,
        }],
        1,
    )?;
    let cats: Vec<String> = (0..r.coordination.len()).map(|z| z.to_string()).collect();
    let cat_refs: Vec<&str> = cats.iter().map(|s| s.as_str()).collect();
    plot::bars(
        &put("coordination.png"),
        "Coordination number distribution (bulk, steady)",
        "share of grains (1)",
        &cat_refs,
        &[("P(Z)", r.coordination.clone())],
    )?;
    Ok(())
}

/// The strong and weak networks' shares, and the fabric anisotropy.
fn network_figures(r: &Report, put: &mut impl FnMut(&str) -> PathBuf) -> anyhow::Result<()> {
    let steady = &r.steady_networks;
    let shares = |s: &NetworkStats| {
        vec![
            s.count_share,
            s.force_share,
            s.shear_share,
            s.pressure_share,
            s.dissipation_share,
        ]
    };
    plot::bars(
        &put("force_networks.png"),
        "Strong (F_n > ⟨F_n⟩) and weak networks (steady mean)",
        "share of the total (1)",
        &[
            "contacts",
            "normal force",
            "shear stress",
            "pressure",
            "dissipation (est.)",
        ],
        &[
            ("strong", shares(&steady.strong)),
            ("weak", shares(&steady.weak)),
        ],
    )?;
    plot::bars(
        &put("fabric.png"),
        "Fabric anisotropy |F − tr F/3 I| (steady mean)",
        "anisotropy (1)",
        &["all", "strong", "weak"],
        &[(
            "deviatoric norm",
            vec![
                steady.all.anisotropy,
                steady.strong.anisotropy,
                steady.weak.anisotropy,
            ],
        )],
    )?;
    Ok(())
}
