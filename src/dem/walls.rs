//! Walls: rigid plates made of glued spheres (the seed's rough walls), flat planes, and the servo
//! that holds a plate at constant normal stress.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// How the servo turns a pressure error into a wall speed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ServoForm {
    /// v = clamp((P − P_w) η, −v_max, v_max): bounded both ways.
    #[default]
    Clamped,
    /// The seed's literal v = min(v_max, (P − P_w) η): unbounded when the wall backs off.
    Seed,
}

/// Constant-pressure control of a plate along z (SPEC §1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Servo {
    /// Target normal stress P, Pa.
    pub pressure: f64,
    /// η, m/(s·Pa).
    pub gain: f64,
    /// v_max, m/s.
    pub max_speed: f64,
    pub form: ServoForm,
    /// Area over which the plate force is spread (the periodic cross-section), m².
    pub area: f64,
    /// Approach phase: close at `max_speed` until the grains push back with half of P, then
    /// servo. Saves crawling through a loose packing at the small speed η·P.
    pub approach: bool,
    /// While compacting: if the grains lose touch with the plate (P_w < 5 % of P, e.g. after a
    /// rebound), close at least this fast instead of the slow η·P (m/s; 0 = off).
    #[serde(default)]
    pub floor_speed: f64,
}

impl Servo {
    /// Speed at which the plate closes the gap (positive = towards the grains) for the normal
    /// stress `p_wall` the grains exert on it.
    pub fn closing_speed(&self, p_wall: f64) -> f64 {
        if self.approach && p_wall < 0.5 * self.pressure {
            return self.max_speed;
        }
        let mut v = (self.pressure - p_wall) * self.gain;
        if p_wall < 0.05 * self.pressure {
            v = v.max(self.floor_speed);
        }
        match self.form {
            ServoForm::Clamped => v.clamp(-self.max_speed, self.max_speed),
            ServoForm::Seed => v.min(self.max_speed),
        }
    }
}

/// A rigid plate of glued spheres; its spheres are the world's spheres `first..first+count`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plate {
    pub name: String,
    pub first: usize,
    pub count: usize,
    /// Reference point; sphere k sits at `origin + offsets[k]` (wrapped on periodic axes).
    pub origin: DVec3,
    pub velocity: DVec3,
    pub offsets: Vec<DVec3>,
    /// Total force the grains exert on the plate's spheres at the last force evaluation.
    pub force: DVec3,
    /// +1 when the grains lie above the plate (bottom plate), −1 below (top plate).
    pub facing: f64,
    pub servo: Option<Servo>,
}

impl Plate {
    /// Normal stress the grains exert on the plate, positive in compression.
    pub fn normal_stress(&self, area: f64) -> f64 {
        // Grains push the top plate up (+z force), the bottom plate down.
        -self.facing * self.force.z / area
    }

    /// Applies the servo (if any) to the plate's z velocity.
    pub fn apply_servo(&mut self) {
        if let Some(servo) = self.servo {
            let p = self.normal_stress(servo.area);
            if p >= 0.5 * servo.pressure
                && let Some(s) = self.servo.as_mut()
            {
                s.approach = false;
            }
            // Closing means moving towards the grains: +z for the bottom plate, −z for the top.
            self.velocity.z = self.facing * servo.closing_speed(p);
        }
    }
}

/// A flat frictional wall perpendicular to an axis, infinitely heavy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlaneWall {
    pub axis: usize,
    pub position: f64,
    /// +1 when grains lie on the high side of the plane, −1 on the low side.
    pub facing: f64,
    /// A rigid plane does not deform (E → ∞): only the grain's compliance counts.
    pub rigid: bool,
}

impl PlaneWall {
    /// The wall's material for a grain of material `grain`: the same one, or for a rigid plane
    /// the same with E → ∞ (only the grain's compliance then counts).
    pub fn material(&self, grain: &super::material::Material) -> super::material::Material {
        if self.rigid {
            super::material::Material {
                youngs_modulus: f64::INFINITY,
                ..*grain
            }
        } else {
            *grain
        }
    }

    /// Overlap of a sphere with the plane and the unit normal from the sphere towards the plane.
    #[inline]
    pub fn overlap(&self, center: DVec3, radius: f64) -> (f64, DVec3) {
        let gap = (center[self.axis] - self.position) * self.facing;
        let mut n = DVec3::ZERO;
        n[self.axis] = -self.facing;
        (radius - gap, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn servo(form: ServoForm) -> Servo {
        Servo {
            pressure: 1e4,
            gain: 1e-6,
            max_speed: 0.1,
            form,
            area: 0.04,
            approach: false,
            floor_speed: 0.0,
        }
    }

    #[test]
    fn servo_closes_under_low_pressure_and_backs_off_under_high() {
        let s = servo(ServoForm::Clamped);
        assert!((s.closing_speed(0.0) - 0.01).abs() < 1e-15);
        assert!((s.closing_speed(2e4) + 0.01).abs() < 1e-15);
        assert_eq!(s.closing_speed(1e4), 0.0);
        // Clamp both ways.
        assert_eq!(s.closing_speed(-1e9), 0.1);
        assert_eq!(s.closing_speed(1e9), -0.1);
        // The seed's form clamps only the closing side.
        assert_eq!(
            servo(ServoForm::Seed).closing_speed(1e9),
            (1e4 - 1e9) * 1e-6
        );
    }

    #[test]
    fn approach_runs_at_full_speed_until_contact() {
        let mut s = servo(ServoForm::Clamped);
        s.approach = true;
        assert_eq!(s.closing_speed(0.0), 0.1);
        assert!((s.closing_speed(6e3) - 4e-3).abs() < 1e-12);
    }

    #[test]
    fn top_plate_moves_down_when_pressure_is_low() {
        let mut p = Plate {
            name: "top".into(),
            first: 0,
            count: 0,
            origin: DVec3::ZERO,
            velocity: DVec3::ZERO,
            offsets: vec![],
            force: DVec3::new(0.0, 0.0, 100.0), // 2.5 kPa on 0.04 m²
            facing: -1.0,
            servo: Some(servo(ServoForm::Clamped)),
        };
        assert!((p.normal_stress(0.04) - 2500.0).abs() < 1e-9);
        p.apply_servo();
        assert!(p.velocity.z < 0.0);
    }

    #[test]
    fn plane_overlap_and_normal() {
        let w = PlaneWall {
            axis: 2,
            position: 0.0,
            facing: 1.0,
            rigid: false,
        };
        let (d, n) = w.overlap(DVec3::new(0.0, 0.0, 0.009), 0.01);
        assert!((d - 0.001).abs() < 1e-15);
        assert_eq!(n, DVec3::new(0.0, 0.0, -1.0));
    }
}
