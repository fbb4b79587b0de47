//! The state of a run as LAMMPS input: the data file (`atom_style sphere`, velocities and
//! spins), the mapping of SPEC §2 onto `pair_style granular`, and the files of an export.
//!
//! Types: 1 grains, 2 the bottom plate's glued spheres, 3 the top plate's (fivefold's own dump
//! layout, so the run's dumps read back with the detected roles). Plate spheres get a density
//! 1e15 times the grains', so LAMMPS's m_eff = m_i m_j / (m_i + m_j) is the grain's mass to
//! 1e-15, as SPEC §2 asks for a glued sphere; `fix move` drives them and ignores their mass.

use crate::dem::World;
use crate::dem::material::{damping_alpha, effective_shear, effective_youngs};
use crate::dem::world::Body;
use crate::run::RunState;
use std::fmt::Write as _;

/// Plate sphere density relative to the grains'.
pub const PLATE_DENSITY_FACTOR: f64 = 1e15;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("cannot export to LAMMPS: {0}")]
    Unsupported(String),
}

/// The files of an export, by name, and the departures from fivefold's law it states.
#[derive(Clone, Debug)]
pub struct LammpsExport {
    pub files: Vec<(String, String)>,
    pub departures: Vec<String>,
}

impl LammpsExport {
    /// Writes the files into `dir` (each atomically); an error names the file.
    pub fn write_to(&self, dir: &std::path::Path) -> Result<(), String> {
        for (name, text) in &self.files {
            let p = dir.join(name);
            crate::io::atomic_write(&p, text.as_bytes())
                .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
        }
        Ok(())
    }
}

/// The `pair_coeff` numbers that give SPEC §2 in LAMMPS's `pair_style granular`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawMapping {
    /// `hertz/material E e ν`: k_n = 4/3 E_eff with E_eff mixed as in SPEC.
    pub youngs: f64,
    pub restitution: f64,
    pub poisson: f64,
    /// `mindlin k_t x_γt μ`: k_t = 8 G_eff (per contact radius a = √(R_eff δ)).
    pub kt: f64,
    /// Tangential damping as a multiple of the normal damping prefactor.
    pub x_gammat: f64,
    pub mu: f64,
}

/// Derives the mapping. LAMMPS's Hertz force is k a δ with a = √(R_eff δ), so k = 4/3 E_eff
/// gives k_n δ^{3/2}; `damping coeff_restitution` gives η = α(e) √(m_eff F_ne/δ), which is
/// SPEC's η_n δ^{1/4} with the same α; Mindlin's k_t a gives k_t δ^{1/2} with k = 8 G_eff;
/// its damping is x_γt times the normal prefactor, so x_γt = α(ε_t)/α(ε_n) · √(k_t/k_n).
pub fn law_mapping(world: &World) -> Result<LawMapping, ExportError> {
    let m = &world.material;
    let e_eff = effective_youngs(m, m);
    let g_eff = effective_shear(m, m);
    let (an, at) = (
        damping_alpha(m.restitution),
        damping_alpha(m.tangential_restitution),
    );
    let x_gammat = if an > 0.0 {
        at / an * (6.0 * g_eff / e_eff).sqrt()
    } else if at == 0.0 {
        0.0
    } else {
        return Err(ExportError::Unsupported(format!(
            "ε_n = 1 with ε_t = {}: LAMMPS scales the tangential damping by the normal one, which is zero",
            m.tangential_restitution
        )));
    };
    Ok(LawMapping {
        youngs: m.youngs_modulus,
        restitution: m.restitution,
        poisson: m.poisson_ratio,
        kt: 8.0 * g_eff,
        x_gammat,
        mu: if world.tangential { m.friction } else { 0.0 },
    })
}

/// LAMMPS atom type of a sphere: 1 grain, 2 bottom plate, 3 top plate.
fn atom_type(world: &World, i: usize) -> u32 {
    match world.body[i] {
        Body::Free => 1,
        Body::Plate(k) => {
            if world.plates[k as usize].facing > 0.0 {
                2
            } else {
                3
            }
        }
    }
}

/// Checks what the deck cannot carry.
fn check_exportable(state: &RunState) -> Result<(), ExportError> {
    let w = &state.world;
    if !w.planes.is_empty() {
        return Err(ExportError::Unsupported(
            "flat plane walls are not exported (use walls.kind = \"rough\", glued-sphere plates)"
                .into(),
        ));
    }
    if !(w.plates.is_empty() || w.plates.len() == 2) {
        return Err(ExportError::Unsupported(format!(
            "{} plates: the deck knows a bottom and a top plate",
            w.plates.len()
        )));
    }
    if w.plates.len() == 2 && w.plates[0].facing == w.plates[1].facing {
        return Err(ExportError::Unsupported(
            "both plates face the same way".into(),
        ));
    }
    if let Some(crate::scene::Stage::ShearCompaction { .. }) = state.stages.get(state.stage) {
        return Err(ExportError::Unsupported(
            "shear.start = \"with_compaction\" is not exported; export the compacted checkpoint of a two-stage scene".into(),
        ));
    }
    if state
        .stages
        .iter()
        .skip(state.stage)
        .any(|s| matches!(s, crate::scene::Stage::ShearCompaction { .. }))
    {
        return Err(ExportError::Unsupported(
            "shear.start = \"with_compaction\" is not exported".into(),
        ));
    }
    Ok(())
}

