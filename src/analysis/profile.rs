//! Profiles along z: grains binned by height above the bottom plate (bins of a set width in
//! mean grain diameters), mean and standard deviation of each field per bin, pooled over the
//! given snapshots.

use super::grain::GrainFields;
use super::stats::{Moments, moments};

/// A per-grain scalar field the profiles, bins and correlations speak of.
#[derive(Clone, Copy)]
pub struct FieldDef {
    pub key: &'static str,
    pub label: &'static str,
    pub unit: &'static str,
    pub get: fn(&GrainFields, usize) -> f64,
}

impl std::fmt::Debug for FieldDef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key)
    }
}

pub const VY: FieldDef = FieldDef {
    key: "v_y",
    label: "v_y",
    unit: "m/s",
    get: |g, k| g.vel[k].y,
};
pub const SPIN: FieldDef = FieldDef {
    key: "spin",
    label: "|ω|",
    unit: "rad/s",
    get: |g, k| g.spin[k],
};
pub const LFFS: FieldDef = FieldDef {
    key: "lffs",
    label: "LFFS",
    unit: "1",
    get: |g, k| g.lffs[k],
};
pub const PHI: FieldDef = FieldDef {
    key: "phi",
    label: "φ_local",
    unit: "1",
    get: |g, k| g.phi[k],
};
pub const DEK: FieldDef = FieldDef {
    key: "dek",
    label: "δE_k",
    unit: "J",
    get: |g, k| g.dek[k],
};
pub const ELASTIC: FieldDef = FieldDef {
    key: "elastic",
    label: "E_el",
    unit: "J",
    get: |g, k| g.elastic[k],
};
pub const COORD: FieldDef = FieldDef {
    key: "coordination",
    label: "Z",
    unit: "1",
    get: |g, k| g.coordination[k] as f64,
};
pub const SHEAR_RATE: FieldDef = FieldDef {
    key: "shear_rate",
    label: "γ̇_local",
    unit: "1/s",
    get: |g, k| g.shear_rate[k],
};

/// The profile fields, in output order.
pub const PROFILE_FIELDS: [FieldDef; 8] = [VY, SPIN, LFFS, PHI, DEK, ELASTIC, COORD, SHEAR_RATE];

#[derive(Clone, Debug, Default)]
pub struct Profile {
    /// Bin width, mean grain diameters.
    pub width: f64,
    /// Bin centres, mean grain diameters above the bottom plate.
    pub z: Vec<f64>,
    /// Grains per bin (all snapshots pooled).
    pub count: Vec<usize>,
    /// Per field (in `PROFILE_FIELDS` order), per bin: moments of the finite values.
    pub fields: Vec<(FieldDef, Vec<Moments>)>,
}

impl Profile {
    pub fn field(&self, key: &str) -> Option<&[Moments]> {
        self.fields
            .iter()
            .find(|(f, _)| f.key == key)
            .map(|(_, m)| m.as_slice())
    }

    /// Bin means of a field.
    pub fn means(&self, key: &str) -> Vec<f64> {
        self.field(key)
            .map(|m| m.iter().map(|m| m.mean).collect())
            .unwrap_or_default()
    }
}

/// Bin of each grain of `g` (None for grains outside the slab or without a slab).
fn grain_bins(g: &GrainFields, width: f64) -> Vec<Option<usize>> {
    let Some(slab) = g.slab else {
        return vec![None; g.len()];
    };
    let w = width * slab.d_mean;
    (0..g.len())
        .map(|k| {
            let b = g.z[k] / w;
            (b >= 0.0 && b.is_finite()).then(|| b.floor() as usize)
        })
        .collect()
}

/// Profiles of `fields` pooled over snapshots.
pub fn profiles(pool: &[&GrainFields], width: f64, fields: &[FieldDef]) -> Profile {
    let bins: Vec<Vec<Option<usize>>> = pool.iter().map(|g| grain_bins(g, width)).collect();
    let nb = bins
        .iter()
        .flat_map(|b| b.iter().flatten())
        .max()
        .map_or(0, |m| m + 1);
    let mut count = vec![0usize; nb];
    for b in bins.iter().flatten().flatten() {
        count[*b] += 1;
    }
    let fields = fields
        .iter()
        .map(|f| {
            let mut vals: Vec<Vec<f64>> = vec![Vec::new(); nb];
            for (g, gb) in pool.iter().zip(&bins) {
                for (k, b) in gb.iter().enumerate() {
                    if let Some(b) = b {
                        let v = (f.get)(g, k);
                        if v.is_finite() {
                            vals[*b].push(v);
                        }
                    }
                }
            }
            (*f, vals.iter().map(|v| moments(v)).collect())
        })
        .collect();
    Profile {
        width,
        z: (0..nb).map(|b| (b as f64 + 0.5) * width).collect(),
        count,
        fields,
    }
}
