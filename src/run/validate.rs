//! Invariants of a run state, checked before a loaded checkpoint takes its first step: the
//! world's own (see `dem::invariants`), the constants its scene text fixes, and the stage
//! logic's counters.
// `!(a > b)` on purpose: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

use super::{RunState, SeriesRow};
use crate::dem::invariants::InvalidState;
use crate::scene::{Scene, Stage};
use glam::DVec3;

fn bad(reason: String) -> InvalidState {
    InvalidState::Inconsistent(reason)
}

fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

impl RunState {
    /// Checks every invariant of a state the driver could have written.
    pub fn validate(&self) -> Result<(), InvalidState> {
        self.world.check_invariants()?;
        let scene = Scene::parse(&self.scene_text, &self.scene_file)
            .map_err(|e| bad(format!("its scene text does not parse: {e}")))?;
        self.check_scene(&scene)?;
        self.check_stages(&scene)?;
        self.check_series()
    }

    /// The constants that the scene text fixes are the world's.
    fn check_scene(&self, scene: &Scene) -> Result<(), InvalidState> {
        let w = &self.world;
        if w.material != scene.material() {
            return Err(bad(format!(
                "material {:?} is not the scene's {:?}",
                w.material,
                scene.material()
            )));
        }
        let origin = DVec3::from_array(scene.domain.origin);
        let hi = origin + DVec3::from_array(scene.domain.size);
        if w.domain.lo != origin || w.domain.hi != hi || w.domain.periodic != scene.domain.periodic
        {
            return Err(bad(format!(
                "box {:?} is not the scene's ({origin} to {hi}, periodic {:?})",
                w.domain, scene.domain.periodic
            )));
        }
        if w.gravity != DVec3::from_array(scene.domain.gravity) {
            return Err(bad(format!("gravity {} is not the scene's", w.gravity)));
        }
        let c = &scene.checks;
        let l = &w.limits;
        if !same_bits(l.max_overlap_ratio, c.max_overlap_ratio)
            || !same_bits(l.max_energy_factor, c.max_energy_factor)
            || l.check_interval != c.every.max(1)
        {
            return Err(bad(format!("limits {l:?} are not the scene's [checks]")));
        }
        if let Some(dt) = scene.time.dt
            && !same_bits(dt, w.dt)
        {
            return Err(bad(format!("dt {} s is not the scene's {dt} s", w.dt)));
        }
        let grains =
            scene.grains.list.len() + scene.grains.generate.as_ref().map_or(0, |g| g.count);
        if w.n_free != grains {
            return Err(bad(format!("{} grains, the scene has {grains}", w.n_free)));
        }
        match (&scene.shear, self.servo_plate) {
            (None, None) => {}
            (Some(s), Some(k)) => {
                let servo = w
                    .plates
                    .get(k)
                    .filter(|_| k < 2 && w.plates.len() >= 2)
                    .and_then(|p| p.servo)
                    .ok_or_else(|| bad(format!("servo plate {k} is not a servoed plate of two")))?;
                // The pressure is not compared: the explorer may change it.
                if !same_bits(servo.gain, s.servo_gain)
                    || servo.form != s.servo_form
                    || !same_bits(servo.area, w.domain.area_normal_to(2))
                {
                    return Err(bad(format!("servo {servo:?} is not the scene's [shear]")));
                }
            }
            (s, k) => {
                return Err(bad(format!(
                    "servo plate {k:?} for a scene {} [shear]",
                    if s.is_some() { "with" } else { "without" }
                )));
            }
        }
        Ok(())
    }

