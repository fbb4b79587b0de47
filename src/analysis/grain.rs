//! Per-grain fields of one snapshot (flowing grains 0..n_free only): velocity, spin, LFFS and
//! Voronoi index of the radical cell, local packing fraction, coordination number, kinetic-energy
//! fluctuation about the local mean flow, elastic energy of its contacts and the local shear
//! rate.

use super::gradient::{NeighbourKind, local_shear_rate};
use crate::snapshot::Snapshot;
use crate::tess::{Filters, TessInput, tessellate};
use glam::DVec3;

/// Where the flowing layer lies and the length unit of the analysis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    /// Bottom and top reference planes, m: the plates' centre planes when the snapshot has two
    /// plates, else the extent of the grains (lowest z − R, highest z + R).
    pub z_lo: f64,
    pub z_hi: f64,
    /// Mean diameter of the flowing grains, m.
    pub d_mean: f64,
    /// Area normal to z, m².
    pub area: f64,
}

impl Slab {
    pub fn of(s: &Snapshot) -> Slab {
        let n = s.n_free;
        let d_mean = if n > 0 {
            2.0 * s.radius[..n].iter().sum::<f64>() / n as f64
        } else {
            0.0
        };
        let (z_lo, z_hi) = match plates_bottom_top(s) {
            Some((b, t)) => (s.plates[b].z, s.plates[t].z),
            None => {
                let lo = (0..n)
                    .map(|i| s.pos[i].z - s.radius[i])
                    .fold(f64::INFINITY, f64::min);
                let hi = (0..n)
                    .map(|i| s.pos[i].z + s.radius[i])
                    .fold(f64::NEG_INFINITY, f64::max);
                (lo, hi)
            }
        };
        Slab {
            z_lo,
            z_hi,
            d_mean,
            area: s.domain.area_normal_to(2),
        }
    }

    pub fn height(&self) -> f64 {
        self.z_hi - self.z_lo
    }

    /// Volume between the reference planes, m³.
    pub fn volume(&self) -> f64 {
        self.area * self.height()
    }

    /// Number of z bins of `width` mean diameters covering the slab.
    pub fn bins(&self, width: f64) -> usize {
        let w = width * self.d_mean;
        if w.is_nan() || w <= 0.0 || self.height().is_nan() || self.height() <= 0.0 {
            return 1;
        }
        ((self.height() / w).ceil() as usize).max(1)
    }

    /// Bin of height `z` (clamped into the slab).
    pub fn bin(&self, z: f64, width: f64) -> usize {
        let nb = self.bins(width);
        let w = width * self.d_mean;
        if w.is_nan() || w <= 0.0 {
            return 0;
        }
        (((z - self.z_lo) / w).floor().max(0.0) as usize).min(nb - 1)
    }
}

/// Indices (into `s.plates`) of the bottom and top plate, when there are at least two.
pub fn plates_bottom_top(s: &Snapshot) -> Option<(usize, usize)> {
    if s.plates.len() < 2 {
        return None;
    }
    let mut b = 0;
    let mut t = 0;
    for (k, p) in s.plates.iter().enumerate() {
        if p.z < s.plates[b].z {
            b = k;
        }
        if p.z > s.plates[t].z {
            t = k;
        }
    }
    (b != t).then_some((b, t))
}

/// Settings of the per-grain fields.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldOptions {
    /// Width of the z bins of the local mean flow, in mean grain diameters.
    pub bin_width: f64,
    pub neighbours: NeighbourKind,
    pub filters: Filters,
}

impl Default for FieldOptions {
    fn default() -> Self {
        FieldOptions {
            bin_width: 1.0,
            neighbours: NeighbourKind::Voronoi,
            filters: Filters::default(),
        }
    }
}

