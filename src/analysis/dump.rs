//! Snapshots from LAMMPS / LIGGGHTS text dumps.

use super::structure::CellList;
use crate::dem::Material;
use crate::dem::contact::{normal_elastic_energy, normal_force};
use crate::dem::material::sphere_mass;
use crate::io::dump::DumpFrame;
use crate::io::roles::TypeRoles;
use crate::snapshot::{Contact, PlateState, Snapshot};
use glam::DVec3;

/// Builds a [`Snapshot`] from a dump frame.
///
/// - Grains: atoms of the grain types of `roles`; atoms of its wall types are glued plate
///   spheres, those below the middle of the frame's z extent the bottom plate (body 1), the
///   others the top plate (body 2). Grains come first, then the bottom, then the top plate
///   spheres (input order kept within each group). Ids become `id − 1`.
/// - Masses from `material`'s density (plate spheres: infinite, as in the engine).
/// - Contacts are recomputed from the overlaps with the elastic Hertz part of the contact law
///   only (`normal_force` at zero overlap rate, `normal_elastic_energy`); the tangential force
///   and energy are unknown and set to zero, so contact shear stresses from such snapshots
///   come from the normal forces alone.
/// - Plates: z and velocity are the means over their spheres, force the sum of the dump's
///   per-sphere forces (zero when the dump has no force columns).
/// - Time and dt are unknown (zero); the step is the dump's timestep.
pub fn snapshot_from_dump(frame: &DumpFrame, material: &Material, roles: &TypeRoles) -> Snapshot {
    snapshot_from_dump_numbered(frame, material, roles, 1)
}

/// [`snapshot_from_dump`] for a dump whose atoms are numbered from `first_id` (LAMMPS's 1, or
/// 0): the snapshot's id of a dump's atom id is `id − first_id`.
pub fn snapshot_from_dump_numbered(
    frame: &DumpFrame,
    material: &Material,
    roles: &TypeRoles,
    first_id: u64,
) -> Snapshot {
    let n = frame.positions.len();
    let z = |k: usize| frame.positions[k][2];
    let zlo = (0..n).map(z).fold(f64::INFINITY, f64::min);
    let zhi = (0..n).map(z).fold(f64::NEG_INFINITY, f64::max);
    let mid = 0.5 * (zlo + zhi);
    let group = |k: usize| -> u8 {
        if !roles.is_wall(frame.type_of(k)) {
            0
        } else if z(k) < mid {
            1
        } else {
            2
        }
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&k| group(k));
    let n_free = order.iter().filter(|&&k| group(k) == 0).count();
    let get3 = |v: &Option<Vec<[f64; 3]>>, k: usize| {
        v.as_ref()
            .and_then(|v| v.get(k))
            .map_or(DVec3::ZERO, |a| DVec3::from_array(*a))
    };
    let domain = frame.domain();
    let mut s = Snapshot {
        step: frame.timestep,
        time: 0.0,
        dt: 0.0,
        domain,
        material: *material,
        n_free,
        ids: order
            .iter()
            .map(|&k| frame.ids[k].saturating_sub(first_id) as u32)
            .collect(),
        body: order.iter().map(|&k| group(k)).collect(),
        pos: order
            .iter()
            .map(|&k| DVec3::from_array(frame.positions[k]))
            .collect(),
        vel: order.iter().map(|&k| get3(&frame.velocities, k)).collect(),
        omega: order.iter().map(|&k| get3(&frame.omegas, k)).collect(),
        force: order.iter().map(|&k| get3(&frame.forces, k)).collect(),
        radius: order.iter().map(|&k| frame.radii[k]).collect(),
        mass: order
            .iter()
            .enumerate()
            .map(|(new, &k)| {
                if new < n_free {
                    sphere_mass(frame.radii[k], material)
                } else {
                    f64::INFINITY
                }
            })
            .collect(),
        contacts: vec![],
        plates: vec![],
    };
    for (b, name) in [(1u8, "bottom"), (2u8, "top")] {
        let idx: Vec<usize> = (0..s.len()).filter(|&k| s.body[k] == b).collect();
        if idx.is_empty() {
            continue;
        }
        let m = idx.len() as f64;
        s.plates.push(PlateState {
            name: name.into(),
            z: idx.iter().map(|&k| s.pos[k].z).sum::<f64>() / m,
            velocity: idx.iter().map(|&k| s.vel[k]).sum::<DVec3>() / m,
            force: idx.iter().map(|&k| s.force[k]).sum(),
        });
    }
    s.contacts = hertz_contacts(&s);
    s
}

/// Contacts of every overlapping pair with at least one flowing grain, with the elastic Hertz
/// normal force and energy (no damping, no tangential part).
pub fn hertz_contacts(s: &Snapshot) -> Vec<Contact> {
    let rmax = s.radius.iter().copied().fold(0.0, f64::max);
    let reach = 2.0 * rmax;
    let mut out = Vec::new();
    if s.is_empty() || reach <= 0.0 {
        return out;
    }
    let cl = CellList::new(&s.domain, &s.pos, reach);
    let n = s.n_free;
    cl.for_each_pair(&s.domain, &s.pos, reach, |i, j, d| {
        if i >= n && j >= n {
            return;
        }
        let dist = d.length();
        let overlap = s.radius[i] + s.radius[j] - dist;
        if overlap <= 0.0 || dist == 0.0 {
            return;
        }
        let p = s.pair_params(i, j);
        let normal = d / dist;
        let f = normal_force(&p, overlap, overlap.sqrt(), 0.0);
        out.push(Contact {
            i: i as u32,
            j: j as u32,
            normal,
            branch: d,
            overlap,
            normal_force: f,
            force: -f * normal,
            elastic_energy: normal_elastic_energy(&p, overlap),
        });
    });
    out.sort_by_key(|c| (c.i, c.j));
    out
}