/// The whole export of `state`: `data.fivefold`, `in.fivefold`, `scene.toml`, `README.md`.
pub fn export_lammps(state: &RunState) -> Result<LammpsExport, ExportError> {
    check_exportable(state)?;
    let law = law_mapping(&state.world)?;
    let data = data_file(&state.world, &state.scene_file);
    let departures = super::lammps_deck::departures(state);
    let deck = super::lammps_deck::deck(state, &law, &departures);
    let readme = super::lammps_deck::readme(state, &departures);
    Ok(LammpsExport {
        files: vec![
            ("data.fivefold".into(), data),
            ("in.fivefold".into(), deck),
            ("scene.toml".into(), state.scene_text.clone()),
            ("README.md".into(), readme),
        ],
        departures,
    })
}

/// z extent the box must hold: every sphere with a margin of two largest diameters (the
/// boundary is shrink-wrapped with this as its minimum).
pub(super) fn z_bounds(world: &World) -> (f64, f64) {
    let rmax = world.radius.iter().copied().fold(0.0, f64::max);
    let (mut lo, mut hi) = (world.domain.lo.z, world.domain.hi.z);
    for (p, r) in world.pos.iter().zip(&world.radius) {
        lo = lo.min(p.z - r);
        hi = hi.max(p.z + r);
    }
    (lo - 4.0 * rmax, hi + 4.0 * rmax)
}

/// The LAMMPS data file: atoms (`id type diameter density x y z`) and velocities
/// (`id vx vy vz ωx ωy ωz`), full precision. Ids are fivefold's ids + 1.
pub fn data_file(world: &World, scene_file: &str) -> String {
    let d = &world.domain;
    let n = world.pos.len();
    let mut t = String::with_capacity(160 * n + 512);
    let _ = writeln!(
        t,
        "LAMMPS data file written by fivefold export (scene {scene_file}, step {})\n",
        world.step
    );
    let _ = writeln!(t, "{n} atoms\n3 atom types\n");
    let (zlo, zhi) = if d.periodic[2] {
        (d.lo.z, d.hi.z)
    } else {
        z_bounds(world)
    };
    let _ = writeln!(t, "{:e} {:e} xlo xhi", d.lo.x, d.hi.x);
    let _ = writeln!(t, "{:e} {:e} ylo yhi", d.lo.y, d.hi.y);
    let _ = writeln!(t, "{zlo:e} {zhi:e} zlo zhi\n");
    let _ = writeln!(t, "Atoms # sphere\n");
    let rho = world.material.density;
    for i in 0..n {
        let p = d.wrap(world.pos[i]);
        let ty = atom_type(world, i);
        let dens = if ty == 1 {
            rho
        } else {
            rho * PLATE_DENSITY_FACTOR
        };
        let _ = writeln!(
            t,
            "{} {ty} {:?} {:?} {:?} {:?} {:?}",
            world.id[i] + 1,
            2.0 * world.radius[i],
            dens,
            p.x,
            p.y,
            p.z
        );
    }
    let _ = writeln!(t, "\nVelocities\n");
    for i in 0..n {
        let (v, w) = (world.vel[i], world.omega[i]);
        let _ = writeln!(
            t,
            "{} {:?} {:?} {:?} {:?} {:?} {:?}",
            world.id[i] + 1,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::pair_params;
    use crate::dem::material::Material;

    #[test]
    fn mapping_reproduces_the_spec_constants() {
        let m = Material {
            tangential_restitution: 0.7,
            ..Material::SEED
        };
        let d = crate::dem::Domain {
            lo: glam::DVec3::ZERO,
            hi: glam::DVec3::ONE,
            periodic: [true; 3],
        };
        let mut w = World::new(d, m, 1e-6, 1e-4);
        w.tangential = true;
        let law = law_mapping(&w).unwrap();
        let (r1, r2, m1, m2) = (0.003, 0.004, 1e-4, 2e-4);
        let p = pair_params(r1, r2, m1, m2, &m, &m);
        let r_eff = r1 * r2 / (r1 + r2);
        let m_eff = m1 * m2 / (m1 + m2);
        // LAMMPS: k_n = 4/3 E_eff √R_eff with E_eff from (E, ν), k_t a = 8 G_eff √(R_eff δ).
        let e_eff = law.youngs / (2.0 * (1.0 - law.poisson * law.poisson));
        assert!((4.0 / 3.0 * e_eff * r_eff.sqrt() / p.kn - 1.0).abs() < 1e-12);
        assert!((law.kt * r_eff.sqrt() / p.kt - 1.0).abs() < 1e-12);
        // coeff_restitution: −√(3/2)·2√(5/6) ln e / √(π² + ln² e) is SPEC's α.
        let l = law.restitution.ln();
        let damp = -1.5f64.sqrt() * 2.0 * (5.0f64 / 6.0).sqrt() * l
            / (std::f64::consts::PI.powi(2) + l * l).sqrt();
        let eta_n = damp * (m_eff * p.kn).sqrt();
        assert!((eta_n / p.eta_n - 1.0).abs() < 1e-12);
        assert!((law.x_gammat * eta_n / p.eta_t - 1.0).abs() < 1e-12);
        assert_eq!(law.mu, 0.5);
    }
}
