//! Where the explorer starts. A scene file starts loose (its compaction first); a saved
//! checkpoint starts where it was saved; the default scene starts from its own compacted state,
//! shipped in `assets/default-compacted/` and embedded in the program, so that the window
//! opens on the sheared flow. `fivefold gui --write-compacted DIR` makes that state again.

use crate::observe::StageKind;
use crate::run::{self, OutputPlan, RunState};
use crate::scene::{DEFAULT_SCENE, Scene};
use anyhow::{Context, Result, bail};
use std::path::Path;

/// The folder of the shipped compacted state (a run folder: `--resume` reads it).
pub const COMPACTED_DIR: &str = "assets/default-compacted";

/// The default scene's compacted state, as `fivefold run` reaches it at the end of compaction.
pub const COMPACTED_DEFAULT: &[u8] =
    include_bytes!("../../assets/default-compacted/checkpoint.bin");

/// The name the embedded default scene goes by (as for `fivefold run` without a file).
pub use crate::scene::DEFAULT_SCENE_FILE as DEFAULT_FILE;

/// The shipped compacted state of the default scene, or why it cannot be used (then the
/// window starts loose).
pub fn compacted_default() -> Result<RunState> {
    let name = format!("{COMPACTED_DIR}/checkpoint.bin (embedded)");
    let s = run::resume_bytes(&name, COMPACTED_DEFAULT)?;
    if s.scene_text != DEFAULT_SCENE {
        bail!(
            "{name} was made from another default scene: make it again with \
             `fivefold gui --write-compacted {COMPACTED_DIR}`"
        );
    }
    Ok(s)
}

/// Runs a scene as `fivefold run` does until its compaction ends, and saves that state into
/// `dir` as a run folder (checkpoint and time series). Returns the state.
pub fn write_compacted(scene_text: &str, file: &str, dir: &Path) -> Result<RunState> {
    let scene = Scene::parse(scene_text, file)?;
    let (mut state, _) = run::start(&scene, file, scene_text)?;
    if state.active_stage() != Some(StageKind::Compaction) {
        bail!("{file}: the scene does not start with a compaction");
    }
    let plan = OutputPlan {
        dump_every: 0,
        vtk_every: 0,
        checkpoint_every: 0,
        snapshot_every: 0,
        ..OutputPlan::from_scene(&scene, dir.to_path_buf())
    };
    // A checkpoint already there would be kept beside the new one as the previous.
    let current = run::checkpoint_path(dir);
    for p in [crate::io::checkpoint::previous_path(&current), current] {
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("{}: cannot replace", p.display()))?;
        }
    }
    run::compact_only(&mut state, &plan, &mut ())?;
    Ok(state)
}
