//! What `fivefold analyze` reads: LAMMPS text dumps (every frame, with the seed material) or
//! run folders holding `snap.*.bin` snapshots, `timeseries.csv` and, when the run measured
//! it, `energy.csv`.

use crate::energy::{EnergyRow, read_energy};
use crate::observe::{SeriesRow, read_series};
use crate::snapshot::Snapshot;
use std::path::PathBuf;

/// The snapshots of all inputs in step order, and the run folders' time-series rows.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    pub snapshots: Vec<Snapshot>,
    pub series: Vec<SeriesRow>,
    pub energy: Vec<EnergyRow>,
}

impl Inputs {
    /// The time series when any input had one.
    pub fn series(&self) -> Option<&[SeriesRow]> {
        (!self.series.is_empty()).then_some(self.series.as_slice())
    }

    /// The energy series when any input had one.
    pub fn energy(&self) -> Option<&[EnergyRow]> {
        (!self.energy.is_empty()).then_some(self.energy.as_slice())
    }
}

/// Reads every input: a folder as a run folder, anything else as a dump.
pub fn load_inputs(inputs: &[PathBuf]) -> anyhow::Result<Inputs> {
    anyhow::ensure!(
        !inputs.is_empty(),
        "no inputs: give dump files or run folders"
    );
    let mut all = Inputs::default();
    for input in inputs {
        if input.is_dir() {
            read_run_folder(input, &mut all)?;
        } else {
            let frames = crate::io::dump::read_dump(input)?;
            for f in &frames {
                all.snapshots
                    .push(super::snapshot_from_dump(f, &crate::dem::Material::SEED));
            }
        }
    }
    all.snapshots.sort_by_key(|s| s.step);
    Ok(all)
}

/// The folder's `snap.*.bin` snapshots (not the `.prev.bin` copies) in name order, and its
/// `timeseries.csv` when there is one.
fn read_run_folder(input: &std::path::Path, all: &mut Inputs) -> anyhow::Result<()> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(input)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with("snap.") && n.ends_with(".bin") && !n.ends_with(".prev.bin")
            })
        })
        .collect();
    files.sort();
    anyhow::ensure!(
        !files.is_empty(),
        "{}: no snap.*.bin snapshots in this folder",
        input.display()
    );
    for f in files {
        all.snapshots
            .push(crate::io::checkpoint::load::<Snapshot>(&f)?);
    }
    let ts = input.join("timeseries.csv");
    if ts.exists() {
        all.series.extend(read_series(&ts)?);
    }
    let energy = input.join("energy.csv");
    if energy.exists() {
        all.energy.extend(read_energy(&energy)?);
    }
    Ok(())
}
