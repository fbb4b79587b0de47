//! Building a validated scene into a world: radii first (they size the walls, the skin and the
//! time step), then grains, walls, the time step and the stages. The checks that need the built
//! geometry (box against interaction range, grains inside the walls) are made here.

use super::{Built, Scene, SceneError, ShearStart, Stage, WallKind};
use crate::dem::packing::{bidisperse_radii, random_sequential_around, triangular_monolayer};
use crate::dem::stability::{Limits, TimeStep, choose_time_step};
use crate::dem::walls::{PlaneWall, Plate, Servo};
use crate::dem::{Domain, World};
use glam::DVec3;
use std::path::PathBuf;

fn invalid(file: &str, key: &str, reason: String) -> SceneError {
    SceneError::Invalid {
        file: file.to_string(),
        key: key.to_string(),
        reason,
    }
}

/// Most steps a stage may plan (2^50, about 1.1e15: a one-grain run at 1e8 steps/s would take
/// 130 days).
const MAX_STAGE_STEPS: f64 = (1u64 << 50) as f64;

/// Bytes a grain certainly takes while a world is built: well below a stepping world's peak,
/// which `fivefold bench engine` prints.
const BUILD_BYTES_PER_GRAIN: usize = 512;

/// The radii a scene asks for.
struct Radii {
    /// Those of `[grains.generate]`, in insertion order.
    generated: Vec<f64>,
    /// Smallest and largest over generated and listed grains.
    min: f64,
    max: f64,
}

/// Where the rough plates go: their spheres' radii and the centre planes at both ends of z.
struct PlateGeometry {
    rough: bool,
    pool: Vec<f64>,
    r_max: f64,
    z_bottom: f64,
    z_top: f64,
}

