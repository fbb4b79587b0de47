//! What a run measures and the one schema of its time series: the stage kinds, the
//! observables of a state, [`SeriesRow`] (its CSV header, writer and reader all come from the
//! struct through serde) and the steady state of a sheared series.

use crate::dem::World;
use crate::io::Csv;
use crate::io::table::{self, TableError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The kind of a stage, with its code in the time series and its name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum StageKind {
    #[default]
    Compaction,
    Shear,
    Free,
}

impl StageKind {
    pub const ALL: [StageKind; 3] = [StageKind::Compaction, StageKind::Shear, StageKind::Free];

    /// The code the time series carries: 0 compaction, 1 shear, 2 free.
    pub const fn code(self) -> u8 {
        match self {
            StageKind::Compaction => 0,
            StageKind::Shear => 1,
            StageKind::Free => 2,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            StageKind::Compaction => "compaction",
            StageKind::Shear => "shear",
            StageKind::Free => "free",
        }
    }

    pub fn from_code(code: u8) -> Option<StageKind> {
        StageKind::ALL.into_iter().find(|k| k.code() == code)
    }
}

impl std::fmt::Display for StageKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl From<StageKind> for u8 {
    fn from(k: StageKind) -> u8 {
        k.code()
    }
}

impl TryFrom<u8> for StageKind {
    type Error = String;

    fn try_from(code: u8) -> Result<StageKind, String> {
        StageKind::from_code(code)
            .ok_or_else(|| format!("unknown stage code {code} (0 compaction, 1 shear, 2 free)"))
    }
}

/// One row of the time series. The field order is the column order of `timeseries.csv` and
/// the layout inside checkpoints; a column missing from a file reads as 0.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct SeriesRow {
    pub step: u64,
    pub time: f64,
    pub stage: StageKind,
    pub strain: f64,
    /// Normal stress on the top plate, Pa.
    pub p_wall: f64,
    /// Plate gap (centre plane to centre plane), m.
    pub height: f64,
    /// Shear stress on the top plate, Pa.
    pub tau: f64,
    pub mu_eff: f64,
    #[serde(rename = "kinetic_energy")]
    pub kinetic: f64,
    pub coordination: f64,
    pub phi: f64,
    pub plate_vz: f64,
}

/// The columns of `timeseries.csv`.
pub fn series_header() -> &'static [&'static str] {
    table::header::<SeriesRow>()
}

/// `rows` as the table `timeseries.csv` holds.
pub fn series_csv(rows: &[SeriesRow]) -> Csv {
    // Cannot fail: every field is a number (the unit tests write every kind of row).
    table::to_csv(rows).expect("a series row holds numbers only")
}

/// Reads a `timeseries.csv` (columns by header name).
pub fn read_series(path: &Path) -> Result<Vec<SeriesRow>, TableError> {
    table::read_csv(path)
}

/// Macroscopic observables of the current state.
pub fn observe(world: &World, servo_plate: Option<usize>) -> (f64, f64, f64, f64) {
    // (p_wall, tau, height, phi)
    let area = world.domain.area_normal_to(2);
    match servo_plate {
        Some(k) if world.plates.len() >= 2 => {
            let top = &world.plates[k];
            let bottom = &world.plates[1 - k];
            let height = top.origin.z - bottom.origin.z;
            let p = top.normal_stress(area);
            // Grains drag the top plate back (−y) while it moves +y: τ = −F_y / A.
            let tau = -top.force.y / area;
            (p, tau, height, world.solid_volume() / (area * height))
        }
        _ => {
            let l = world.domain.length();
            (0.0, 0.0, l.z, world.solid_volume() / (l.x * l.y * l.z))
        }
    }
}

/// Mean contacts per grain (plate spheres count as partners).
pub fn coordination(world: &World) -> f64 {
    let n = world.n_free;
    if n == 0 {
        return 0.0;
    }
    let mut ends = 0usize;
    for p in &world.nlist.pairs {
        let (i, j) = (p.i as usize, p.j as usize);
        let reach = world.radius[i] + world.radius[j];
        if world
            .domain
            .delta(world.pos[i], world.pos[j])
            .length_squared()
            < reach * reach
        {
            ends += usize::from(i < n) + usize::from(j < n);
        }
    }
    ends as f64 / n as f64
}

