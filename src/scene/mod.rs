//! Scene files: the TOML schema (`schema`), its validation (`validate`, table-driven: key, range,
//! unit) and the world it builds (`build`).
//!
//! A scene names what exists; what it does not name is not computed (no tangential history when
//! μ = 0, no rotation when nothing can torque, no wall code in a fully periodic box).

mod build;
mod schema;
mod validate;

pub use schema::*;

use crate::dem::packing::PackingError;
use crate::dem::stability::TimeStep;
use crate::dem::{Material, World};
use crate::observe::StageKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The scene that `fivefold` runs when given no file.
pub const DEFAULT_SCENE: &str = include_str!("../../configs/default.toml");
/// The name errors and checkpoints give the embedded default scene.
pub const DEFAULT_SCENE_FILE: &str = "default.toml (embedded)";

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

    /// `text` with keys replaced (dotted paths such as `material.friction`), for variants of a
    /// scene made by a command; the result is parsed and validated like any scene file.
    pub fn with_keys(
        text: &str,
        file: &str,
        keys: &[(&str, toml::Value)],
    ) -> Result<(Scene, String), SceneError> {
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| SceneError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        })?;
        for (key, value) in keys {
            let invalid = |reason: &str| SceneError::Invalid {
                file: file.to_string(),
                key: key.to_string(),
                reason: reason.to_string(),
            };
            let mut parts = key.split('.').peekable();
            let mut table = &mut doc;
            while let Some(part) = parts.next() {
                if parts.peek().is_none() {
                    table.insert(part.to_string(), value.clone());
                } else {
                    table = table
                        .entry(part.to_string())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                        .as_table_mut()
                        .ok_or_else(|| invalid("is not a table in the scene"))?;
                }
            }
        }
        let text = toml::to_string(&doc).map_err(|e| SceneError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        Ok((Scene::parse(&text, file)?, text))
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
}

#[cfg(test)]
mod tests;
