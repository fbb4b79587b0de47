//! Checkpoints of a run: the whole [`RunState`] (format in `io::checkpoint`) written together
//! with `timeseries.csv`, and read back to continue bitwise-exactly.

use super::{OutputPlan, RunError, RunState, io_err};
use crate::io::checkpoint;
use std::path::{Path, PathBuf};

pub fn checkpoint_path(dir: &Path) -> PathBuf {
    dir.join("checkpoint.bin")
}

/// Checkpoint and the time series together, so the CSV always matches the checkpoint.
pub fn write_checkpoint(state: &RunState, plan: &OutputPlan) -> Result<(), RunError> {
    let cp = checkpoint_path(&plan.dir);
    checkpoint::save(&cp, state).map_err(io_err(&cp))?;
    let ts = plan.dir.join("timeseries.csv");
    state.series_csv().write(&ts).map_err(io_err(&ts))?;
    Ok(())
}

/// Loads a checkpoint and restores scratch buffers.
pub fn resume(path: &Path) -> Result<RunState, checkpoint::CheckpointError> {
    let mut s: RunState = checkpoint::load(path)?;
    s.world.after_load();
    Ok(s)
}

/// [`resume`] from a checkpoint's bytes (`name` names them in errors).
pub fn resume_bytes(bytes: &[u8], name: &str) -> Result<RunState, checkpoint::CheckpointError> {
    let mut s: RunState = checkpoint::decode(bytes, name)?;
    s.world.after_load();
    Ok(s)
}