/// Steady state of a sheared run: where P_w and μ_eff stop drifting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyState {
    pub strain: f64,
    pub p_mean: f64,
    pub p_std: f64,
    pub mu_mean: f64,
    pub mu_std: f64,
    pub samples: usize,
}

/// Detects the steady state: shear rows are cut into blocks of `block` strain; the reference is
/// the final half of the blocks, whose block-to-block scatter (from successive differences)
/// measures the steady fluctuation. The steady part starts at the first block from which every later block
/// mean of μ_eff and of P_w lies within 3 such deviations (at least 1 %) of the reference mean,
/// and the two halves of that part agree to within a third of it (no trend).
pub fn steady_state(rows: &[SeriesRow], block: f64) -> Option<SteadyState> {
    let shear: Vec<&SeriesRow> = rows
        .iter()
        .filter(|r| r.stage == StageKind::Shear)
        .collect();
    if shear.len() < 8 {
        return None;
    }
    let gmax = shear.last()?.strain;
    let nblocks = (gmax / block).floor() as usize;
    if nblocks < 4 {
        return None;
    }
    let mut acc = vec![(0.0, 0.0, 0usize); nblocks];
    for r in &shear {
        let b = ((r.strain / block) as usize).min(nblocks - 1);
        acc[b].0 += r.mu_eff;
        acc[b].1 += r.p_wall;
        acc[b].2 += 1;
    }
    let means: Vec<(f64, f64, f64)> = acc
        .iter()
        .enumerate()
        .filter(|(_, b)| b.2 > 0)
        .map(|(k, b)| (b.0 / b.2 as f64, b.1 / b.2 as f64, k as f64 * block))
        .collect();
    let half = &means[means.len() / 2..];
    let mean =
        |f: &dyn Fn(&(f64, f64, f64)) -> f64| half.iter().map(f).sum::<f64>() / half.len() as f64;
    let mu_ref = mean(&|m| m.0);
    let p_ref = mean(&|m| m.1);
    // Scatter from successive differences (σ² = ⟨Δ²⟩/2): blind to a slow trend, which would
    // otherwise widen its own tolerance.
    let sd = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        (half
            .windows(2)
            .map(|w| (f(&w[1]) - f(&w[0])).powi(2))
            .sum::<f64>()
            / (2.0 * (half.len() - 1) as f64))
            .sqrt()
    };
    let mu_tol = (3.0 * sd(&|m| m.0)).max(0.01 * mu_ref.abs());
    let p_tol = (3.0 * sd(&|m| m.1)).max(0.01 * p_ref.abs());
    // No trend either: the two halves of the steady part agree within the tolerance's third.
    let no_trend = |b: &[(f64, f64, f64)]| {
        let h = b.len() / 2;
        let avg = |x: &[(f64, f64, f64)], f: fn(&(f64, f64, f64)) -> f64| {
            x.iter().map(f).sum::<f64>() / x.len() as f64
        };
        (avg(&b[..h], |m| m.0) - avg(&b[h..], |m| m.0)).abs() <= mu_tol / 1.5
            && (avg(&b[..h], |m| m.1) - avg(&b[h..], |m| m.1)).abs() <= p_tol / 1.5
    };
    let start = (0..means.len().saturating_sub(3)).find(|&s| {
        means[s..]
            .iter()
            .all(|m| (m.0 - mu_ref).abs() <= mu_tol && (m.1 - p_ref).abs() <= p_tol)
            && no_trend(&means[s..])
    })?;
    let g0 = means[start].2;
    let steady: Vec<&&SeriesRow> = shear.iter().filter(|r| r.strain >= g0).collect();
    let n = steady.len() as f64;
    let p_mean = steady.iter().map(|r| r.p_wall).sum::<f64>() / n;
    let mu_mean = steady.iter().map(|r| r.mu_eff).sum::<f64>() / n;
    Some(SteadyState {
        strain: g0,
        p_mean,
        p_std: (steady
            .iter()
            .map(|r| (r.p_wall - p_mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        mu_mean,
        mu_std: (steady
            .iter()
            .map(|r| (r.mu_eff - mu_mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        samples: steady.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_state_starts_after_the_transient() {
        // μ relaxes from 0.6 to 0.35 by strain 1, then fluctuates; P steady.
        let rows: Vec<SeriesRow> = (0..400)
            .map(|k| {
                let g = k as f64 * 0.01;
                let wiggle = 0.01 * ((k * 7919 % 13) as f64 / 13.0 - 0.5);
                SeriesRow {
                    stage: StageKind::Shear,
                    strain: g,
                    mu_eff: 0.35 + 0.25 * (-(g / 0.25)).exp() + wiggle,
                    p_wall: 1e4 * (1.0 + wiggle),
                    ..Default::default()
                }
            })
            .collect();
        let ss = steady_state(&rows, 0.1).unwrap();
        assert!(ss.strain >= 0.7 && ss.strain <= 1.6, "{ss:?}");
        assert!((ss.mu_mean - 0.35).abs() < 0.01);
        // Still drifting at the end: no steady state.
        let drifting: Vec<SeriesRow> = rows
            .iter()
            .map(|r| SeriesRow {
                mu_eff: r.strain,
                ..*r
            })
            .collect();
        assert!(steady_state(&drifting, 0.1).is_none_or(|s| s.strain > 3.0));
    }

    #[test]
    fn stage_codes_and_names_round_trip() {
        for k in StageKind::ALL {
            assert_eq!(StageKind::from_code(k.code()), Some(k));
            assert_eq!(StageKind::try_from(u8::from(k)), Ok(k));
        }
        assert_eq!(StageKind::Shear.name(), "shear");
        assert_eq!(StageKind::Free.to_string(), "free");
        assert!(
            StageKind::try_from(3)
                .unwrap_err()
                .contains("unknown stage code 3")
        );
    }

    #[test]
    fn series_csv_keeps_its_header_and_formatting_and_reads_back() {
        assert_eq!(
            series_header(),
            [
                "step",
                "time",
                "stage",
                "strain",
                "p_wall",
                "height",
                "tau",
                "mu_eff",
                "kinetic_energy",
                "coordination",
                "phi",
                "plate_vz",
            ]
        );
        let rows: Vec<SeriesRow> = StageKind::ALL
            .into_iter()
            .enumerate()
            .map(|(k, stage)| SeriesRow {
                step: 1000 * k as u64,
                time: 1e-9 * k as f64,
                stage,
                strain: 0.1 * k as f64,
                p_wall: 12345.678,
                height: 0.0125,
                tau: -3.5e-7,
                mu_eff: f64::NAN,
                kinetic: 1e300,
                coordination: 4.25,
                phi: 0.6,
                plate_vz: -0.0,
            })
            .collect();
        let csv = series_csv(&rows);
        let mut lines = csv.text().lines();
        assert_eq!(lines.next(), Some(series_header().join(",").as_str()));
        // The exact cells the writer has always produced (`{}` of each value as f64).
        for r in &rows {
            let want: Vec<String> = [
                r.step as f64,
                r.time,
                f64::from(r.stage.code()),
                r.strain,
                r.p_wall,
                r.height,
                r.tau,
                r.mu_eff,
                r.kinetic,
                r.coordination,
                r.phi,
                r.plate_vz,
            ]
            .iter()
            .map(|v| format!("{v}"))
            .collect();
            assert_eq!(lines.next(), Some(want.join(",").as_str()));
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("timeseries.csv");
        csv.write(&p).unwrap();
        let back = read_series(&p).unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in back.iter().zip(&rows) {
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
    }

    #[test]
    fn a_bad_stage_code_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("timeseries.csv");
        std::fs::write(&p, "step,stage,strain\n0,0,0\n50,7,0.1\n").unwrap();
        let e = read_series(&p).unwrap_err().to_string();
        assert!(
            e.contains("timeseries.csv:3: column stage: unknown stage code 7"),
            "{e}"
        );
    }
}
