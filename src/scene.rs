//! Scene files: the TOML schema, its validation, and the world it builds.
//!
//! A scene names what exists; what it does not name is not computed (no tangential history when
//! μ = 0, no rotation when nothing can torque, no wall code in a fully periodic box).

use crate::dem::packing::{
    PackingError, bidisperse_radii, random_sequential, small_radius_from_mean_diameter,
    triangular_monolayer,
};
use crate::dem::stability::{Limits, TimeStep, choose_time_step};
use crate::dem::walls::{PlaneWall, Plate, Servo, ServoForm};
use crate::dem::{Domain, Material, World};
use crate::observe::StageKind;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The scene that `fivefold` runs when given no file.
pub const DEFAULT_SCENE: &str = include_str!("../configs/default.toml");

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

/// 0.15 d_min: in steady plane shear the list then lasts ~55 steps (the carried displacement
/// test, `dem::neighbor::Carry`) for 10 % more listed pairs than 0.1 d_min, the fastest of
/// 0.1 / 0.15 / 0.2 / 0.25 in `fivefold bench shear`.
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
    /// Steps between checkpoints (0: only at the end).
    #[serde(default)]
    pub checkpoint_every: u64,
    /// Steps between full snapshots (`snap.<step>.bin`, read by `fivefold analyze`); 0: none.
    #[serde(default)]
    pub snapshot_every: u64,
    /// Snapshots only during shear (after compaction).
    #[serde(default = "yes")]
    pub snapshot_shear_only: bool,
}

fn yes() -> bool {
    true
}

fn default_series() -> u64 {
    200
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            dir: None,
            timeseries_every: default_series(),
            dump_every: 0,
            checkpoint_every: 0,
            snapshot_every: 0,
            snapshot_shear_only: true,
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

/// A scene problem, naming the file, the key and the reason.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read: {err}")]
    Io { file: String, err: std::io::Error },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: `{key}`: {reason}")]
    Invalid {
        file: String,
        key: String,
        reason: String,
    },
    #[error("{file}: grains: {err}")]
    Packing { file: String, err: PackingError },
    #[error("{file}: `time.dt`: {err}")]
    TimeStep {
        file: String,
        err: crate::dem::stability::TimeStepError,
    },
}

/// What the run driver does with a built world.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Stage {
    /// Servo the top plate until the window mean of P_w is within `tolerance` of P.
    Compaction {
        tolerance: f64,
        window_steps: u64,
        max_steps: u64,
        max_speed: f64,
    },
    /// Shear the top plate at `velocity` for `strain`.
    Shear {
        strain: f64,
        velocity: f64,
        max_speed: f64,
    },
    /// Plain integration for `steps`.
    Free { steps: u64 },
    /// Shear from the first step while the servo compacts (`shear.start =
    /// "with_compaction"`): the compaction test runs alongside; once it is met the servo takes
    /// the shear settings. Ends when `strain_so_far` (∫ v / H dt since the stage began)
    /// reaches `strain`.
    ShearCompaction {
        tolerance: f64,
        window_steps: u64,
        max_steps: u64,
        compaction_max_speed: f64,
        strain: f64,
        velocity: f64,
        max_speed: f64,
        strain_so_far: f64,
        compacted: bool,
    },
}

impl Stage {
    pub fn kind(&self) -> StageKind {
        match self {
            Stage::Compaction { .. } => StageKind::Compaction,
            Stage::Shear { .. } => StageKind::Shear,
            Stage::Free { .. } => StageKind::Free,
            Stage::ShearCompaction { compacted, .. } => {
                if *compacted {
                    StageKind::Shear
                } else {
                    StageKind::Compaction
                }
            }
        }
    }
}

