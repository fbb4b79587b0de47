//! The explorer's flow: a run whose last stage is shear may go on past its strain target (a
//! headless run stops there).

use super::{RunError, RunState};
use crate::scene::Stage;

impl RunState {
    /// Whether the run is in its last stage, a shear, and has reached its strain target.
    pub fn past_target(&self) -> bool {
        !self.finished
            && self.stage + 1 == self.stages.len()
            && matches!(self.stages[self.stage], Stage::Shear { .. })
            && self.stage_step >= self.stage_total
    }

    /// The strain target of the last shear stage, if any.
    pub fn strain_target(&self) -> Option<f64> {
        self.stages.iter().rev().find_map(|s| match s {
            Stage::Shear { strain, .. } => Some(*strain),
            _ => None,
        })
    }

    /// [`advance`](Self::advance), except that past the strain target of a last shear stage
    /// the run goes on shearing instead of finishing.
    pub fn advance_on(&mut self) -> Result<bool, RunError> {
        Ok(self.advance_on_up_to(1)?.0)
    }

    /// [`advance_up_to`](Self::advance_up_to), except that past the strain target of a last
    /// shear stage the run goes on shearing, up to `max` steps at once: bitwise the same as
    /// as many calls of [`advance_on`](Self::advance_on).
    pub fn advance_on_up_to(&mut self, max: u64) -> Result<(bool, u64), RunError> {
        if !self.past_target() {
            return self.advance_up_to(max);
        }
        let steps = max.max(1);
        self.advance_world(steps)?;
        Ok((true, steps))
    }

    /// A run that finished in shear goes back into its shear stage, past the target, so that
    /// [`advance_on`](Self::advance_on) shears on from where it stopped.
    pub fn reopen(&mut self) {
        if self.finished && matches!(self.stages.last(), Some(Stage::Shear { .. })) {
            self.finished = false;
            self.stage = self.stages.len() - 1;
            self.stage_step = self.stage_total;
        }
    }
}
