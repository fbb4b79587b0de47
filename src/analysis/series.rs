//! Time series against shear strain from a sequence of snapshots.

use super::grain::{GrainFields, Slab, plates_bottom_top};
use super::network::Networks;
use crate::dem::material::sphere_volume;
use crate::observe::SeriesRow;
use crate::snapshot::Snapshot;
use std::collections::HashMap;

/// One row per snapshot. Structure averages are over the bulk grains (see
/// `AnalysisOptions::wall_exclusion`) with non-empty cells.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SnapshotRow {
    pub step: u64,
    pub time: f64,
    pub strain: f64,
    pub lffs_mean: f64,
    pub lffs_sd: f64,
    pub phi_local_mean: f64,
    /// Solid volume of the flowing grains / volume between the plates.
    pub phi_global: f64,
    pub coordination: f64,
    /// Σ n5 / Σ faces over the bulk cells.
    pub pentagon_share: f64,
    /// Normal stress on the top plate F_z / A, Pa.
    pub p_wall: f64,
    /// Shear stress on the top plate −F_y / A, Pa.
    pub tau: f64,
    pub mu_eff: f64,
    /// Σ ½ m v² + ½ I ω² of the flowing grains, J.
    pub kinetic: f64,
    /// Σ contact elastic energy, J.
    pub elastic: f64,
    pub strong_count_share: f64,
    pub strong_shear_share: f64,
}

pub const ROW_HEADER: [&str; 17] = [
    "step",
    "time_s",
    "strain",
    "lffs_mean",
    "lffs_sd",
    "phi_local_mean",
    "phi_global",
    "coordination",
    "pentagon_share",
    "p_wall_Pa",
    "tau_Pa",
    "mu_eff",
    "kinetic_J",
    "elastic_J",
    "strong_count_share",
    "strong_shear_share",
    "n_bulk_grains",
];

/// Wall stresses (P_w, τ) of the top plate, Pa; zeros without plates.
pub fn wall_stress(s: &Snapshot) -> (f64, f64) {
    match plates_bottom_top(s) {
        Some((_, t)) => {
            let a = s.domain.area_normal_to(2);
            let f = s.plates[t].force;
            (f.z / a, -f.y / a)
        }
        None => (0.0, 0.0),
    }
}

/// Kinetic energy of the flowing grains (translation + rotation), J.
pub fn kinetic_energy(s: &Snapshot) -> f64 {
    (0..s.n_free)
        .map(|i| {
            let ii = 0.4 * s.mass[i] * s.radius[i] * s.radius[i];
            0.5 * s.mass[i] * s.vel[i].length_squared() + 0.5 * ii * s.omega[i].length_squared()
        })
        .sum()
}

pub fn row_of(
    s: &Snapshot,
    g: &GrainFields,
    bulk: &[usize],
    nets: &Networks,
    strain: f64,
) -> SnapshotRow {
    let lffs: Vec<f64> = bulk
        .iter()
        .map(|&k| g.lffs[k])
        .filter(|v| v.is_finite())
        .collect();
    let phi: Vec<f64> = bulk
        .iter()
        .map(|&k| g.phi[k])
        .filter(|v| v.is_finite())
        .collect();
    let z: Vec<f64> = bulk.iter().map(|&k| g.coordination[k] as f64).collect();
    let (mut n5, mut faces) = (0u64, 0u64);
    for &k in bulk {
        n5 += g.voronoi[k][2] as u64;
        faces += g.voronoi[k].iter().map(|&v| v as u64).sum::<u64>();
    }
    let slab = Slab::of(s);
    let solid: f64 = s.radius[..s.n_free].iter().map(|&r| sphere_volume(r)).sum();
    let (p, tau) = wall_stress(s);
    SnapshotRow {
        step: s.step,
        time: s.time,
        strain,
        lffs_mean: super::stats::mean(&lffs),
        lffs_sd: super::stats::sd(&lffs),
        phi_local_mean: super::stats::mean(&phi),
        phi_global: if slab.volume() > 0.0 {
            solid / slab.volume()
        } else {
            f64::NAN
        },
        coordination: super::stats::mean(&z),
        pentagon_share: if faces > 0 {
            n5 as f64 / faces as f64
        } else {
            f64::NAN
        },
        p_wall: p,
        tau,
        mu_eff: if p != 0.0 { tau / p } else { f64::NAN },
        kinetic: kinetic_energy(s),
        elastic: s.contacts.iter().map(|c| c.elastic_energy).sum(),
        strong_count_share: nets.strong.count_share,
        strong_shear_share: nets.strong.shear_share,
    }
}

impl SnapshotRow {
    pub fn values(&self, n_bulk: usize) -> [f64; 17] {
        [
            self.step as f64,
            self.time,
            self.strain,
            self.lffs_mean,
            self.lffs_sd,
            self.phi_local_mean,
            self.phi_global,
            self.coordination,
            self.pentagon_share,
            self.p_wall,
            self.tau,
            self.mu_eff,
            self.kinetic,
            self.elastic,
            self.strong_count_share,
            self.strong_shear_share,
            n_bulk as f64,
        ]
    }
}

/// How the snapshots' strains were found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrainSource {
    /// The run's time series (matched by step, interpolated between rows).
    Series,
    /// The run's time series where it covers the snapshots; the `beyond` snapshots outside
    /// its steps carry on from the nearest covered one by the plates' increments.
    SeriesExtended { beyond: usize },
    /// ∫ (v_top,y − v_bottom,y) / h dt between snapshot times (trapezoid), from 0 at the first.
    PlateVelocity,
    /// Mean y displacement of the top plate's spheres relative to the bottom plate's between
    /// consecutive snapshots (minimum image, matched by id) / h, from 0 at the first: for
    /// snapshots without times (dumps). Aliased if a plate moves more than half the box length
    /// between two snapshots.
    PlateDisplacement,
    /// No plates: all zero.
    None,
}

