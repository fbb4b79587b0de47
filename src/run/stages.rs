//! The stage logic: entering a stage sets the plates up for it; advancing steps the world and
//! decides when the stage is over (compaction: two windows on target in a row; shear with
//! compaction: its strain, the compaction test running alongside).

use super::{RunError, RunState, observe};
use crate::scene::Stage;

impl RunState {
    /// Configures the world for the current stage.
    pub(super) fn enter_stage(&mut self) {
        self.stage_step = 0;
        let Some(stage) = self.stages.get(self.stage).cloned() else {
            self.finished = true;
            return;
        };
        match stage {
            Stage::Compaction {
                max_steps,
                max_speed,
                ..
            } => {
                self.stage_total = max_steps;
                if let Some(k) = self.servo_plate
                    && let Some(s) = self.world.plates[k].servo.as_mut()
                {
                    s.max_speed = max_speed;
                }
            }
            Stage::Shear {
                strain,
                velocity,
                max_speed,
            } => {
                let (_, _, h, _) = observe(&self.world, self.servo_plate);
                self.shear_height = h;
                self.shear_start_time = self.world.time;
                self.shear_start_step = self.world.step;
                self.stage_total = if velocity > 0.0 {
                    (strain * h / (velocity * self.world.dt)).ceil() as u64
                } else {
                    0
                };
                if let Some(k) = self.servo_plate {
                    let plate = &mut self.world.plates[k];
                    plate.velocity.y = velocity;
                    if let Some(s) = plate.servo.as_mut() {
                        s.max_speed = max_speed;
                        // Shear runs under the plain servo law.
                        s.approach = false;
                        s.floor_speed = 0.0;
                    }
                }
            }
            Stage::Free { steps } => self.stage_total = steps,
            Stage::ShearCompaction {
                max_steps,
                compaction_max_speed,
                velocity,
                ..
            } => {
                // A cap for the progress bar; the stage ends on its strain.
                self.stage_total = max_steps;
                self.shear_start_time = self.world.time;
                self.shear_start_step = self.world.step;
                if let Some(k) = self.servo_plate {
                    let plate = &mut self.world.plates[k];
                    plate.velocity.y = velocity;
                    if let Some(s) = plate.servo.as_mut() {
                        s.max_speed = compaction_max_speed;
                    }
                }
            }
        }
    }

    /// The compaction test of the current stage is met: the servo takes the shear settings.
    fn compacted_while_shearing(&mut self) {
        let Some(Stage::ShearCompaction {
            max_speed,
            compacted,
            ..
        }) = self.stages.get_mut(self.stage)
        else {
            return;
        };
        *compacted = true;
        let max_speed = *max_speed;
        let (_, _, h, _) = observe(&self.world, self.servo_plate);
        self.shear_height = h;
        if let Some(k) = self.servo_plate
            && let Some(s) = self.world.plates[k].servo.as_mut()
        {
            s.max_speed = max_speed;
            s.approach = false;
            s.floor_speed = 0.0;
        }
    }

    /// Up to `max` steps at once where the stage logic looks at nothing but the plates between
    /// them (inside a stage of fixed length, or a compaction window), else one
    /// [`advance`](Self::advance). Bitwise the same as as
    /// many calls of `advance`; returns whether the run goes on, and how many calls of
    /// `advance` it stood for.
    pub fn advance_up_to(&mut self, max: u64) -> Result<(bool, u64), RunError> {
        let mut steps = match self.stages.get(self.stage) {
            _ if self.finished => 1,
            None | Some(Stage::ShearCompaction { .. }) => 1,
            // The steps before the window's last only add the plate's stress to its sum; the
            // last one, a single `advance`, decides.
            Some(Stage::Compaction { window_steps, .. }) => {
                max.min(window_steps.saturating_sub(self.window_n).saturating_sub(1))
            }
            Some(_) => max.min(self.stage_total.saturating_sub(self.stage_step)),
        };
        if let Some((at, _)) = self.inject_nan
            && at > self.world.step
        {
            steps = steps.min(at - self.world.step);
        }
        if steps < 2 {
            return Ok((self.advance()?, 1));
        }
        if let Some(Stage::Compaction { .. }) = self.stages.get(self.stage) {
            let (k, area) = self.window_plate();
            let (mut sum, mut n) = (self.window_sum, self.window_n);
            let result = self.advance_world_watching(steps, |plates| {
                sum += plates[k].normal_stress(area);
                n += 1;
            });
            (self.window_sum, self.window_n) = (sum, n);
            result?;
        } else {
            self.advance_world(steps)?;
        }
        self.inject_fault();
        Ok((!self.finished, steps))
    }