/// A built scene: the world, its stages, the chosen time step, where outputs go.
#[derive(Debug)]
pub struct Built {
    pub world: World,
    pub stages: Vec<Stage>,
    pub time_step: TimeStep,
    pub out_dir: PathBuf,
    /// Normal-stress plate (top) index, when there is one.
    pub servo_plate: Option<usize>,
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|err| SceneError::Io {
            file: file.clone(),
            err,
        })?;
        Scene::parse(&text, &file)
    }

    /// Parses and validates scene text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        })?;
        scene.validate(file)?;
        Ok(scene)
    }

    pub fn material(&self) -> Material {
        Material {
            density: self.material.density,
            youngs_modulus: self.material.youngs_modulus,
            poisson_ratio: self.material.poisson_ratio,
            restitution: self.material.restitution,
            tangential_restitution: self
                .material
                .tangential_restitution
                .unwrap_or(self.material.restitution),
            friction: self.material.friction,
        }
    }

    /// Checks every value against its physical range.
    pub fn validate(&self, file: &str) -> Result<(), SceneError> {
        let bad = |key: &str, reason: String| -> Result<(), SceneError> {
            Err(SceneError::Invalid {
                file: file.to_string(),
                key: key.to_string(),
                reason,
            })
        };
        let m = &self.material;
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(m.density) {
            return bad(
                "material.density",
                format!("must be > 0 kg/m³, got {}", m.density),
            );
        }
        if !pos(m.youngs_modulus) {
            return bad(
                "material.youngs_modulus",
                format!("must be > 0 Pa, got {}", m.youngs_modulus),
            );
        }
        if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
            return bad(
                "material.poisson_ratio",
                format!("must lie in (−1, 0.5), got {}", m.poisson_ratio),
            );
        }
        if !(m.restitution > 0.0 && m.restitution <= 1.0) {
            return bad(
                "material.restitution",
                format!("must lie in (0, 1], got {}", m.restitution),
            );
        }
        if let Some(et) = m.tangential_restitution
            && !(et > 0.0 && et <= 1.0)
        {
            return bad(
                "material.tangential_restitution",
                format!("must lie in (0, 1], got {et}"),
            );
        }
        if !(m.friction >= 0.0 && m.friction.is_finite()) {
            return bad(
                "material.friction",
                format!("must be ≥ 0, got {}", m.friction),
            );
        }
        if m.rolling_friction != 0.0 {
            return bad(
                "material.rolling_friction",
                "rolling resistance is not modelled yet (the seed has none); only 0 is accepted"
                    .into(),
            );
        }
        let d = &self.domain;
        for k in 0..3 {
            if !pos(d.size[k]) {
                return bad(
                    "domain.size",
                    format!("every edge must be > 0 m, got {:?}", d.size),
                );
            }
            if !d.origin[k].is_finite() || !d.gravity[k].is_finite() {
                return bad("domain", "origin and gravity must be finite".into());
            }
        }
        if !(d.skin > 0.0 && d.skin <= 1.0) {
            return bad(
                "domain.skin",
                format!(
                    "must lie in (0, 1] (share of the smallest diameter), got {}",
                    d.skin
                ),
            );
        }
        let g = &self.grains;
        if g.generate.is_none() && g.list.is_empty() {
            return bad(
                "grains",
                "give either [grains.generate] or at least one [[grains.list]] entry".into(),
            );
        }
        if let Some(gen_) = &g.generate {
            if gen_.count == 0 {
                return bad("grains.generate.count", "must be ≥ 1".into());
            }
            if !pos(gen_.diameter) {
                return bad(
                    "grains.generate.diameter",
                    format!("must be > 0 m, got {}", gen_.diameter),
                );
            }
            if !(gen_.size_ratio >= 1.0 && gen_.size_ratio.is_finite()) {
                return bad(
                    "grains.generate.size_ratio",
                    format!("must be ≥ 1 (large/small), got {}", gen_.size_ratio),
                );
            }
            if !(0.0..=1.0).contains(&gen_.small_fraction) {
                return bad(
                    "grains.generate.small_fraction",
                    format!("must lie in [0, 1], got {}", gen_.small_fraction),
                );
            }
            if !(gen_.speed >= 0.0 && gen_.speed.is_finite()) {
                return bad(
                    "grains.generate.speed",
                    format!("must be ≥ 0, got {}", gen_.speed),
                );
            }
        }
        for (k, gr) in g.list.iter().enumerate() {
            if !pos(gr.radius) {
                return bad(
                    &format!("grains.list[{k}].radius"),
                    format!("must be > 0 m, got {}", gr.radius),
                );
            }
            if gr
                .position
                .iter()
                .chain(&gr.velocity)
                .chain(&gr.omega)
                .any(|x| !x.is_finite())
            {
                return bad(
                    &format!("grains.list[{k}]"),
                    "position, velocity and omega must be finite".into(),
                );
            }
        }
        if let Some(w) = &self.walls {
            if w.kind == WallKind::Rough && (d.periodic[2] || !d.periodic[0] || !d.periodic[1]) {
                return bad("walls.kind", "rough plates need x and y periodic and z bounded (domain.periodic = [true, true, false])".into());
            }
            if w.kind == WallKind::Flat && d.periodic.iter().all(|&p| p) {
                return bad(
                    "walls",
                    "a fully periodic box has no place for walls; remove [walls]".into(),
                );
            }
            if !(w.spacing > 0.2 && w.spacing <= 1.0) {
                return bad(
                    "walls.spacing",
                    format!(
                        "must lie in (0.2, 1] of the small diameter so no grain passes, got {}",
                        w.spacing
                    ),
                );
            }
        }
        if let Some(s) = &self.shear {
            if self.walls.as_ref().map(|w| w.kind) != Some(WallKind::Rough) {
                return bad(
                    "shear",
                    "plane shear needs rough walls ([walls] kind = \"rough\")".into(),
                );
            }
            for (key, v) in [
                ("shear.pressure", s.pressure),
                ("shear.servo_gain", s.servo_gain),
                ("shear.servo_max_speed", s.servo_max_speed),
                ("shear.compaction_max_speed", s.compaction_max_speed),
                ("shear.compaction_tolerance", s.compaction_tolerance),
                ("shear.compaction_window", s.compaction_window),
                ("shear.compaction_max_time", s.compaction_max_time),
            ] {
                if !pos(v) {
                    return bad(key, format!("must be > 0, got {v}"));
                }
            }
            if !(s.velocity >= 0.0 && s.velocity.is_finite()) {
                return bad(
                    "shear.velocity",
                    format!("must be ≥ 0 m/s, got {}", s.velocity),
                );
            }
            if !(s.strain >= 0.0 && s.strain.is_finite()) {
                return bad("shear.strain", format!("must be ≥ 0, got {}", s.strain));
            }
        } else if self.time.duration.is_none() {
            return bad(
                "time.duration",
                "a scene without [shear] must say how long to run".into(),
            );
        }
        if let Some(t) = self.time.duration
            && !(t >= 0.0 && t.is_finite())
        {
            return bad("time.duration", format!("must be ≥ 0 s, got {t}"));
        }
        if let Some(f) = self.time.rayleigh_fraction
            && !(f > 0.0 && f <= 1.0)
        {
            return bad(
                "time.rayleigh_fraction",
                format!("must lie in (0, 1], got {f}"),
            );
        }
        if let Some(v) = self.time.expected_speed
            && !pos(v)
        {
            return bad("time.expected_speed", format!("must be > 0 m/s, got {v}"));
        }
        let c = &self.checks;
        if !(c.max_overlap_ratio > 0.0 && c.max_overlap_ratio <= 1.0) {
            return bad(
                "checks.max_overlap_ratio",
                format!("must lie in (0, 1], got {}", c.max_overlap_ratio),
            );
        }
        if !pos(c.max_energy_factor) {
            return bad(
                "checks.max_energy_factor",
                format!("must be > 0, got {}", c.max_energy_factor),
            );
        }
        Ok(())
    }

    /// Builds the world: grains, walls, time step, stages.
    // `!(a > b)` on purpose: it also refuses NaN.
    #[allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]
    pub fn build(&self, file: &str) -> Result<Built, SceneError> {
        let invalid = |key: &str, reason: String| SceneError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            reason,
        };
        let material = self.material();
        let origin = DVec3::from_array(self.domain.origin);
        let domain = Domain {
            lo: origin,
            hi: origin + DVec3::from_array(self.domain.size),
            periodic: self.domain.periodic,
        };
        // Radii first: they size the walls, the skin and the time step.
        let (gen_radii, r_small) = match &self.grains.generate {
            Some(g) => {
                let rs = match g.diameter_is {
                    DiameterIs::Small => 0.5 * g.diameter,
                    DiameterIs::Mean => {
                        small_radius_from_mean_diameter(g.diameter, g.size_ratio, g.small_fraction)
                    }
                };
                (
                    bidisperse_radii(g.count, rs, g.size_ratio, g.small_fraction, g.seed),
                    rs,
                )
            }
            None => (vec![], f64::INFINITY),
        };
        let list_r_min = self
            .grains
            .list
            .iter()
            .map(|g| g.radius)
            .fold(f64::INFINITY, f64::min);
        let r_min = r_small.min(list_r_min);
        let r_max = gen_radii
            .iter()
            .chain(self.grains.list.iter().map(|g| &g.radius))
            .cloned()
            .fold(0.0, f64::max);
        let skin = self.domain.skin * 2.0 * r_min;
        let cutoff = 2.0 * r_max + skin;
        for k in 0..3 {
            if domain.periodic[k] && domain.length()[k] < 2.0 * cutoff {
                return Err(invalid(
                    "domain.size",
                    format!(
                        "periodic edge {} = {} m is shorter than twice the interaction range {cutoff:.3e} m; enlarge the box",
                        ["x", "y", "z"][k],
                        domain.length()[k]
                    ),
                ));
            }
        }

        // Wall geometry (rough plates): centres of the glued spheres at the bottom and top of z.
        let wall_pool: Vec<f64> = if gen_radii.is_empty() {
            vec![r_min]
        } else {
            let mut u = gen_radii.clone();
            u.sort_by(f64::total_cmp);
            u.dedup();
            u
        };
        let wall_r_max = wall_pool.iter().cloned().fold(0.0, f64::max);
        let rough = self
            .walls
            .as_ref()
            .is_some_and(|w| w.kind == WallKind::Rough);
        let (z_bottom, z_top) = (domain.lo.z + wall_r_max, domain.hi.z - wall_r_max);
        if rough && z_top - z_bottom < 4.0 * wall_r_max {
            return Err(invalid(
                "domain.size",
                "the gap between the rough plates is smaller than two grain diameters".into(),
            ));
        }

        let mut world = World::new(domain, material, 1.0, skin);
        world.gravity = DVec3::from_array(self.domain.gravity);
        for g in &self.grains.list {
            world.add_grain(
                DVec3::from_array(g.position),
                DVec3::from_array(g.velocity),
                DVec3::from_array(g.omega),
                g.radius,
            );
        }
        if let Some(g) = &self.grains.generate {
            let (mut lo, mut hi) = (domain.lo, domain.hi);
            if rough {
                lo.z = z_bottom + wall_r_max;
                hi.z = z_top - wall_r_max;
            }
            if let Some(l) = g.region_lo {
                lo = DVec3::from_array(l);
            }
            if let Some(h) = g.region_hi {
                hi = DVec3::from_array(h);
            }
            if (0..3).any(|k| !(hi[k] > lo[k])) {
                return Err(invalid(
                    "grains.generate.region_lo",
                    format!("insertion region is empty: lo {lo} hi {hi}"),
                ));
            }
            let positions = random_sequential(&domain, lo, hi, &gen_radii, g.seed, g.attempts)
                .map_err(|err| SceneError::Packing {
                    file: file.to_string(),
                    err,
                })?;
            use rand::SeedableRng;
            use rand_distr_normal::sample_normal;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(g.seed ^ 0x7e10c17);
            for (p, &r) in positions.iter().zip(&gen_radii) {
                let v = if g.speed > 0.0 {
                    DVec3::new(
                        sample_normal(&mut rng),
                        sample_normal(&mut rng),
                        sample_normal(&mut rng),
                    ) * g.speed
                } else {
                    DVec3::ZERO
                };
                world.add_grain(*p, v, DVec3::ZERO, r);
            }
        }
        if world.n_free == 0 {
            return Err(invalid("grains", "no grains".into()));
        }
        // Check explicit grains against each other (generated ones are overlap-free by construction).
        for k in 0..self.grains.list.len() {
            for l in k + 1..self.grains.list.len() {
                let (a, b) = (&self.grains.list[k], &self.grains.list[l]);
                let dist = domain
                    .delta(DVec3::from_array(a.position), DVec3::from_array(b.position))
                    .length();
                if dist < 0.5 * (a.radius + b.radius) {
                    return Err(invalid(
                        &format!("grains.list[{l}]"),
                        format!(
                            "overlaps grains.list[{k}] by more than half the radii sum (centre distance {dist:e} m)"
                        ),
                    ));
                }
            }
        }

        let mut servo_plate = None;
        let area = domain.area_normal_to(2);
        if let Some(w) = &self.walls {
            match w.kind {
                WallKind::Rough => {
                    let spacing = w.spacing * 2.0 * r_min;
                    let seed = self.grains.generate.as_ref().map_or(0, |g| g.seed);
                    for (name, z, facing, s) in [
                        ("bottom", z_bottom, 1.0, seed),
                        ("top", z_top, -1.0, seed + 1),
                    ] {
                        let (centres, radii) =
                            triangular_monolayer(&domain, z, spacing, &wall_pool, s);
                        let origin = DVec3::new(domain.lo.x, domain.lo.y, z);
                        let plate = Plate {
                            name: name.into(),
                            first: 0,
                            count: 0,
                            origin,
                            velocity: DVec3::ZERO,
                            offsets: centres.iter().map(|c| *c - origin).collect(),
                            force: DVec3::ZERO,
                            facing,
                            servo: None,
                        };
                        world.add_plate(plate, &radii);
                    }
                    if let Some(s) = &self.shear {
                        world.plates[1].servo = Some(Servo {
                            pressure: s.pressure,
                            gain: s.servo_gain,
                            max_speed: s.compaction_max_speed,
                            form: s.servo_form,
                            area,
                            approach: true,
                            floor_speed: 0.2 * s.compaction_max_speed,
                        });
                        servo_plate = Some(1);
                    }
                }
                WallKind::Flat => {
                    for k in 0..3 {
                        if !domain.periodic[k] {
                            world.planes.push(PlaneWall {
                                axis: k,
                                position: domain.lo[k],
                                facing: 1.0,
                                rigid: false,
                            });
                            world.planes.push(PlaneWall {
                                axis: k,
                                position: domain.hi[k],
                                facing: -1.0,
                                rigid: false,
                            });
                        }
                    }
                }
            }
        }
        // Grains must lie inside bounded axes (between the plates for rough walls).
        for i in 0..world.n_free {
            for k in 0..3 {
                let (lo, hi) = if rough && k == 2 {
                    (z_bottom, z_top)
                } else {
                    (domain.lo[k], domain.hi[k])
                };
                if !domain.periodic[k] && !(world.pos[i][k] > lo && world.pos[i][k] < hi) {
                    return Err(invalid(
                        "grains",
                        format!(
                            "grain {i} at {} lies outside the box (or beyond a wall) along {}",
                            world.pos[i],
                            ["x", "y", "z"][k]
                        ),
                    ));
                }
            }
        }

        // Time step from the smallest grain and the fastest expected impact.
        let max_init_speed = world.vel.iter().map(|v| v.length()).fold(0.0, f64::max);
        let drive = self.shear.as_ref().map_or(0.0, |s| {
            s.velocity
                .max(s.compaction_max_speed)
                .max(s.servo_max_speed)
        });
        let expected = self
            .time
            .expected_speed
            .unwrap_or((2.0 * max_init_speed).max(drive).max(0.1));
        let fraction = self
            .time
            .rayleigh_fraction
            .unwrap_or(crate::dem::stability::DEFAULT_RAYLEIGH_FRACTION);
        let time_step = choose_time_step(self.time.dt, fraction, r_min, r_max, &material, expected)
            .map_err(|err| SceneError::TimeStep {
                file: file.to_string(),
                err,
            })?;
        world.dt = time_step.dt;
        world.rayleigh_time = time_step.rayleigh_time;
        let total_mass: f64 = world.mass[..world.n_free].iter().sum();
        world.limits = Limits {
            max_overlap_ratio: self.checks.max_overlap_ratio,
            max_energy_factor: self.checks.max_energy_factor,
            reference_energy: 0.5 * total_mass * expected * expected,
            check_interval: self.checks.every.max(1),
        };
        world.prepare();

        let dt = time_step.dt;
        let stages = match &self.shear {
            Some(s) if s.start == ShearStart::WithCompaction => vec![Stage::ShearCompaction {
                tolerance: s.compaction_tolerance,
                window_steps: ((s.compaction_window / dt).ceil() as u64).max(1),
                max_steps: (s.compaction_max_time / dt).ceil() as u64,
                compaction_max_speed: s.compaction_max_speed,
                strain: s.strain,
                velocity: s.velocity,
                max_speed: s.servo_max_speed,
                strain_so_far: 0.0,
                compacted: false,
            }],
            Some(s) => vec![
                Stage::Compaction {
                    tolerance: s.compaction_tolerance,
                    window_steps: ((s.compaction_window / dt).ceil() as u64).max(1),
                    max_steps: (s.compaction_max_time / dt).ceil() as u64,
                    max_speed: s.compaction_max_speed,
                },
                Stage::Shear {
                    strain: s.strain,
                    velocity: s.velocity,
                    max_speed: s.servo_max_speed,
                },
            ],
            None => vec![Stage::Free {
                steps: (self.time.duration.unwrap_or(0.0) / dt).round() as u64,
            }],
        };
        let out_dir = self
            .output
            .dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join(&self.name));
        Ok(Built {
            world,
            stages,
            time_step,
            out_dir,
            servo_plate,
        })
    }
}

