//! The run driver: a scene's stages (compaction, shear, free) stepped to their end, with the
//! time series, dumps, snapshots and checkpoints along the way.
//!
//! - [`state`]: [`RunState`], everything a checkpoint holds, and its methods for the app;
//! - [`stages`]: entering a stage and advancing one step of it;
//! - [`driver`]: the loop, its [`OutputPlan`] and the [`RunObserver`] hook for commands;
//! - [`checkpoint`]: writing and resuming, with the fall-back to the previous checkpoint;
//! - `validate`: the invariants a loaded state must satisfy before its first step;
//! - `flow`: the explorer's shear past the strain target.

mod checkpoint;
mod driver;
mod energy_log;
mod flow;
mod packing;
mod stages;
mod state;
mod validate;

pub use crate::observe::{
    SeriesRow, StageKind, SteadyState, coordination, observe, series_header, steady_state,
};
pub use checkpoint::{
    ResumeError, Resumed, checkpoint_path, resume, resume_bytes, resume_dir, write_checkpoint,
};
pub use driver::{
    OnStep, OutputPlan, RunObserver, Stopping, drive, drive_observed, next_multiple_after,
};
pub use packing::compact_only;
pub use state::RunState;

use crate::dem::stability::BlowUp;
use crate::scene::Scene;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    BlowUp(#[from] BlowUp),
    #[error(
        "compaction did not reach P within {tolerance:.1} % in {steps} steps (last window mean {p_mean:.4e} Pa, target {target:.4e} Pa); raise shear.compaction_max_time or shear.compaction_max_speed"
    )]
    CompactionStalled {
        steps: u64,
        p_mean: f64,
        target: f64,
        tolerance: f64,
    },
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("interrupted at step {step}; the checkpoint is written: continue with --resume")]
    Interrupted { step: u64 },
    #[error("{err}\n(the checkpoint holds the last good state{})", match checkpoint_step { Some(s) => format!(", step {s}"), None => String::from(": the last one written before the fault") })]
    Fault {
        err: BlowUp,
        checkpoint_step: Option<u64>,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Builds a scene into a fresh run state.
pub fn start(
    scene: &Scene,
    file: &str,
    text: &str,
) -> Result<(RunState, PathBuf), crate::scene::SceneError> {
    let built = scene.build(file)?;
    let dir = built.out_dir.clone();
    Ok((RunState::new(built, file, text), dir))
}