/// One entry per flowing grain (index k is sphere k of the snapshot).
#[derive(Clone, Debug, Default)]
pub struct GrainFields {
    pub slab: Option<Slab>,
    /// Height above the bottom reference plane, m.
    pub z: Vec<f64>,
    pub vel: Vec<DVec3>,
    pub omega: Vec<DVec3>,
    /// |ω|, rad/s.
    pub spin: Vec<f64>,
    /// Local fraction of five-edged faces of the radical cell (NaN for an empty cell).
    pub lffs: Vec<f64>,
    /// Voronoi index n3..n10 (after the tessellation filters).
    pub voronoi: Vec<[u32; 8]>,
    /// Local packing fraction 4/3 π R³ / V_cell (NaN for an empty cell).
    pub phi: Vec<f64>,
    /// Number of contacts (plate spheres count as partners).
    pub coordination: Vec<u32>,
    /// δE_k = ½ m |v − ⟨v⟩(z)|² + ½ I |ω − ⟨ω⟩(z)|², J.
    pub dek: Vec<f64>,
    /// Half the elastic energy of each of the grain's contacts, J.
    pub elastic: Vec<f64>,
    /// Local shear rate √(2 D:D) of the fitted velocity gradient, 1/s (NaN when the fit is
    /// ill-posed: fewer than 3 neighbours or coplanar ones).
    pub shear_rate: Vec<f64>,
    /// Voronoi neighbours of each grain (kept faces, deduplicated).
    pub neighbours: Vec<Vec<u32>>,
}

impl GrainFields {
    pub fn len(&self) -> usize {
        self.z.len()
    }

    pub fn is_empty(&self) -> bool {
        self.z.is_empty()
    }
}

/// Mass-weighted mean velocity and inertia-weighted mean spin of the flowing grains per z bin.
pub fn bin_mean_flow(s: &Snapshot, slab: &Slab, width: f64) -> (Vec<DVec3>, Vec<DVec3>) {
    let nb = slab.bins(width);
    let mut p = vec![DVec3::ZERO; nb];
    let mut m = vec![0.0; nb];
    let mut l = vec![DVec3::ZERO; nb];
    let mut inertia = vec![0.0; nb];
    for i in 0..s.n_free {
        let b = slab.bin(s.pos[i].z, width);
        let ii = 0.4 * s.mass[i] * s.radius[i] * s.radius[i];
        p[b] += s.mass[i] * s.vel[i];
        m[b] += s.mass[i];
        l[b] += ii * s.omega[i];
        inertia[b] += ii;
    }
    let v = p
        .iter()
        .zip(&m)
        .map(|(p, m)| if *m > 0.0 { *p / *m } else { DVec3::ZERO })
        .collect();
    let w = l
        .iter()
        .zip(&inertia)
        .map(|(l, i)| if *i > 0.0 { *l / *i } else { DVec3::ZERO })
        .collect();
    (v, w)
}

/// Kinetic-energy fluctuation of each flowing grain about its bin's mean flow.
pub fn kinetic_fluctuation(s: &Snapshot, slab: &Slab, width: f64) -> Vec<f64> {
    let (vb, wb) = bin_mean_flow(s, slab, width);
    (0..s.n_free)
        .map(|i| {
            let b = slab.bin(s.pos[i].z, width);
            let ii = 0.4 * s.mass[i] * s.radius[i] * s.radius[i];
            0.5 * s.mass[i] * (s.vel[i] - vb[b]).length_squared()
                + 0.5 * ii * (s.omega[i] - wb[b]).length_squared()
        })
        .collect()
}

/// Elastic energy of each flowing grain: half of each of its contacts' stored energy.
pub fn grain_elastic_energy(s: &Snapshot) -> Vec<f64> {
    let mut e = vec![0.0; s.n_free];
    for c in &s.contacts {
        for k in [c.i as usize, c.j as usize] {
            if k < s.n_free {
                e[k] += 0.5 * c.elastic_energy;
            }
        }
    }
    e
}

/// Contacts per flowing grain.
pub fn grain_coordination(s: &Snapshot) -> Vec<u32> {
    let mut z = vec![0u32; s.n_free];
    for c in &s.contacts {
        for k in [c.i as usize, c.j as usize] {
            if k < s.n_free {
                z[k] += 1;
            }
        }
    }
    z
}