impl std::fmt::Display for StrainSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StrainSource::Series => write!(f, "the run's time series"),
            StrainSource::SeriesExtended { beyond } => write!(
                f,
                "the run's time series; {beyond} snapshots outside its steps carried on by the plates' motion"
            ),
            StrainSource::PlateVelocity => {
                write!(f, "the plates' velocities, from 0 at the first snapshot")
            }
            StrainSource::PlateDisplacement => {
                write!(f, "the plates' displacements, from 0 at the first snapshot")
            }
            StrainSource::None => write!(f, "none: no plates, all zero"),
        }
    }
}

fn rate(s: &Snapshot) -> Option<f64> {
    let (b, t) = plates_bottom_top(s)?;
    let h = s.plates[t].z - s.plates[b].z;
    (h > 0.0).then(|| (s.plates[t].velocity.y - s.plates[b].velocity.y) / h)
}

fn plate_y(s: &Snapshot, body: u8) -> HashMap<u32, f64> {
    (0..s.len())
        .filter(|&k| s.body[k] == body)
        .map(|k| (s.ids[k], s.pos[k].y))
        .collect()
}

fn displacement_increment(a: &Snapshot, b: &Snapshot) -> Option<f64> {
    let (bb, tt) = plates_bottom_top(b)?;
    let h = b.plates[tt].z - b.plates[bb].z;
    let ly = b.domain.length().y;
    let mean_dy = |body: u8| -> Option<f64> {
        let ya = plate_y(a, body);
        let mut sum = 0.0;
        let mut n = 0usize;
        for (id, yb) in plate_y(b, body) {
            if let Some(y0) = ya.get(&id) {
                let mut d = yb - y0;
                if b.domain.periodic[1] {
                    d -= ly * (d / ly).round();
                }
                sum += d;
                n += 1;
            }
        }
        (n > 0).then(|| sum / n as f64)
    };
    let top_body = 1 + tt as u8;
    let bottom_body = 1 + bb as u8;
    let dt = mean_dy(top_body)?;
    let db = mean_dy(bottom_body).unwrap_or(0.0);
    (h > 0.0).then(|| (dt - db) / h)
}

/// Shear strain of each snapshot and where it came from.
pub fn snapshot_strains(
    snaps: &[Snapshot],
    series: Option<&[SeriesRow]>,
) -> (Vec<f64>, StrainSource) {
    let plates = !snaps.is_empty() && plates_bottom_top(&snaps[0]).is_some();
    if let Some(rows) = series.filter(|r| !r.is_empty()) {
        let mut rows: Vec<&SeriesRow> = rows.iter().collect();
        rows.sort_by_key(|r| r.step);
        let (lo, hi) = (rows[0].step, rows[rows.len() - 1].step);
        let covered: Vec<bool> = snaps.iter().map(|s| (lo..=hi).contains(&s.step)).collect();
        let beyond = covered.iter().filter(|&&c| !c).count();
        if covered.contains(&true) {
            let mut g: Vec<f64> = snaps
                .iter()
                .map(|s| {
                    let k = rows.partition_point(|r| r.step < s.step);
                    if k < rows.len() && rows[k].step == s.step {
                        rows[k].strain
                    } else if k == 0 || k >= rows.len() {
                        f64::NAN // outside the series: set below
                    } else {
                        let (a, b) = (rows[k - 1], rows[k]);
                        let w = (s.step - a.step) as f64 / (b.step - a.step) as f64;
                        a.strain + w * (b.strain - a.strain)
                    }
                })
                .collect();
            if beyond == 0 {
                return (g, StrainSource::Series);
            }
            // snapshots are in step order, so the uncovered ones lie before and after
            let (inc, _) = plate_increments(snaps);
            let first = covered.iter().position(|&c| c).unwrap_or(0);
            for k in (0..first).rev() {
                g[k] = g[k + 1] - inc[k + 1];
            }
            for k in first + 1..snaps.len() {
                if !covered[k] {
                    g[k] = g[k - 1] + inc[k];
                }
            }
            return (g, StrainSource::SeriesExtended { beyond });
        }
    }
    if !plates {
        return (vec![0.0; snaps.len()], StrainSource::None);
    }
    let (inc, plate_source) = plate_increments(snaps);
    let mut g = vec![0.0; snaps.len()];
    for k in 1..snaps.len() {
        g[k] = g[k - 1] + inc[k];
    }
    (g, plate_source)
}

/// The plates' strain increment from snapshot k − 1 to k (0 at k = 0), and its kind: the
/// trapezoid of the shear rates when every snapshot is later than the one before, else the
/// plates' displacements.
fn plate_increments(snaps: &[Snapshot]) -> (Vec<f64>, StrainSource) {
    let timed = snaps.windows(2).all(|w| w[1].time > w[0].time);
    let mut inc = vec![0.0; snaps.len()];
    for k in 1..snaps.len() {
        let (a, b) = (&snaps[k - 1], &snaps[k]);
        inc[k] = if timed {
            0.5 * (rate(a).unwrap_or(0.0) + rate(b).unwrap_or(0.0)) * (b.time - a.time)
        } else {
            displacement_increment(a, b).unwrap_or(0.0)
        };
    }
    let source = if timed {
        StrainSource::PlateVelocity
    } else {
        StrainSource::PlateDisplacement
    };
    (inc, source)
}