impl Scene {
    /// Builds the world: grains, walls, time step, stages.
    pub fn build(&self, file: &str) -> Result<Built, SceneError> {
        self.check_memory(file)?;
        let material = self.material();
        let origin = DVec3::from_array(self.domain.origin);
        let domain = Domain {
            lo: origin,
            hi: origin + DVec3::from_array(self.domain.size),
            periodic: self.domain.periodic,
        };
        let radii = self.radii();
        let skin = self.domain.skin * 2.0 * radii.min;
        let cutoff = 2.0 * radii.max + skin;
        for k in 0..3 {
            if domain.periodic[k] && domain.length()[k] < 2.0 * cutoff {
                return Err(invalid(
                    file,
                    "domain.size",
                    format!(
                        "periodic edge {} = {} m is shorter than twice the interaction range {cutoff:.3e} m; enlarge the box",
                        ["x", "y", "z"][k],
                        domain.length()[k]
                    ),
                ));
            }
        }
        let plates = self.plate_geometry(&domain, &radii);
        if plates.rough && plates.z_top - plates.z_bottom < 4.0 * plates.r_max {
            return Err(invalid(
                file,
                "domain.size",
                "the gap between the rough plates is smaller than two grain diameters".into(),
            ));
        }

        let mut world = World::new(domain, material, 1.0, skin);
        world.gravity = DVec3::from_array(self.domain.gravity);
        self.add_grains(&mut world, &domain, &radii, &plates, file)?;
        self.check_listed_overlaps(&domain, file)?;
        let servo_plate = self.add_walls(&mut world, &domain, &radii, &plates);
        check_inside(&world, &domain, &plates, file)?;
        let time_step = self.set_time_step(&mut world, &radii, file)?;
        self.check_stage_lengths(&time_step, file)?;
        world.prepare();

        let out_dir = self
            .output
            .dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join(&self.name));
        Ok(Built {
            world,
            stages: self.stages(time_step.dt),
            time_step,
            out_dir,
            servo_plate,
        })
    }

    fn radii(&self) -> Radii {
        let (generated, r_small) = match &self.grains.generate {
            Some(g) => {
                let rs = g.small_radius();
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
        let min = r_small.min(list_r_min);
        let max = generated
            .iter()
            .chain(self.grains.list.iter().map(|g| &g.radius))
            .cloned()
            .fold(0.0, f64::max);
        Radii {
            generated,
            min,
            max,
        }
    }

    /// Rough plates: centres of the glued spheres at the bottom and top of z.
    fn plate_geometry(&self, domain: &Domain, radii: &Radii) -> PlateGeometry {
        let pool: Vec<f64> = if radii.generated.is_empty() {
            vec![radii.min]
        } else {
            let mut u = radii.generated.clone();
            u.sort_by(f64::total_cmp);
            u.dedup();
            u
        };
        let r_max = pool.iter().cloned().fold(0.0, f64::max);
        PlateGeometry {
            rough: self
                .walls
                .as_ref()
                .is_some_and(|w| w.kind == WallKind::Rough),
            pool,
            r_max,
            z_bottom: domain.lo.z + r_max,
            z_top: domain.hi.z - r_max,
        }
    }

    /// The listed grains, then the generated ones (random sequential insertion).
    // `!(a > b)` on purpose: it also refuses NaN.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn add_grains(
        &self,
        world: &mut World,
        domain: &Domain,
        radii: &Radii,
        plates: &PlateGeometry,
        file: &str,
    ) -> Result<(), SceneError> {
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
            if plates.rough {
                lo.z = plates.z_bottom + plates.r_max;
                hi.z = plates.z_top - plates.r_max;
            }
            if let Some(l) = g.region_lo {
                lo = DVec3::from_array(l);
            }
            if let Some(h) = g.region_hi {
                hi = DVec3::from_array(h);
            }
            if (0..3).any(|k| !(hi[k] > lo[k])) {
                return Err(invalid(
                    file,
                    "grains.generate.region_lo",
                    format!("insertion region is empty: lo {lo} hi {hi}"),
                ));
            }
            // generated grains keep clear of the listed ones
            let listed: Vec<(DVec3, f64)> = self
                .grains
                .list
                .iter()
                .map(|g| (DVec3::from_array(g.position), g.radius))
                .collect();
            let positions = random_sequential_around(
                domain,
                lo,
                hi,
                &radii.generated,
                &listed,
                g.seed,
                g.attempts,
            )
            .map_err(|err| SceneError::Packing {
                file: file.to_string(),
                err,
            })?;
            use crate::dem::packing::sample_normal;
            use rand::SeedableRng;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(g.seed ^ 0x7e10c17);
            for (p, &r) in positions.iter().zip(&radii.generated) {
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
            return Err(invalid(file, "grains", "no grains".into()));
        }
        Ok(())
    }

    /// Listed grains against each other (generated ones are overlap-free by construction).
    fn check_listed_overlaps(&self, domain: &Domain, file: &str) -> Result<(), SceneError> {
        let list = &self.grains.list;
        // flat walls stand at the box planes of the bounded axes: the same half-radius rule
        let flat = self
            .walls
            .as_ref()
            .is_some_and(|w| w.kind == WallKind::Flat);
        for (k, g) in list.iter().enumerate() {
            for a in (0..3).filter(|&a| flat && !domain.periodic[a]) {
                for (plane, gap) in [
                    (domain.lo[a], g.position[a] - domain.lo[a]),
                    (domain.hi[a], domain.hi[a] - g.position[a]),
                ] {
                    if g.radius - gap > 0.5 * g.radius {
                        return Err(invalid(
                            file,
                            &format!("grains.list[{k}]"),
                            format!(
                                "overlaps the flat wall at {} = {plane} m by more than half its radius (centre {gap:e} m from it, radius {} m)",
                                ["x", "y", "z"][a],
                                g.radius
                            ),
                        ));
                    }
                }
            }
        }
        for k in 0..list.len() {
            for l in k + 1..list.len() {
                let (a, b) = (&list[k], &list[l]);
                let dist = domain
                    .delta(DVec3::from_array(a.position), DVec3::from_array(b.position))
                    .length();
                if dist < 0.5 * (a.radius + b.radius) {
                    return Err(invalid(
                        file,
                        &format!("grains.list[{l}]"),
                        format!(
                            "overlaps grains.list[{k}] by more than half the radii sum (centre distance {dist:e} m)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Rough plates (the top one servoed when the scene shears) or flat planes; returns the
    /// servoed plate's index.
    fn add_walls(
        &self,
        world: &mut World,
        domain: &Domain,
        radii: &Radii,
        plates: &PlateGeometry,
    ) -> Option<usize> {
        let w = self.walls.as_ref()?;
        match w.kind {
            WallKind::Rough => {
                let spacing = w.spacing * 2.0 * radii.min;
                let seed = self.grains.generate.as_ref().map_or(0, |g| g.seed);
                for (name, z, facing, s) in [
                    ("bottom", plates.z_bottom, 1.0, seed),
                    ("top", plates.z_top, -1.0, seed + 1),
                ] {
                    let (centres, radii) =
                        triangular_monolayer(domain, z, spacing, &plates.pool, s);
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
                let s = self.shear.as_ref()?;
                world.plates[1].servo = Some(Servo {
                    pressure: s.pressure,
                    gain: s.servo_gain,
                    max_speed: s.compaction_max_speed,
                    form: s.servo_form,
                    area: domain.area_normal_to(2),
                    approach: true,
                    floor_speed: 0.2 * s.compaction_max_speed,
                });
                Some(1)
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
                None
            }
        }
    }

    /// Time step from the smallest grain and the fastest expected impact, and the checks'
    /// limits that follow from that speed.
    fn set_time_step(
        &self,
        world: &mut World,
        radii: &Radii,
        file: &str,
    ) -> Result<TimeStep, SceneError> {
        let material = self.material();
        let max_init_speed = world.vel.iter().map(|v| v.length()).fold(0.0, f64::max);
        let drive = self.shear.as_ref().map_or(0.0, |s| {
            s.velocity
                .max(s.compaction_max_speed)
                .max(s.servo_max_speed)
        });
        let d = &self.domain;
        let fall = crate::dem::stability::free_fall_speed(d.gravity, d.size, d.periodic);
        if self.time.expected_speed.is_none() {
            self.check_fall(fall, radii.min, file)?;
        }
        let expected = self
            .time
            .expected_speed
            .unwrap_or((2.0 * max_init_speed).max(drive).max(fall).max(0.1));
        let fraction = self
            .time
            .rayleigh_fraction
            .unwrap_or(crate::dem::stability::DEFAULT_RAYLEIGH_FRACTION);
        let time_step = choose_time_step(
            self.time.dt,
            fraction,
            radii.min,
            radii.max,
            &material,
            expected,
        )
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
        Ok(time_step)
    }

    /// Refuses a grain count whose world this process cannot allocate, before any of it is
    /// built: a count that fits the box but not the machine had aborted in the allocator. The
    /// probe reserves [`BUILD_BYTES_PER_GRAIN`] a grain and frees it untouched, so it costs no
    /// memory; where the system promises any amount (overcommit), it passes.
    fn check_memory(&self, file: &str) -> Result<(), SceneError> {
        let count = self.grains.generate.as_ref().map_or(0, |g| g.count) + self.grains.list.len();
        let bytes = count as u128 * BUILD_BYTES_PER_GRAIN as u128;
        let fits = usize::try_from(bytes)
            .ok()
            .is_some_and(|b| Vec::<u8>::new().try_reserve_exact(b).is_ok());
        if fits {
            return Ok(());
        }
        let key = if self.grains.generate.is_some() {
            "grains.generate.count"
        } else {
            "grains.list"
        };
        Err(invalid(
            file,
            key,
            format!(
                "{count} grains need at least {:.3e} bytes to build ({BUILD_BYTES_PER_GRAIN} a grain), more than this machine will allocate; lower the count, or run the case on a larger machine",
                bytes as f64
            ),
        ))
    }

    /// Refuses a gravity under which two of the smallest grains meeting at the free-fall speed
    /// would overlap beyond `checks.max_overlap_ratio` (the run would stop at once, blaming an
    /// overlap).
    fn check_fall(&self, fall: f64, r_min: f64, file: &str) -> Result<(), SceneError> {
        use crate::dem::material::{effective_youngs, harmonic, hertz_max_overlap, sphere_mass};
        let material = self.material();
        let m = sphere_mass(r_min, &material);
        let e_eff = effective_youngs(&material, &material);
        let ratio = hertz_max_overlap(harmonic(m, m), harmonic(r_min, r_min), e_eff, fall) / r_min;
        let limit = self.checks.max_overlap_ratio;
        if ratio > limit {
            return Err(invalid(
                file,
                "domain.gravity",
                format!(
                    "a grain falling across the box reaches {fall:.3e} m/s, and two of the smallest grains meeting at that speed would overlap by {:.0} % of their radius, beyond checks.max_overlap_ratio ({:.0} %): the material is too soft for this gravity; lower it, or set time.expected_speed to the impact speed you expect",
                    100.0 * ratio,
                    100.0 * limit
                ),
            ));
        }
        Ok(())
    }

    /// Refuses a stage that would take more than [`MAX_STAGE_STEPS`] steps: with a drive speed
    /// of 1e300 m/s the automatic step is ~1e-60 s and compaction could never end. The shear
    /// stage is bounded with the box height for the gap, which the gap never exceeds.
    fn check_stage_lengths(&self, time_step: &TimeStep, file: &str) -> Result<(), SceneError> {
        let dt = time_step.dt;
        let mut plans: Vec<(&str, f64)> = Vec::new();
        match &self.shear {
            Some(s) => {
                // `compaction_max_time` only caps a compaction that ends at its pressure, so
                // it may be as large as one likes; the window must pass for it to end
                plans.push(("shear.compaction_window", s.compaction_window / dt));
                // a sequential shear stage at velocity 0 ends at once; sheared during
                // compaction, it would wait for a strain that never comes
                let still = s.velocity == 0.0 && s.start != ShearStart::WithCompaction;
                let shear = if s.strain == 0.0 || still {
                    0.0
                } else {
                    s.strain * self.domain.size[2] / (s.velocity * dt)
                };
                plans.push(("shear.velocity", shear));
            }
            None => plans.push(("time.duration", self.time.duration.unwrap_or(0.0) / dt)),
        }
        let share = dt / time_step.rayleigh_time;
        for (key, steps) in plans {
            // `!(a <= b)` on purpose: NaN is refused too
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(steps <= MAX_STAGE_STEPS) {
                let why = if key == "shear.velocity"
                    && self.shear.as_ref().is_some_and(|s| s.velocity == 0.0)
                {
                    "; a strain above 0 needs a shear velocity above 0"
                } else if share < 1e-3 {
                    "; a very fast drive or grain speed makes the automatic step this short"
                } else {
                    ""
                };
                return Err(invalid(
                    file,
                    key,
                    format!(
                        "the stage would take {steps:.3e} steps of dt = {dt:.3e} s ({share:.3e} × the Rayleigh time), more than {MAX_STAGE_STEPS:.3e}, and could not end{why}"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Compaction then shear (or both at once with `shear.start = "with_compaction"`), or one
    /// free stage of `time.duration`.
    pub fn stages(&self, dt: f64) -> Vec<Stage> {
        match &self.shear {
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
        }
    }
}

/// Grains must lie inside bounded axes (between the plates for rough walls).
// `!(a > b)` on purpose: it also refuses NaN.
#[allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]
fn check_inside(
    world: &World,
    domain: &Domain,
    plates: &PlateGeometry,
    file: &str,
) -> Result<(), SceneError> {
    for i in 0..world.n_free {
        for k in 0..3 {
            let (lo, hi) = if plates.rough && k == 2 {
                (plates.z_bottom, plates.z_top)
            } else {
                (domain.lo[k], domain.hi[k])
            };
            if !domain.periodic[k] && !(world.pos[i][k] > lo && world.pos[i][k] < hi) {
                return Err(invalid(
                    file,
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
    Ok(())
}
