//! The scene file's schema: the TOML tables and their defaults, read through serde (unknown keys
//! are refused by name).

use crate::dem::stability::Limits;
use crate::dem::walls::ServoForm;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub material: MaterialSpec,
    pub domain: DomainSpec,
    pub grains: GrainsSpec,
    #[serde(default)]
    pub walls: Option<WallsSpec>,
    #[serde(default)]
    pub shear: Option<ShearSpec>,
    #[serde(default)]
    pub time: TimeSpec,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub checks: ChecksSpec,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub density: f64,
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub restitution: f64,
    /// Defaults to `restitution` (the seed's ε_t = ε_n).
    #[serde(default)]
    pub tangential_restitution: Option<f64>,
    pub friction: f64,
    /// Reserved for a rolling-resistance model; the seed has none, so only 0 is accepted.
    #[serde(default)]
    pub rolling_friction: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Box edge lengths, m.
    pub size: [f64; 3],
    #[serde(default)]
    pub origin: [f64; 3],
    pub periodic: [bool; 3],
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Verlet skin as a share of the smallest diameter.
    #[serde(default = "default_skin")]
    pub skin: f64,
}

/// 0.15 d_min: the fastest skin for steady plane shear in `fivefold bench shear`; a longer-lived
/// list (the carried displacement test, `dem::neighbor::Carry`) against a few more listed pairs.
fn default_skin() -> f64 {
    0.15
}