    /// The plate whose normal stress the compaction window averages, and the area it acts on.
    fn window_plate(&self) -> (usize, f64) {
        (
            self.servo_plate.unwrap_or(1),
            self.world.domain.area_normal_to(2),
        )
    }

    /// `steps` steps of the world at once, counted in the stage. As in `advance`, a step that
    /// fails its checks is not counted.
    pub(super) fn advance_world(&mut self, steps: u64) -> Result<(), RunError> {
        self.advance_world_watching(steps, |_| {})
    }

    /// [`advance_world`](Self::advance_world), handing `watch` the plates after each step.
    fn advance_world_watching(
        &mut self,
        steps: u64,
        watch: impl FnMut(&[crate::dem::walls::Plate]),
    ) -> Result<(), RunError> {
        let first = self.world.step;
        let result = self.world.advance_watching_plates(steps, watch);
        self.stage_step += self.world.step - first - result.is_err() as u64;
        Ok(result?)
    }

    /// The fault a test asked for, at its step.
    fn inject_fault(&mut self) {
        if let Some((at, i)) = self.inject_nan
            && self.world.step == at
        {
            self.world.vel[i] = glam::DVec3::splat(f64::NAN);
        }
    }

    /// Advances one step and the stage logic. Returns Ok(false) when the run is over.
    pub fn advance(&mut self) -> Result<bool, RunError> {
        if self.finished {
            return Ok(false);
        }
        if self.stage_step >= self.stage_total
            && !matches!(
                self.stages[self.stage],
                Stage::Compaction { .. } | Stage::ShearCompaction { .. }
            )
        {
            self.stage += 1;
            self.enter_stage();
            return Ok(!self.finished);
        }
        self.world.step()?;
        self.stage_step += 1;
        self.inject_fault();
        if let Stage::ShearCompaction { .. } = self.stages[self.stage] {
            return self.advance_shear_compaction();
        }
        if let Stage::Compaction {
            tolerance,
            window_steps,
            ..
        } = self.stages[self.stage]
            && self.compaction_test(tolerance, window_steps, self.stage_total)?
        {
            self.stage += 1;
            self.enter_stage();
        }
        Ok(!self.finished)
    }

    /// The stage logic of [`Stage::ShearCompaction`] after a step: strain, the compaction
    /// test until it is met, the end.
    fn advance_shear_compaction(&mut self) -> Result<bool, RunError> {
        let (_, _, h, _) = observe(&self.world, self.servo_plate);
        let dt = self.world.dt;
        let v = self
            .servo_plate
            .map_or(0.0, |k| self.world.plates[k].velocity.y);
        let Stage::ShearCompaction {
            tolerance,
            window_steps,
            max_steps,
            strain,
            strain_so_far,
            compacted,
            ..
        } = &mut self.stages[self.stage]
        else {
            return Ok(!self.finished);
        };
        if h > 0.0 {
            *strain_so_far += v * dt / h;
        }
        let (tolerance, window_steps, max_steps) = (*tolerance, *window_steps, *max_steps);
        let done = *strain_so_far >= *strain;
        let compacted = *compacted;
        if !compacted && self.compaction_test(tolerance, window_steps, max_steps)? {
            self.compacted_while_shearing();
        }
        if done {
            self.stage += 1;
            self.enter_stage();
        }
        Ok(!self.finished)
    }

    /// One step of the compaction test: the window mean of the wall pressure against P. True
    /// when it is met now; reaching `max_steps` first is a stall.
    fn compaction_test(
        &mut self,
        tolerance: f64,
        window_steps: u64,
        max_steps: u64,
    ) -> Result<bool, RunError> {
        let (k, area) = self.window_plate();
        let target = self.world.plates[k].servo.map_or(0.0, |s| s.pressure);
        self.window_sum += self.world.plates[k].normal_stress(area);
        self.window_n += 1;
        if self.window_n < window_steps {
            return Ok(false);
        }
        let mean = self.window_sum / self.window_n as f64;
        self.window_sum = 0.0;
        self.window_n = 0;
        // Two consecutive windows on target: the plate has settled, not just passed by.
        if (mean - target).abs() <= tolerance * target {
            self.good_windows += 1;
        } else {
            self.good_windows = 0;
        }
        if self.good_windows >= 2 {
            self.compaction_steps = Some(self.stage_step);
            return Ok(true);
        }
        if self.stage_step >= max_steps {
            return Err(RunError::CompactionStalled {
                steps: self.stage_step,
                p_mean: mean,
                target,
                tolerance: 100.0 * tolerance,
            });
        }
        Ok(false)
    }
}