/// Standard normal samples by Box–Muller (keeps the dependency list short).
mod rand_distr_normal {
    use rand::Rng;
    pub fn sample_normal(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.gen_range(f64::EPSILON..1.0);
        let u2: f64 = rng.r#gen();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_scene_parses_and_builds() {
        let s = Scene::parse(DEFAULT_SCENE, "default.toml").unwrap();
        let b = s.build("default.toml").unwrap();
        assert!(b.world.n_free >= 2000 && b.world.n_free <= 4000);
        assert_eq!(b.world.plates.len(), 2);
        assert!(b.world.tangential && b.world.rotation);
    }

    #[test]
    fn unknown_key_is_rejected_with_its_name() {
        let text = DEFAULT_SCENE.replace("[material]", "[material]\nyoungs_modulos = 3.0");
        let err = Scene::parse(&text, "x.toml").unwrap_err().to_string();
        assert!(
            err.starts_with("x.toml:") && err.contains("youngs_modulos"),
            "{err}"
        );
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        for (from, to, key) in [
            (
                "poisson_ratio = 0.15",
                "poisson_ratio = 0.7",
                "material.poisson_ratio",
            ),
            ("friction = 0.5", "friction = -0.1", "material.friction"),
            (
                "restitution = 0.9",
                "restitution = 1.5",
                "material.restitution",
            ),
        ] {
            let text = DEFAULT_SCENE.replacen(from, to, 1);
            assert_ne!(text, DEFAULT_SCENE, "{from}");
            let err = Scene::parse(&text, "x.toml").unwrap_err().to_string();
            assert!(err.contains(key), "{err}");
        }
    }
}
