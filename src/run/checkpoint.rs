//! Checkpoints of a run: the whole [`RunState`] (format in `io::checkpoint`) written together
//! with `timeseries.csv`, and read back to continue bitwise-exactly: the checkpoint, or the one
//! before it when the checkpoint is refused (damaged, truncated, invalid), never a state that
//! failed its checks.

use super::{OutputPlan, RunError, RunState, io_err};
use crate::io::checkpoint::{self, CheckpointError};
use std::path::{Path, PathBuf};

pub fn checkpoint_path(dir: &Path) -> PathBuf {
    dir.join("checkpoint.bin")
}

/// Checkpoint and the time series together, so the CSV always matches the checkpoint.
pub fn write_checkpoint(state: &RunState, plan: &OutputPlan) -> Result<(), RunError> {
    let cp = checkpoint_path(&plan.dir);
    checkpoint::save_keeping_previous(&cp, state).map_err(io_err(&cp))?;
    let ts = plan.dir.join("timeseries.csv");
    state.series_csv().write(&ts).map_err(io_err(&ts))?;
    Ok(())
}

/// Loads a checkpoint (checked and validated before anything else touches it) and restores
/// scratch buffers.
pub fn resume(path: &Path) -> Result<RunState, CheckpointError> {
    checkpoint::load(path).map(restored)
}

/// A decoded state with its scratch buffers refitted.
fn restored(mut s: RunState) -> RunState {
    s.world.after_load();
    s
}

/// A state to continue from, and where it came from.
#[derive(Debug)]
pub struct Resumed {
    pub state: RunState,
    /// The file the state was read from.
    pub file: PathBuf,
    /// Why `checkpoint.bin` was refused, when the state comes from `checkpoint.prev.bin`.
    pub refused: Option<CheckpointError>,
}

#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    #[error(
        "nothing to resume in {dir}: it holds no checkpoint.bin (run without --resume to start)"
    )]
    Nothing { dir: String },
    #[error("cannot resume in {dir}: both checkpoints are refused:\n  {current}\n  {previous}")]
    Both {
        dir: String,
        current: Box<CheckpointError>,
        previous: Box<CheckpointError>,
    },
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// Decodes, checks and validates a checkpoint held in memory, and restores scratch buffers.
pub fn resume_bytes(file: &str, bytes: &[u8]) -> Result<RunState, CheckpointError> {
    checkpoint::decode(file, bytes).map(restored)
}

/// The state to continue the run in `dir` from: `checkpoint.bin`, or else
/// `checkpoint.prev.bin`. Reads only; [`Resumed::settle`] then tidies the folder.
pub fn resume_dir(dir: &Path) -> Result<Resumed, ResumeError> {
    let cp = checkpoint_path(dir);
    let current = match resume(&cp) {
        Ok(state) => {
            return Ok(Resumed {
                state,
                file: cp,
                refused: None,
            });
        }
        Err(e) => e,
    };
    let prev = checkpoint::previous_path(&cp);
    match resume(&prev) {
        Ok(state) => Ok(Resumed {
            state,
            file: prev,
            refused: Some(current),
        }),
        Err(previous) if current.is_missing() && previous.is_missing() => {
            Err(ResumeError::Nothing {
                dir: dir.display().to_string(),
            })
        }
        Err(previous) => Err(ResumeError::Both {
            dir: dir.display().to_string(),
            current: Box::new(current),
            previous: Box::new(previous),
        }),
    }
}

impl Resumed {
    /// After a fall-back, makes the folder agree with the state resumed: the refused file moves
    /// to `checkpoint.refused.bin` (kept for a look, out of the way of the next write) and
    /// `timeseries.csv` is rewritten from the state. Returns where the refused file went.
    pub fn settle(&self, dir: &Path) -> Result<Option<PathBuf>, ResumeError> {
        let Some(why) = &self.refused else {
            return Ok(None);
        };
        let io = |path: &Path| {
            let path = path.display().to_string();
            move |source| ResumeError::Io { path, source }
        };
        let kept = if why.is_missing() {
            None
        } else {
            let cp = checkpoint_path(dir);
            let kept = dir.join("checkpoint.refused.bin");
            std::fs::rename(&cp, &kept).map_err(io(&cp))?;
            Some(kept)
        };
        let ts = dir.join("timeseries.csv");
        self.state.series_csv().write(&ts).map_err(io(&ts))?;
        Ok(kept)
    }
}
