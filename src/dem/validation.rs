//! Analytic impact benchmarks (Chung & Ooi 2011, Hertz theory) and the accuracy–cost table.

use super::material::{
    effective_youngs, harmonic, hertz_max_force, hertz_max_overlap, rayleigh_time, sphere_mass,
};
use super::walls::PlaneWall;
use super::{Domain, Material, World};
use glam::DVec3;
use std::time::Instant;

/// A binary impact: two equal spheres head-on, or one sphere on a rigid plane.
#[derive(Clone, Copy, Debug)]
pub struct Impact {
    pub radius: f64,
    pub material: Material,
    /// Normal approach speed (relative), m/s.
    pub speed: f64,
    /// Tangential speed of the sphere (plane) or opposite tangential surface speed (pair), m/s.
    pub tangential: f64,
    /// Initial spin about the axis that makes the contact point slide (rad/s).
    pub spin: f64,
    pub on_plane: bool,
    /// Step as a share of the Rayleigh time.
    pub rayleigh_fraction: f64,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct ImpactResult {
    pub max_overlap: f64,
    pub max_force: f64,
    pub contact_time: f64,
    /// Normal restitution −v_n'/v_n.
    pub restitution: f64,
    /// Tangential velocity of (the first) sphere after the impact, m/s.
    pub tangential_after: f64,
    /// Its spin after the impact, rad/s.
    pub spin_after: f64,
    pub steps: u64,
    pub wall_seconds: f64,
    /// Largest total energy seen relative to the initial energy (1 for an elastic impact).
    pub max_energy_ratio: f64,
    /// Kinetic + elastic energy before the impact less after it, J.
    pub energy_lost: f64,
    /// What the energy ledger measured as dissipated over the impact, less the stiffening of
    /// the tangential springs (their energy source without work), J: equal to `energy_lost`
    /// when the ledger closes.
    pub dissipated: f64,
}

impl Impact {
    pub fn m_eff(&self) -> f64 {
        let m = sphere_mass(self.radius, &self.material);
        if self.on_plane { m } else { harmonic(m, m) }
    }
    pub fn r_eff(&self) -> f64 {
        if self.on_plane {
            self.radius
        } else {
            0.5 * self.radius
        }
    }
    pub fn e_eff(&self) -> f64 {
        if self.on_plane {
            let rigid = Material {
                youngs_modulus: f64::INFINITY,
                ..self.material
            };
            effective_youngs(&self.material, &rigid)
        } else {
            effective_youngs(&self.material, &self.material)
        }
    }
    /// Hertz theory: (δ_max, F_max, t_c).
    pub fn theory(&self) -> (f64, f64, f64) {
        let (m, r, e, v) = (self.m_eff(), self.r_eff(), self.e_eff(), self.speed);
        let d = hertz_max_overlap(m, r, e, v);
        (d, hertz_max_force(m, r, e, v), 2.9432 * d / v)
    }
    pub fn dt(&self) -> f64 {
        self.rayleigh_fraction * rayleigh_time(self.radius, &self.material)
    }

