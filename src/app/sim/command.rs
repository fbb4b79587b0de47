//! What the window can ask of the simulation: the scene parameters it can change
//! ([`Param`]) and the commands ([`SimCommand`]).

use crate::scene::Scene;
use std::path::PathBuf;

/// A scene parameter the window can change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Param {
    /// Confining pressure P, Pa (applies at once to the servo).
    Pressure,
    /// Shear speed v_y0 of the top plate, m/s (applies at once during shear).
    ShearVelocity,
    /// Friction μ (contact parameters are set up at build: needs a reset).
    Friction,
    /// Restitution ε (needs a reset).
    Restitution,
    /// Young's modulus E, Pa (needs a reset).
    YoungsModulus,
    /// Time step as a share of the Rayleigh time (needs a reset).
    DtShare,
}

impl Param {
    pub const ALL: [Param; 6] = [
        Param::Pressure,
        Param::ShearVelocity,
        Param::Friction,
        Param::Restitution,
        Param::YoungsModulus,
        Param::DtShare,
    ];

    pub fn label(&self) -> &'static str {
        match self {
            Param::Pressure => "P (Pa)",
            Param::ShearVelocity => "v_y0 (m/s)",
            Param::Friction => "μ",
            Param::Restitution => "ε",
            Param::YoungsModulus => "E (Pa)",
            Param::DtShare => "dt / T_R",
        }
    }

    /// Whether a change only takes effect after a reset.
    pub fn needs_reset(&self) -> bool {
        !matches!(self, Param::Pressure | Param::ShearVelocity)
    }

    pub fn get(&self, scene: &Scene) -> f64 {
        match self {
            Param::Pressure => scene.shear.as_ref().map_or(0.0, |s| s.pressure),
            Param::ShearVelocity => scene.shear.as_ref().map_or(0.0, |s| s.velocity),
            Param::Friction => scene.material.friction,
            Param::Restitution => scene.material.restitution,
            Param::YoungsModulus => scene.material.youngs_modulus,
            Param::DtShare => scene.time.rayleigh_fraction.unwrap_or(0.1),
        }
    }

    pub(super) fn set(&self, scene: &mut Scene, v: f64) {
        match self {
            Param::Pressure => {
                if let Some(s) = scene.shear.as_mut() {
                    s.pressure = v
                }
            }
            Param::ShearVelocity => {
                if let Some(s) = scene.shear.as_mut() {
                    s.velocity = v
                }
            }
            Param::Friction => scene.material.friction = v,
            Param::Restitution => scene.material.restitution = v,
            Param::YoungsModulus => scene.material.youngs_modulus = v,
            Param::DtShare => {
                scene.time.dt = None;
                scene.time.rayleigh_fraction = Some(v);
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum SimCommand {
    Run,
    Pause,
    /// One step (pauses first).
    Step,
    /// Steps between published snapshots while running.
    StepsPerFrame(u32),
    /// Back to where the window started: its saved state (then live parameter changes are
    /// applied to it again), or the scene's loose start (with the parameter changes made so
    /// far).
    Reset,
    /// Rebuild the current scene from its loose start (compaction first).
    ResetLoose,
    /// Load a scene file and rebuild.
    Load(PathBuf),
    SetParam(Param, f64),
    /// Steps between tessellations for the mean-LFFS series (0: none).
    TessEvery(u64),
    /// Runs `steps` steps (fewer if the scene ends first: a `RunFor` stops at the strain
    /// target, as a headless run does), then pauses and publishes how long
    /// they took under `id` (the window benchmark's passes).
    RunFor {
        steps: u64,
        id: u32,
    },
    /// Fault injection: the next step panics inside the simulation (the window must show it
    /// and stay alive; used by the tests).
    InjectPanic,
    Quit,
}
