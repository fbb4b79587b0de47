use glam::{Mat4, Vec3};

/// Orbit camera around `target`, z up.
///
/// The eye sits at `target + distance * (cos(pitch) cos(yaw), cos(pitch) sin(yaw), sin(pitch))`,
/// so `yaw = 0` looks along −x with +y running left → right on screen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub target: [f32; 3],
    pub distance: f32,
    /// Radians, around +z.
    pub yaw: f32,
    /// Radians, elevation above the x–y plane (clamped to ±89°).
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

const MAX_PITCH: f32 = 1.553; // ~89°

impl Default for Camera {
    fn default() -> Self {
        Self::default_for_box([0.0; 3], [1.0; 3])
    }
}

impl Camera {
    /// A view of the whole cell that shows the shear gradient: looking roughly along −x,
    /// slightly from above, z up on screen and y (the shear direction) left → right.
    pub fn default_for_box(lo: [f32; 3], hi: [f32; 3]) -> Self {
        let lo = Vec3::from(lo);
        let hi = Vec3::from(hi);
        let center = 0.5 * (lo + hi);
        let ext = (hi - lo).abs();
        let fov_y = 30f32.to_radians();
        let half_tan = (0.5 * fov_y).tan();
        let mut cam = Camera {
            target: center.to_array(),
            distance: 1.0,
            yaw: 0.0,
            pitch: 12f32.to_radians(),
            fov_y,
        };
        // Start from the distance that fits the y–z face and back off until all eight corners
        // are inside the central part of a 16:9 view (the right side is left for the colour bar).
        let mut distance = 0.5 * ext.z.max(ext.y / 1.5) / half_tan + 0.5 * ext.x;
        if !(distance.is_finite() && distance > 0.0) {
            return Camera {
                distance: 1.0,
                ..cam
            };
        }
        for _ in 0..100 {
            cam.distance = distance;
            let vp = cam.view_proj(16.0 / 9.0);
            let fits = (0..8).all(|i| {
                let p = Vec3::new(
                    if i & 1 != 0 { hi.x } else { lo.x },
                    if i & 2 != 0 { hi.y } else { lo.y },
                    if i & 4 != 0 { hi.z } else { lo.z },
                );
                let q = vp.project_point3(p);
                q.x.abs() < 0.7 && q.y.abs() < 0.9 && q.z > 0.0 && q.z < 1.0
            });
            if fits {
                break;
            }
            distance *= 1.03;
        }
        cam
    }
    /// Unit vector from target to eye.
    pub fn back(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(cp * cy, cp * sy, sp)
    }

    pub fn eye(&self) -> Vec3 {
        Vec3::from(self.target) + self.distance * self.back()
    }

    /// (right, up, forward) unit vectors of the view.
    pub fn basis(&self) -> (Vec3, Vec3, Vec3) {
        let fwd = -self.back();
        let right = fwd.cross(Vec3::Z).try_normalize().unwrap_or(Vec3::Y);
        let up = right.cross(fwd);
        (right, up, fwd)
    }

    /// Rotate about the target.
    pub fn orbit(&mut self, dyaw: f32, dpitch: f32) {
        self.yaw = (self.yaw + dyaw).rem_euclid(std::f32::consts::TAU);
        self.pitch = (self.pitch + dpitch).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Move the target in the view plane; `dx`, `dy` in units of the distance (screen right / up).
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let (right, up, _) = self.basis();
        let t = Vec3::from(self.target) + (right * dx + up * dy) * self.distance;
        self.target = t.to_array();
    }

    /// Multiply the distance by `factor` (> 1 moves away).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(1e-6, 1e9);
        }
    }

    pub fn view(&self) -> Mat4 {
        let (_, up, _) = self.basis();
        Mat4::look_at_rh(self.eye(), Vec3::from(self.target), up)
    }

    /// Near and far clip distances.
    pub fn clip_planes(&self) -> (f32, f32) {
        (self.distance * 0.01, self.distance * 50.0)
    }

    /// Right-handed perspective with wgpu's 0..1 depth.
    pub fn projection(&self, aspect: f32) -> Mat4 {
        let (near, far) = self.clip_planes();
        Mat4::perspective_rh(self.fov_y, aspect.max(1e-6), near, far)
    }

    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        self.projection(aspect) * self.view()
    }
}