    /// Runs the impact to separation and measures it.
    pub fn run(&self) -> ImpactResult {
        let r = self.radius;
        let dt = self.dt();
        let size = 40.0 * r;
        let domain = Domain {
            lo: DVec3::splat(-size),
            hi: DVec3::splat(size),
            periodic: [false; 3],
        };
        let mut w = World::new(domain, self.material, dt, 0.1 * r);
        // Start a couple of steps before touching.
        let gap = 2.0 * self.speed * dt;
        if self.on_plane {
            w.add_grain(
                DVec3::new(0.0, 0.0, r + gap),
                DVec3::new(self.tangential, 0.0, -self.speed),
                DVec3::new(0.0, self.spin, 0.0),
                r,
            );
            w.planes.push(PlaneWall {
                axis: 2,
                position: 0.0,
                facing: 1.0,
                rigid: true,
            });
        } else {
            let half = 0.5 * self.speed;
            let t = 0.5 * self.tangential;
            // Same spin vector on both: their surfaces slide past each other at the contact.
            let spin = DVec3::new(0.0, 0.0, self.spin);
            w.add_grain(
                DVec3::new(-r - 0.5 * gap, 0.0, 0.0),
                DVec3::new(half, t, 0.0),
                spin,
                r,
            );
            w.add_grain(
                DVec3::new(r + 0.5 * gap, 0.0, 0.0),
                DVec3::new(-half, -t, 0.0),
                spin,
                r,
            );
        }
        w.limits.max_overlap_ratio = 1.0;
        w.prepare();
        w.start_energy_ledger();
        let energy = |w: &World| -> f64 { w.kinetic_energy() + contact_energy(w) };
        let e0 = energy(&w);
        let overlap = |w: &World| -> f64 {
            if self.on_plane {
                r - w.pos[0].z
            } else {
                2.0 * r - (w.pos[1] - w.pos[0]).length()
            }
        };
        let normal_velocity = |w: &World| -> f64 {
            if self.on_plane {
                -w.vel[0].z
            } else {
                w.vel[0].x - w.vel[1].x
            }
        };
        let v0 = normal_velocity(&w);
        let mut res = ImpactResult {
            max_energy_ratio: 1.0,
            ..Default::default()
        };
        let (mut t_start, mut t_end) = (None, None);
        let mut prev = overlap(&w);
        let t0 = Instant::now();
        let limit = (100.0 * self.theory().2 / dt) as u64 + 100;
        while w.step < limit {
            w.step().expect("impact benchmark blew up");
            let d = overlap(&w);
            res.max_overlap = res.max_overlap.max(d);
            res.max_force = res.max_force.max(w.force[0].length().max(if self.on_plane {
                0.0
            } else {
                w.force[1].length()
            }));
            if e0 > 0.0 {
                res.max_energy_ratio = res.max_energy_ratio.max(energy(&w) / e0);
            }
            // Contact start and end by linear interpolation of the overlap's zero crossing.
            if prev <= 0.0 && d > 0.0 && t_start.is_none() {
                t_start = Some(w.time - dt * d / (d - prev));
            }
            if prev > 0.0 && d <= 0.0 && t_start.is_some() {
                t_end = Some(w.time - dt * d / (d - prev));
                // A few more steps so the force (zero now) settles the half kick.
                w.step().expect("impact benchmark blew up");
                break;
            }
            prev = d;
        }
        res.wall_seconds = t0.elapsed().as_secs_f64();
        res.steps = w.step;
        res.energy_lost = e0 - energy(&w);
        res.dissipated = w
            .energy_ledger()
            .map_or(f64::NAN, |l| l.dissipation() - l.stiffening);
        res.contact_time = match (t_start, t_end) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        res.restitution = -normal_velocity(&w) / v0;
        if self.on_plane {
            res.tangential_after = w.vel[0].x;
            res.spin_after = w.omega[0].y;
        } else {
            res.tangential_after = w.vel[0].y;
            res.spin_after = w.omega[0].z;
        }
        res
    }
}

/// Elastic energy stored in the current contacts (through the one contact law).
pub fn contact_energy(w: &World) -> f64 {
    use super::contact::{normal_elastic_energy, pair_params, tangential_elastic_energy};
    let mut e = 0.0;
    for (k, p) in w.nlist.pairs.iter().enumerate() {
        let (i, j) = (p.i as usize, p.j as usize);
        let d = w.radius[i] + w.radius[j] - w.domain.delta(w.pos[i], w.pos[j]).length();
        if d > 0.0 {
            let pp = &w.params_of(k);
            e += normal_elastic_energy(pp, d)
                + w.springs
                    .get(k)
                    .map_or(0.0, |s| tangential_elastic_energy(pp, d, *s));
        }
    }
    for (g, plane) in w.planes.iter().enumerate() {
        for i in 0..w.n_free {
            let (d, _) = plane.overlap(w.pos[i], w.radius[i]);
            if d > 0.0 {
                let mat = plane.material(&w.material);
                let pp = pair_params(
                    w.radius[i],
                    f64::INFINITY,
                    w.mass[i],
                    f64::INFINITY,
                    &w.material,
                    &mat,
                );
                let s = w
                    .plane_springs
                    .get(i * w.planes.len() + g)
                    .copied()
                    .unwrap_or(DVec3::ZERO);
                e += normal_elastic_energy(&pp, d) + tangential_elastic_energy(&pp, d, s);
            }
        }
    }
    e
}

/// Chung & Ooi test 1: two glass spheres, R = 10 mm, ±10 m/s (20 m/s approach).
pub fn test1(rayleigh_fraction: f64) -> Impact {
    Impact {
        radius: 0.01,
        material: Material {
            density: 2800.0,
            youngs_modulus: 4.8e10,
            poisson_ratio: 0.2,
            restitution: 1.0,
            tangential_restitution: 1.0,
            friction: 0.0,
        },
        speed: 20.0,
        tangential: 0.0,
        spin: 0.0,
        on_plane: false,
        rayleigh_fraction,
    }
}

/// Chung & Ooi test 2: aluminium-alloy sphere R = 0.1 m on a rigid plane at 0.2 m/s.
pub fn test2(rayleigh_fraction: f64) -> Impact {
    Impact {
        radius: 0.1,
        material: Material {
            density: 2699.0,
            youngs_modulus: 7.0e10,
            poisson_ratio: 0.3,
            restitution: 1.0,
            tangential_restitution: 1.0,
            friction: 0.0,
        },
        speed: 0.2,
        tangential: 0.0,
        spin: 0.0,
        on_plane: true,
        rayleigh_fraction,
    }
}

/// Chung & Ooi test 3: aluminium-oxide sphere R = 2.5 mm on a rigid plane, restitution ε.
pub fn test3(restitution: f64, speed: f64, rayleigh_fraction: f64) -> Impact {
    Impact {
        radius: 0.0025,
        material: Material {
            density: 4000.0,
            youngs_modulus: 3.8e11,
            poisson_ratio: 0.23,
            restitution,
            tangential_restitution: restitution,
            friction: 0.0,
        },
        speed,
        tangential: 0.0,
        spin: 0.0,
        on_plane: true,
        rayleigh_fraction,
    }
}

/// The step shares of the accuracy–cost table.
pub const FRACTIONS: [f64; 5] = [0.4, 0.2, 0.1, 0.05, 0.025];

/// One row of the accuracy–cost table.
#[derive(Clone, Debug)]
pub struct ConvergenceRow {
    pub test: &'static str,
    pub fraction: f64,
    pub dt: f64,
    pub err_overlap: f64,
    pub err_force: f64,
    pub err_time: f64,
    pub err_restitution: f64,
    pub wall_seconds: f64,
    pub steps: u64,
}

/// Every test at every step share of [`FRACTIONS`], against theory, with its best-of-three
/// wall time.
pub fn convergence_table() -> Vec<ConvergenceRow> {
    let mut rows = vec![];
    for f in FRACTIONS {
        for (name, imp, e_target) in [
            ("test1", test1(f), 1.0),
            ("test2", test2(f), 1.0),
            ("test3_e0.9", test3(0.9, 3.9, f), 0.9),
        ] {
            let (d, fmax, tc) = imp.theory();
            // Best of three for the wall time: the run is short.
            let mut r = imp.run();
            for _ in 0..2 {
                let again = imp.run();
                r.wall_seconds = r.wall_seconds.min(again.wall_seconds);
            }
            rows.push(ConvergenceRow {
                test: name,
                fraction: f,
                dt: imp.dt(),
                // Hertz peak values hold for elastic impacts only.
                err_overlap: if e_target == 1.0 {
                    (r.max_overlap - d).abs() / d
                } else {
                    f64::NAN
                },
                err_force: if e_target == 1.0 {
                    (r.max_force - fmax).abs() / fmax
                } else {
                    f64::NAN
                },
                err_time: if e_target == 1.0 {
                    (r.contact_time - tc).abs() / tc
                } else {
                    f64::NAN
                },
                err_restitution: (r.restitution - e_target).abs() / e_target,
                wall_seconds: r.wall_seconds,
                steps: r.steps,
            });
        }
    }
    rows
}
