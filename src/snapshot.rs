//! The one immutable state type that crosses threads and modules: everything the tessellation,
//! the analysis, the renderer and the recorders read.

use crate::dem::contact::{
    PairParams, normal_elastic_energy, pair_params, tangential_elastic_energy,
};
use crate::dem::world::{Body, World};
use crate::dem::{Domain, Material};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// One touching pair at the snapshot time.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Contact {
    /// Indices into the snapshot's arrays (i < j).
    pub i: u32,
    pub j: u32,
    /// Unit normal from i to j.
    pub normal: DVec3,
    /// Branch vector from i's centre to j's (minimum image).
    pub branch: DVec3,
    pub overlap: f64,
    /// Repulsive normal force magnitude, N.
    pub normal_force: f64,
    /// Total force on i, N.
    pub force: DVec3,
    /// Elastic energy stored in the contact (normal + tangential), J.
    pub elastic_energy: f64,
}

impl Contact {
    /// Tangential part of the force on i (the force minus its component along the normal), N.
    pub fn tangential_force(&self) -> DVec3 {
        self.force - self.force.dot(self.normal) * self.normal
    }
}

/// What a plate is doing.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlateState {
    pub name: String,
    pub z: f64,
    pub velocity: DVec3,
    /// Force of the grains on the plate, N.
    pub force: DVec3,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Snapshot {
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub domain: Domain,
    pub material: Material,
    /// Spheres 0..n_free are grains, the rest glued plate spheres.
    pub n_free: usize,
    pub ids: Vec<u32>,
    /// 0 for grains, 1 + plate index for glued spheres.
    pub body: Vec<u8>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub omega: Vec<DVec3>,
    pub force: Vec<DVec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub contacts: Vec<Contact>,
    pub plates: Vec<PlateState>,
}

impl Snapshot {
    pub fn from_world(w: &World) -> Snapshot {
        let mut contacts = Vec::new();
        for (k, p) in w.nlist.pairs.iter().enumerate() {
            let (i, j) = (p.i as usize, p.j as usize);
            let branch = w.domain.delta(w.pos[i], w.pos[j]);
            let dist = branch.length();
            let overlap = w.radius[i] + w.radius[j] - dist;
            if overlap <= 0.0 || dist == 0.0 {
                continue;
            }
            let normal = branch / dist;
            let f = w.pair_force(k);
            let params = &w.params_of(k);
            let spring = w.springs.get(k).copied().unwrap_or(DVec3::ZERO);
            contacts.push(Contact {
                i: p.i,
                j: p.j,
                normal,
                branch,
                overlap,
                normal_force: (-f.dot(normal)).max(0.0),
                force: f,
                elastic_energy: normal_elastic_energy(params, overlap)
                    + tangential_elastic_energy(params, overlap, spring),
            });
        }
        Snapshot {
            step: w.step,
            time: w.time,
            dt: w.dt,
            domain: w.domain,
            material: w.material,
            n_free: w.n_free,
            ids: w.id.clone(),
            body: w
                .body
                .iter()
                .map(|b| match b {
                    Body::Free => 0,
                    Body::Plate(k) => 1 + *k,
                })
                .collect(),
            // The engine wraps only at neighbour rebuilds; consumers get positions in the box.
            pos: w.pos.iter().map(|p| w.domain.wrap(*p)).collect(),
            vel: w.vel.clone(),
            omega: w.omega.clone(),
            force: w.force.clone(),
            radius: w.radius.clone(),
            mass: w.mass.clone(),
            contacts,
            plates: w
                .plates
                .iter()
                .map(|p| PlateState {
                    name: p.name.clone(),
                    z: p.origin.z,
                    velocity: p.velocity,
                    force: p.force,
                })
                .collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The contact constants of spheres `i` and `j` (one material for every sphere).
    pub fn pair_params(&self, i: usize, j: usize) -> PairParams {
        pair_params(
            self.radius[i],
            self.radius[j],
            self.mass[i],
            self.mass[j],
            &self.material,
            &self.material,
        )
    }

    /// Species of each flowing grain: 0 small, 1 large (radius above the midpoint of the
    /// grains' radius range; all 0 when the grains are monodisperse).
    pub fn species(&self) -> Vec<u8> {
        let r = &self.radius[..self.n_free.min(self.len())];
        let lo = r.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let split = 0.5 * (lo + hi);
        r.iter().map(|&x| u8::from(x > split)).collect()
    }

    /// Mean number of contacts per grain (contacts with plate spheres included).
    pub fn mean_coordination(&self) -> f64 {
        if self.n_free == 0 {
            return 0.0;
        }
        let n = self.n_free as u32;
        let ends: usize = self
            .contacts
            .iter()
            .map(|c| usize::from(c.i < n) + usize::from(c.j < n))
            .sum();
        ends as f64 / self.n_free as f64
    }
}