    /// Stage index, step counters and the compaction window as the stage logic leaves them.
    fn check_stages(&self, scene: &Scene) -> Result<(), InvalidState> {
        let w = &self.world;
        // The explorer may halt a run anywhere: finished without its last stage done.
        if self.stage > self.stages.len() || (self.stage == self.stages.len() && !self.finished) {
            return Err(bad(format!(
                "stage {} of {} (finished: {})",
                self.stage,
                self.stages.len(),
                self.finished
            )));
        }
        // The scene's stages for this dt (the explorer may change the shear velocity).
        let planned = scene.stages(w.dt);
        let same = planned.len() == self.stages.len()
            && planned.iter().zip(&self.stages).all(|(a, b)| match (a, b) {
                (
                    Stage::Shear {
                        strain, max_speed, ..
                    },
                    Stage::Shear {
                        strain: s,
                        max_speed: m,
                        ..
                    },
                ) => same_bits(*strain, *s) && same_bits(*max_speed, *m),
                // Its velocity may be changed live; its strain so far and its compaction test
                // are its progress.
                (
                    Stage::ShearCompaction {
                        tolerance,
                        window_steps,
                        max_steps,
                        compaction_max_speed,
                        strain,
                        max_speed,
                        ..
                    },
                    Stage::ShearCompaction {
                        tolerance: t,
                        window_steps: ws,
                        max_steps: ms,
                        compaction_max_speed: c,
                        strain: s,
                        max_speed: m,
                        ..
                    },
                ) => {
                    same_bits(*tolerance, *t)
                        && window_steps == ws
                        && max_steps == ms
                        && same_bits(*compaction_max_speed, *c)
                        && same_bits(*strain, *s)
                        && same_bits(*max_speed, *m)
                }
                _ => a == b,
            });
        if !same {
            return Err(bad(format!(
                "stages {:?} are not the scene's {planned:?}",
                self.stages
            )));
        }
        for (k, st) in self.stages.iter().enumerate() {
            let ok = match *st {
                Stage::Compaction {
                    tolerance,
                    window_steps,
                    max_speed,
                    ..
                } => {
                    tolerance > 0.0
                        && tolerance.is_finite()
                        && window_steps >= 1
                        && max_speed >= 0.0
                        && max_speed.is_finite()
                        && self.servo_plate.is_some()
                }
                Stage::Shear {
                    strain,
                    velocity,
                    max_speed,
                } => [strain, velocity, max_speed]
                    .iter()
                    .all(|x| *x >= 0.0 && x.is_finite()),
                Stage::Free { .. } => true,
                Stage::ShearCompaction {
                    tolerance,
                    window_steps,
                    compaction_max_speed,
                    strain,
                    velocity,
                    max_speed,
                    strain_so_far,
                    ..
                } => {
                    tolerance > 0.0
                        && tolerance.is_finite()
                        && window_steps >= 1
                        && self.servo_plate.is_some()
                        && [
                            compaction_max_speed,
                            strain,
                            velocity,
                            max_speed,
                            strain_so_far,
                        ]
                        .iter()
                        .all(|x| *x >= 0.0 && x.is_finite())
                }
            };
            if !ok {
                return Err(bad(format!("stage {k} is out of range: {st:?}")));
            }
        }
        if self.stage_step > w.step
            || self.shear_start_step > w.step
            || self.compaction_steps.is_some_and(|c| c > w.step)
        {
            return Err(bad(format!(
                "step counters (stage {}, shear start {}, compaction {:?}) run past step {}",
                self.stage_step, self.shear_start_step, self.compaction_steps, w.step
            )));
        }
        if !(self.shear_start_time.is_finite()
            && self.shear_start_time >= 0.0
            && self.shear_start_time <= w.time)
            || !(self.shear_height.is_finite() && self.shear_height >= 0.0)
            || !self.window_sum.is_finite()
        {
            return Err(bad(format!(
                "shear start time {}, height {}, window sum {} out of range",
                self.shear_start_time, self.shear_height, self.window_sum
            )));
        }
        let Some(st) = self.stages.get(self.stage) else {
            return Ok(());
        };
        let (total, step_cap) = match *st {
            Stage::Compaction {
                window_steps,
                max_steps,
                ..
            } => {
                if self.window_n >= window_steps || self.good_windows > 1 {
                    return Err(bad(format!(
                        "compaction window {} of {window_steps} steps, {} good windows",
                        self.window_n, self.good_windows
                    )));
                }
                // The stall is only noticed at a window's end.
                (max_steps, max_steps.saturating_add(window_steps))
            }
            // Its planned length follows from the velocity when the stage began, which the
            // explorer may have changed since.
            Stage::Shear { .. } => (self.stage_total, self.stage_total),
            Stage::Free { steps } => (steps, steps),
            // It ends on its strain; until its compaction test is met, the test's cap holds.
            Stage::ShearCompaction {
                window_steps,
                max_steps,
                compacted,
                ..
            } => {
                if !compacted && (self.window_n >= window_steps || self.good_windows > 1) {
                    return Err(bad(format!(
                        "compaction window {} of {window_steps} steps, {} good windows",
                        self.window_n, self.good_windows
                    )));
                }
                let cap = if compacted {
                    u64::MAX
                } else {
                    max_steps.saturating_add(window_steps)
                };
                (max_steps, cap)
            }
        };
        if self.stage_total != total || self.stage_step > step_cap {
            return Err(bad(format!(
                "stage {} at step {} of {} (its stage gives {total})",
                self.stage, self.stage_step, self.stage_total
            )));
        }
        let past_compaction = self.stages[..self.stage]
            .iter()
            .any(|s| matches!(s, Stage::Compaction { .. } | Stage::ShearCompaction { .. }))
            || matches!(
                self.stages.get(self.stage),
                Some(Stage::ShearCompaction {
                    compacted: true,
                    ..
                })
            );
        if past_compaction != self.compaction_steps.is_some() {
            return Err(bad(format!(
                "compaction steps {:?} at stage {}",
                self.compaction_steps, self.stage
            )));
        }
        Ok(())
    }

    /// Rows in step order, none past the state, every value finite.
    fn check_series(&self) -> Result<(), InvalidState> {
        let mut last: Option<&SeriesRow> = None;
        for (k, r) in self.series.iter().enumerate() {
            // Every cell of the row's schema (step and stage code are finite by type).
            let finite = crate::io::table::values(r).is_ok_and(|v| v.iter().all(|x| x.is_finite()));
            let ordered = last.is_none_or(|l| l.step < r.step && l.stage.code() <= r.stage.code());
            if !finite || !ordered || r.step > self.world.step {
                return Err(bad(format!(
                    "time-series row {k} is out of order or range: {r:?}"
                )));
            }
            last = Some(r);
        }
        Ok(())
    }
}

impl crate::io::checkpoint::Payload for RunState {
    const KIND: [u8; 4] = *b"RUN_";
    fn validate(&self) -> Result<(), String> {
        RunState::validate(self).map_err(|e| e.to_string())
    }
}
