//! What the simulation thread publishes: the [`SimFrame`] with its snapshot, the time series
//! the window plots ([`Series`]) and the latest tessellation by grain id ([`GrainCells`]).

use super::sync::SharedLog;
use crate::observe::{SeriesRow, StageKind, SteadyState};
use crate::render::view::ColorBy;
use crate::scene::Scene;
use crate::snapshot::Snapshot;
use std::sync::Arc;
use std::time::Duration;

/// Time series the window plots.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub rows: SharedLog<SeriesRow>,
    /// (time s, mean LFFS of the flowing grains).
    pub lffs: SharedLog<[f64; 2]>,
    /// Latest LFFS profile: (height above the bottom plate in d, mean LFFS).
    pub lffs_profile: Vec<[f64; 2]>,
    /// Live parameter changes, marked on the time plots.
    pub marks: Vec<Mark>,
    /// The steady state of the shear since the last mark, once it is reached.
    pub steady_after_mark: Option<SteadyState>,
}

/// A live parameter change: when it was made, and what it set.
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    /// Simulated time, s.
    pub time: f64,
    /// E.g. "P (Pa) = 20000".
    pub label: String,
}

/// The simulation's latest tessellation, by grain id. While the simulation runs the window
/// colours LFFS and φ_local with these rather than tessellating every picture again (a second
/// tessellation per picture, 20 ms of CPU on two cores).
#[derive(Debug)]
pub struct GrainCells {
    pub step: u64,
    /// `by_id[id]` = (LFFS, φ_local); NaN for empty cells and for ids of no grain.
    by_id: Vec<[f64; 2]>,
}

impl GrainCells {
    /// From the grains `ids` (in snapshot order) and their values in the same order.
    pub fn new(step: u64, ids: &[u32], lffs: &[f64], packing: &[f64]) -> GrainCells {
        let len = ids.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
        // Ids are dense here (0..n); sparse ones would make a huge table: keep none, so every
        // picture tessellates for itself.
        if len > 16 * ids.len() + 1024 {
            return GrainCells {
                step,
                by_id: Vec::new(),
            };
        }
        let mut by_id = vec![[f64::NAN; 2]; len];
        for ((&id, &l), &p) in ids.iter().zip(lffs).zip(packing) {
            by_id[id as usize] = [l, p];
        }
        GrainCells { step, by_id }
    }

    /// Values of `field` (LFFS or φ_local) for the grains of `s` in its order; `None` for other
    /// fields or when a grain of `s` has no entry.
    pub fn values_for(&self, s: &Snapshot, field: ColorBy) -> Option<Vec<f64>> {
        let k = match field {
            ColorBy::Lffs => 0,
            ColorBy::LocalPacking => 1,
            _ => return None,
        };
        s.ids[..s.n_free]
            .iter()
            .map(|&id| self.by_id.get(id as usize).map(|v| v[k]))
            .collect()
    }
}

/// What the simulation thread publishes.
#[derive(Clone, Debug)]
pub struct SimFrame {
    pub snapshot: Arc<Snapshot>,
    pub series: Arc<Series>,
    /// The last `RunFor` that ended: its id, the steps it ran and how long they took.
    pub ran_for: Option<(u32, u64, Duration)>,
    /// The latest tessellation, and how many steps apart tessellations are.
    pub cells: Option<Arc<GrainCells>>,
    pub tess_every: u64,
    pub running: bool,
    /// Last error or caught panic of the simulation (it is paused then).
    pub error: Option<String>,
    /// The stage being run; `None` once the run is finished.
    pub stage: Option<StageKind>,
    pub strain: f64,
    /// The strain target of the scene's last shear stage (where a headless run stops).
    pub strain_target: Option<f64>,
    /// The shear has gone past its strain target and goes on (the explorer's flow).
    pub past_target: bool,
    /// Reset comes back to a saved state (a checkpoint or the compacted default), not to the
    /// scene's loose start.
    pub resets_to_state: bool,
    /// Simulation speed over the last second of running, steps/s.
    pub steps_per_s: f64,
    pub steps_per_frame: u32,
    pub scene_name: String,
    /// The scene as it will be built at the next reset (parameters included).
    pub scene: Arc<Scene>,
    /// Parameters changed since the last build that need a reset.
    pub pending_reset: bool,
}
