//! The run's energy series: when the output plan asks for it, the driver turns the world's
//! energy ledger on and keeps `energy.csv`, rewritten atomically with each checkpoint and at
//! the end (a run resumed from a checkpoint starts a new ledger there). A run driven on
//! in slices keeps its ledger; a resumed run (whose checkpoint holds no ledger) keeps the rows
//! already written up to its step and starts a new ledger there.

use super::{RunError, RunState, io_err};
use crate::energy::{EnergyRow, energy_csv, read_energy};
use std::path::PathBuf;

pub(super) struct EnergyLog {
    path: PathBuf,
    every: u64,
    rows: Vec<EnergyRow>,
    /// Rows not yet on disk.
    unsaved: bool,
}

impl EnergyLog {
    /// Starts the log for `state` in `dir` (`None` when `every` is 0).
    pub fn open(
        state: &mut RunState,
        dir: &std::path::Path,
        every: u64,
    ) -> Result<Option<EnergyLog>, RunError> {
        if every == 0 {
            return Ok(None);
        }
        let path = dir.join("energy.csv");
        let mut rows = Vec::new();
        if state.world.step > 0 && path.exists() {
            rows = read_energy(&path).map_err(|e| RunError::Io {
                path: path.display().to_string(),
                source: std::io::Error::other(format!(
                    "{e}; the energy series of the resumed run cannot be continued (move the file away to start a new one)"
                )),
            })?;
            rows.retain(|r| r.step <= state.world.step);
        }
        if state.world.energy_ledger().is_none() {
            state.world.start_energy_ledger();
        }
        let mut log = EnergyLog {
            path,
            every,
            rows,
            unsaved: false,
        };
        log.record(state);
        log.flush()?;
        Ok(Some(log))
    }

    /// Adds the row of the state now when its step is due (or `force`).
    pub fn step(&mut self, state: &RunState, force: bool) {
        let step = state.world.step;
        let written = self.rows.last().is_some_and(|r| r.step == step);
        if (force || step.is_multiple_of(self.every)) && !written {
            self.record(state);
        }
    }

    /// Writes `energy.csv` when rows were added since the last write.
    pub fn flush(&mut self) -> Result<(), RunError> {
        if !self.unsaved {
            return Ok(());
        }
        energy_csv(&self.rows)
            .write(&self.path)
            .map_err(io_err(&self.path))?;
        self.unsaved = false;
        Ok(())
    }

    fn record(&mut self, state: &RunState) {
        if let Some(row) = EnergyRow::of(&state.world, state.stage_kind(), state.strain()) {
            // A resume at a written step replaces that row with the new ledger's start.
            if self.rows.last().is_some_and(|r| r.step == row.step) {
                self.rows.pop();
            }
            self.rows.push(row);
            self.unsaved = true;
        }
    }
}