/// Contact partners of every sphere.
pub fn contact_neighbours(s: &Snapshot) -> Vec<Vec<u32>> {
    let mut nb = vec![Vec::new(); s.len()];
    for c in &s.contacts {
        nb[c.i as usize].push(c.j);
        nb[c.j as usize].push(c.i);
    }
    nb
}

/// The radical tessellation of all spheres (plate spheres included, so that they bound the
/// grains' cells). The bounded axes take the domain's bounds, widened to hold every sphere.
pub fn tessellation(s: &Snapshot, filters: &Filters) -> anyhow::Result<crate::tess::Tessellation> {
    let d = &s.domain;
    let positions: Vec<[f64; 3]> = s.pos.iter().map(|p| d.wrap(*p).to_array()).collect();
    let mut lo = d.lo.to_array();
    let mut hi = d.hi.to_array();
    for k in 0..3 {
        if !d.periodic[k] {
            for (p, r) in s.pos.iter().zip(&s.radius) {
                lo[k] = lo[k].min(p[k] - r);
                hi[k] = hi[k].max(p[k] + r);
            }
        }
    }
    let input = TessInput {
        positions: &positions,
        radii: &s.radius,
        lo,
        hi,
        periodic: d.periodic,
    };
    tessellate(&input, filters).map_err(|e| anyhow::anyhow!("tessellation of step {}: {e}", s.step))
}

/// LFFS and local packing fraction of every flowing grain (0..n_free), from one radical
/// tessellation (NaN for empty cells).
pub fn cell_values(s: &Snapshot) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let n = s.n_free;
    if n == 0 {
        return Ok((vec![], vec![]));
    }
    let t = tessellation(s, &Filters::default())?;
    Ok(t.cells[..n]
        .iter()
        .map(|c| {
            if c.empty {
                (f64::NAN, f64::NAN)
            } else {
                (c.lffs, c.packing_fraction)
            }
        })
        .unzip())
}

/// All per-grain fields of a snapshot.
pub fn grain_fields(s: &Snapshot, opts: &FieldOptions) -> anyhow::Result<GrainFields> {
    let n = s.n_free;
    if n == 0 {
        return Ok(GrainFields::default());
    }
    let slab = Slab::of(s);
    let t = tessellation(s, &opts.filters)?;
    let mut voronoi_nb: Vec<Vec<u32>> = t.cells[..n]
        .iter()
        .map(|c| {
            let mut v = c.neighbours.clone();
            v.sort_unstable();
            v.dedup();
            v
        })
        .collect();
    let fit_nb = match opts.neighbours {
        NeighbourKind::Voronoi => voronoi_nb.clone(),
        NeighbourKind::Contacts => {
            let mut c = contact_neighbours(s);
            c.truncate(n);
            c
        }
    };
    let shear_rate = (0..n).map(|i| local_shear_rate(s, i, &fit_nb[i])).collect();
    let nan_if_empty = |c: &crate::tess::CellStats, v: f64| if c.empty { f64::NAN } else { v };
    let f = GrainFields {
        slab: Some(slab),
        z: (0..n).map(|i| s.pos[i].z - slab.z_lo).collect(),
        vel: s.vel[..n].to_vec(),
        omega: s.omega[..n].to_vec(),
        spin: s.omega[..n].iter().map(|w| w.length()).collect(),
        lffs: t.cells[..n]
            .iter()
            .map(|c| nan_if_empty(c, c.lffs))
            .collect(),
        voronoi: t.cells[..n].iter().map(|c| c.index).collect(),
        phi: t.cells[..n]
            .iter()
            .map(|c| nan_if_empty(c, c.packing_fraction))
            .collect(),
        coordination: grain_coordination(s),
        dek: kinetic_fluctuation(s, &slab, opts.bin_width),
        elastic: grain_elastic_energy(s),
        shear_rate,
        neighbours: std::mem::take(&mut voronoi_nb),
    };
    Ok(f)
}