#[derive(Clone, Debug, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct GrainsSpec {
    #[serde(default)]
    pub generate: Option<GenerateSpec>,
    #[serde(default)]
    pub list: Vec<GrainSpec>,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DiameterIs {
    /// `diameter` is the small grains' diameter.
    Small,
    /// `diameter` is the number-weighted mean diameter.
    Mean,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSpec {
    pub count: usize,
    pub diameter: f64,
    pub diameter_is: DiameterIs,
    #[serde(default = "one")]
    pub size_ratio: f64,
    #[serde(default = "half")]
    pub small_fraction: f64,
    pub seed: u64,
    /// Insertion region; defaults to the space between the walls (or the whole box).
    #[serde(default)]
    pub region_lo: Option<[f64; 3]>,
    #[serde(default)]
    pub region_hi: Option<[f64; 3]>,
    #[serde(default = "default_attempts")]
    pub attempts: usize,
    /// Random initial velocities with this r.m.s. per component, m/s (a granular gas).
    #[serde(default)]
    pub speed: f64,
}

impl GenerateSpec {
    /// The small grains' radius, m, whichever diameter `diameter` names.
    pub fn small_radius(&self) -> f64 {
        match self.diameter_is {
            DiameterIs::Small => 0.5 * self.diameter,
            DiameterIs::Mean => crate::dem::packing::small_radius_from_mean_diameter(
                self.diameter,
                self.size_ratio,
                self.small_fraction,
            ),
        }
    }

    /// The grains' total volume, m³ (number-weighted mixture of small and large spheres).
    pub fn solid_volume(&self) -> f64 {
        use crate::dem::material::sphere_volume;
        let rs = self.small_radius();
        let f = self.small_fraction;
        let mean = f * sphere_volume(rs) + (1.0 - f) * sphere_volume(rs * self.size_ratio);
        self.count as f64 * mean
    }
}

fn one() -> f64 {
    1.0
}
fn half() -> f64 {
    0.5
}
fn default_attempts() -> usize {
    20_000
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GrainSpec {
    pub position: [f64; 3],
    pub radius: f64,
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub omega: [f64; 3],
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WallKind {
    /// Monolayers of glued spheres at the bottom and top of z (the seed's plates).
    Rough,
    /// Flat planes at both ends of every bounded axis.
    Flat,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WallsSpec {
    pub kind: WallKind,
    /// Spacing of the glued spheres' triangular lattice as a share of the small grain diameter.
    #[serde(default = "one")]
    pub spacing: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShearSpec {
    /// Confining pressure P, Pa.
    pub pressure: f64,
    /// Shear speed of the top plate along +y, m/s.
    pub velocity: f64,
    /// Servo gain η, m/(s·Pa).
    pub servo_gain: f64,
    /// Servo speed limit during shear, m/s.
    pub servo_max_speed: f64,
    #[serde(default)]
    pub servo_form: ServoForm,
    /// Servo speed limit during compaction, m/s.
    pub compaction_max_speed: f64,
    /// Compaction ends when the window mean of P_w is within this share of P.
    #[serde(default = "default_tolerance")]
    pub compaction_tolerance: f64,
    /// Window of the compaction test, s.
    #[serde(default = "default_window")]
    pub compaction_window: f64,
    /// Give up compaction after this long, s.
    #[serde(default = "default_compaction_time")]
    pub compaction_max_time: f64,
    /// Shear strain γ = v t / H to run after compaction (with `start = "with_compaction"`:
    /// γ = ∫ v / H dt from step 0).
    pub strain: f64,
    /// When the plate starts to shear: after compaction (the default), or from step 0 while
    /// the servo compacts the generated packing (`"with_compaction"`).
    #[serde(default, skip_serializing_if = "ShearStart::is_default")]
    pub start: ShearStart,
}

/// When the top plate starts to shear.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShearStart {
    #[default]
    AfterCompaction,
    WithCompaction,
}

impl ShearStart {
    fn is_default(&self) -> bool {
        *self == ShearStart::AfterCompaction
    }
}

fn default_tolerance() -> f64 {
    0.02
}
fn default_window() -> f64 {
    0.01
}
fn default_compaction_time() -> f64 {
    5.0
}

#[derive(Clone, Debug, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Fixed step, s; omitted → automatic (SPEC §3).
    #[serde(default)]
    pub dt: Option<f64>,
    /// Share of the Rayleigh time used by the automatic step.
    #[serde(default)]
    pub rayleigh_fraction: Option<f64>,
    /// Largest impact speed expected, m/s (sets the contact-time limit); omitted → derived.
    #[serde(default)]
    pub expected_speed: Option<f64>,
    /// Simulated time for scenes without a shear stage, s.
    #[serde(default)]
    pub duration: Option<f64>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output folder; defaults to `out/<name>`.
    #[serde(default)]
    pub dir: Option<PathBuf>,
    /// Steps between time-series rows (0: none).
    #[serde(default = "default_series")]
    pub timeseries_every: u64,
    /// Steps between LAMMPS-style dumps (0: none).
    #[serde(default)]
    pub dump_every: u64,
    /// Steps between VTK frames for ParaView (`vtk/{grains,plates,contacts}_<step>.vtp` and
    /// their `.pvd` collections); 0: none.
    #[serde(default)]
    pub vtk_every: u64,
    /// Steps between checkpoints (0: no step interval).
    #[serde(default)]
    pub checkpoint_every: u64,
    /// Minutes of wall time between checkpoints, beside any step interval (0: none), so that a
    /// killed run loses at most this much work.
    #[serde(default = "default_checkpoint_minutes")]
    pub checkpoint_minutes: f64,
    /// Steps between full snapshots (`snap.<step>.bin`, read by `fivefold analyze`); 0: none.
    #[serde(default)]
    pub snapshot_every: u64,
    /// Snapshots only during shear (after compaction).
    #[serde(default = "yes")]
    pub snapshot_shear_only: bool,
    /// Steps between rows of `energy.csv` (plate work, dissipation by mechanism and network,
    /// kinetic and elastic energy); 0: the energy ledger stays off and costs nothing.
    #[serde(default)]
    pub energy_every: u64,
}

fn yes() -> bool {
    true
}

fn default_series() -> u64 {
    200
}

fn default_checkpoint_minutes() -> f64 {
    5.0
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            dir: None,
            timeseries_every: default_series(),
            dump_every: 0,
            vtk_every: 0,
            checkpoint_every: 0,
            checkpoint_minutes: default_checkpoint_minutes(),
            snapshot_every: 0,
            snapshot_shear_only: true,
            energy_every: 0,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChecksSpec {
    #[serde(default = "default_overlap")]
    pub max_overlap_ratio: f64,
    #[serde(default = "default_energy")]
    pub max_energy_factor: f64,
    #[serde(default = "default_check_every")]
    pub every: u64,
}

fn default_overlap() -> f64 {
    Limits::default().max_overlap_ratio
}
fn default_energy() -> f64 {
    Limits::default().max_energy_factor
}
fn default_check_every() -> u64 {
    Limits::default().check_interval
}

impl Default for ChecksSpec {
    fn default() -> Self {
        ChecksSpec {
            max_overlap_ratio: default_overlap(),
            max_energy_factor: default_energy(),
            every: default_check_every(),
        }
    }
}
