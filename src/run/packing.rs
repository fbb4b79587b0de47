//! Static packings: a scene's compaction stage alone, the state stopped where compaction ends
//! (P reached and held), for the LFFS anchors of packings that were never sheared.

use super::drive_observed;
use super::{OutputPlan, RunError, RunObserver, RunState, SeriesRow, StageKind, Stopping};

/// Asks the run to stop once compaction is over, passing everything on to `inner`.
struct UntilCompacted<'a> {
    inner: &'a mut dyn RunObserver,
    compacted: bool,
}

impl RunObserver for UntilCompacted<'_> {
    fn stage_started(&mut self, s: &RunState) {
        self.inner.stage_started(s);
    }
    fn row_added(&mut self, r: &SeriesRow) {
        self.inner.row_added(r);
    }
    fn stepped(&mut self, s: &RunState) {
        self.compacted |= s.stage_kind() != StageKind::Compaction;
        self.inner.stepped(s);
    }
    fn next_look(&self, s: &RunState) -> u64 {
        self.inner.next_look(s)
    }
    fn stop_requested(&mut self) -> bool {
        self.compacted || self.inner.stop_requested()
    }
    fn stopping(&mut self, why: Stopping) {
        if !self.compacted {
            self.inner.stopping(why);
        }
    }
    fn finished(&mut self, s: &RunState) {
        self.inner.finished(s);
    }
}

/// Steps `state` through its compaction stage and stops where compaction ends (the state has
/// just entered its next stage), writing what `plan` asks for and a checkpoint of that state.
/// Returns the compaction's steps.
pub fn compact_only(
    state: &mut RunState,
    plan: &OutputPlan,
    observer: &mut dyn RunObserver,
) -> Result<u64, RunError> {
    let mut until = UntilCompacted {
        inner: observer,
        compacted: state.stage_kind() != StageKind::Compaction,
    };
    match drive_observed(state, plan, None, &mut until) {
        Err(RunError::Interrupted { .. }) if until.compacted => {}
        other => other?,
    }
    Ok(state.compaction_steps.unwrap_or(state.world.step))
}
