//! The state of a run: the world, its stages and where it stands in them, the series so far.

use super::{SeriesRow, StageKind, coordination, observe};
use crate::dem::World;
use crate::io::Csv;
use crate::scene::{Built, Stage};
use crate::snapshot::Snapshot;
use serde::{Deserialize, Serialize};

/// The whole state of a run: enough to continue bitwise-exactly from a checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    pub scene_file: String,
    pub scene_text: String,
    pub world: World,
    pub stages: Vec<Stage>,
    pub stage: usize,
    pub stage_step: u64,
    /// Planned steps of the current stage (compaction: its cap).
    pub stage_total: u64,
    pub servo_plate: Option<usize>,
    pub(super) window_sum: f64,
    pub(super) window_n: u64,
    pub(super) good_windows: u32,
    pub shear_start_time: f64,
    pub shear_start_step: u64,
    pub shear_height: f64,
    pub compaction_steps: Option<u64>,
    pub series: Vec<SeriesRow>,
    pub finished: bool,
    /// Fault injection for tests: make grain `.1`'s velocity NaN right after step `.0`.
    #[serde(skip)]
    pub inject_nan: Option<(u64, usize)>,
}

impl RunState {
    pub fn new(built: Built, scene_file: &str, scene_text: &str) -> RunState {
        let mut s = RunState {
            scene_file: scene_file.to_string(),
            scene_text: scene_text.to_string(),
            world: built.world,
            stages: built.stages,
            stage: 0,
            stage_step: 0,
            stage_total: 0,
            servo_plate: built.servo_plate,
            window_sum: 0.0,
            window_n: 0,
            good_windows: 0,
            shear_start_time: 0.0,
            shear_start_step: 0,
            shear_height: 0.0,
            compaction_steps: None,
            series: vec![],
            finished: false,
            inject_nan: None,
        };
        s.enter_stage();
        s
    }

    /// The kind of the current stage; past the last stage, `Free` (the kind rows carry then).
    pub fn stage_kind(&self) -> StageKind {
        self.stages
            .get(self.stage)
            .map_or(StageKind::Free, Stage::kind)
    }

    /// The stage being run, `None` once the run is finished.
    pub fn active_stage(&self) -> Option<StageKind> {
        (!self.finished).then(|| self.stage_kind())
    }

    /// Sets the confining pressure P of every servo plate, at once.
    pub fn set_pressure(&mut self, pressure: f64) {
        for plate in self.world.plates.iter_mut() {
            if let Some(s) = plate.servo.as_mut() {
                s.pressure = pressure;
            }
        }
    }

    /// Sets the shear velocity of every shear stage, and of the plate when shearing now.
    pub fn set_shear_velocity(&mut self, velocity: f64) {
        let in_shear = matches!(
            self.stages.get(self.stage),
            Some(Stage::Shear { .. } | Stage::ShearCompaction { .. })
        );
        for stage in self.stages.iter_mut() {
            if let Stage::Shear { velocity: v, .. } | Stage::ShearCompaction { velocity: v, .. } =
                stage
            {
                *v = velocity;
            }
        }
        if in_shear && let Some(k) = self.servo_plate {
            self.world.plates[k].velocity.y = velocity;
        }
    }

    /// Ends the run where it stands (its state is kept for inspection but not run on).
    pub fn halt(&mut self) {
        self.finished = true;
    }

    /// Shear strain of the shear stage so far (its final value once a run ends in shear).
    pub fn strain(&self) -> f64 {
        if let Some(Stage::ShearCompaction { strain_so_far, .. }) = self.stages.get(self.stage) {
            return *strain_so_far;
        }
        if self.finished
            && let Some(Stage::ShearCompaction { strain_so_far, .. }) = self.stages.last()
        {
            return *strain_so_far;
        }
        let sheared_last = self.finished && matches!(self.stages.last(), Some(Stage::Shear { .. }));
        if (self.stage_kind() == StageKind::Shear || sheared_last) && self.shear_height > 0.0 {
            let v = self
                .servo_plate
                .map_or(0.0, |k| self.world.plates[k].velocity.y);
            v * (self.world.time - self.shear_start_time) / self.shear_height
        } else {
            0.0
        }
    }

    /// The time-series row of the state now.
    pub fn row(&self) -> SeriesRow {
        let (p, tau, h, phi) = observe(&self.world, self.servo_plate);
        SeriesRow {
            step: self.world.step,
            time: self.world.time,
            stage: self.stage_kind(),
            strain: self.strain(),
            p_wall: p,
            height: h,
            tau,
            mu_eff: if p > 0.0 { tau / p } else { 0.0 },
            kinetic: self.world.kinetic_energy(),
            coordination: coordination(&self.world),
            phi,
            plate_vz: self
                .servo_plate
                .map_or(0.0, |k| self.world.plates[k].velocity.z),
        }
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot::from_world(&self.world)
    }

    pub fn series_csv(&self) -> Csv {
        crate::observe::series_csv(&self.series)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{DEFAULT_SCENE, Scene};

    #[test]
    fn live_settings_reach_the_servo_the_stages_and_the_plate() {
        let scene = Scene::parse(DEFAULT_SCENE, "default.toml").unwrap();
        let (mut s, _) = crate::run::start(&scene, "default.toml", DEFAULT_SCENE).unwrap();
        let k = s.servo_plate.unwrap();
        assert_eq!(s.stage_kind(), StageKind::Compaction);
        s.set_pressure(2.5e4);
        assert_eq!(s.world.plates[k].servo.unwrap().pressure, 2.5e4);
        // Compacting: the shear stage takes the new speed, the plate does not move yet.
        s.set_shear_velocity(0.25);
        assert!(matches!(s.stages[1], Stage::Shear { velocity, .. } if velocity == 0.25));
        assert_eq!(s.world.plates[k].velocity.y, 0.0);
        // Shearing: the plate takes it at once.
        s.stage = 1;
        s.enter_stage();
        assert_eq!(s.world.plates[k].velocity.y, 0.25);
        s.set_shear_velocity(0.5);
        assert_eq!(s.world.plates[k].velocity.y, 0.5);
        assert_eq!(s.active_stage(), Some(StageKind::Shear));
        s.halt();
        assert_eq!(s.active_stage(), None);
    }
}
