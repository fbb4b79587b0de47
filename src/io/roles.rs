//! Which atom types of a foreign dump are wall (plate) spheres and which are grains.
//!
//! A LAMMPS or LIGGGHTS dump says nothing about roles: fivefold's own dumps use type 1 for
//! grains and 2, 3 for the plates, but a common foreign layout is types 1 and 2 flowing and 3
//! the wall. The roles are either given (`--walls TYPES`) or detected by one stated rule
//! ([`RoleRule::Layers`]); the decision is returned as a value with a one-line description,
//! so that no type is ever dropped silently. Species come from the radii, not the types.

use super::dump::DumpFrame;
use std::collections::BTreeMap;
use std::fmt;

/// How the roles were decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoleRule {
    /// The user named the wall types.
    Given,
    /// Detected: a type is a wall when every one of its atoms lies in a thin layer at a bounded
    /// z face (within two of the largest diameters of the lowest or highest sphere surface)
    /// and, when the dump has velocities, the atoms of each such layer move rigidly (one
    /// common velocity).
    Layers,
    /// The z axis is periodic: no faces, every type is a grain type.
    NoFaces,
}

impl RoleRule {
    pub fn describe(self) -> &'static str {
        match self {
            RoleRule::Given => "given by --walls",
            RoleRule::Layers => {
                "detected: wall = every atom in a thin layer at a bounded z face, each layer moving rigidly"
            }
            RoleRule::NoFaces => "detected: z is periodic, so no type can be a wall",
        }
    }
}

/// One grain species: a radius and how many grains of the first frame have it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Species {
    pub radius: f64,
    pub count: usize,
}

/// The decision: wall types, grain types, the rule, and the grain species by radius.
#[derive(Clone, Debug, PartialEq)]
pub struct TypeRoles {
    pub walls: Vec<u32>,
    pub grains: Vec<u32>,
    pub rule: RoleRule,
    /// Atoms of the first frame per type.
    pub counts: BTreeMap<u32, usize>,
    /// Grain species (distinct radii to 6 significant digits), up to [`MAX_SPECIES`]; empty
    /// when the grains are more polydisperse than that.
    pub species: Vec<Species>,
    /// Smallest and largest grain radius.
    pub radius_range: (f64, f64),
}

/// More distinct radii than this count as a polydisperse packing.
pub const MAX_SPECIES: usize = 8;

impl TypeRoles {
    pub fn is_wall(&self, ty: u32) -> bool {
        self.walls.binary_search(&ty).is_ok()
    }

    /// fivefold's own layout, for states that come with their roles (no detection needed).
    pub fn fivefold() -> TypeRoles {
        TypeRoles {
            walls: vec![2, 3],
            grains: vec![1],
            rule: RoleRule::Given,
            counts: BTreeMap::new(),
            species: vec![],
            radius_range: (0.0, 0.0),
        }
    }
}

impl fmt::Display for TypeRoles {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list = |v: &[u32]| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.iter().map(u32::to_string).collect::<Vec<_>>().join(",")
            }
        };
        let atoms = |v: &[u32]| {
            v.iter()
                .map(|t| self.counts.get(t).unwrap_or(&0))
                .sum::<usize>()
        };
        write!(
            f,
            "type roles ({}): walls {} ({} spheres); grains {} ({} spheres",
            self.rule.describe(),
            list(&self.walls),
            atoms(&self.walls),
            list(&self.grains),
            atoms(&self.grains)
        )?;
        if self.species.is_empty() {
            write!(
                f,
                ", polydisperse r {:.4e}–{:.4e} m)",
                self.radius_range.0, self.radius_range.1
            )
        } else {
            let sp: Vec<String> = self
                .species
                .iter()
                .map(|s| format!("{} × r {:.4e} m", s.count, s.radius))
                .collect();
            write!(f, "; species by radius: {})", sp.join(", "))
        }
    }
}

/// Parses `--walls 3` or `--walls 2,3` (type numbers, comma separated).
pub fn parse_types(s: &str) -> Result<Vec<u32>, String> {
    let mut v = Vec::new();
    for tok in s.split(',') {
        let t = tok.trim();
        let ty: u32 = t
            .parse()
            .map_err(|_| format!("`{t}` is not an atom type (a positive integer)"))?;
        if ty == 0 {
            return Err("atom types start at 1".into());
        }
        v.push(ty);
    }
    v.sort_unstable();
    v.dedup();
    Ok(v)
}

/// Decides the roles of the types in `frames` (the first frame decides; every frame must
/// hold the same types). `given` are the wall types named by the user. Errors name the reason.
pub fn decide_roles(frames: &[DumpFrame], given: Option<&[u32]>) -> Result<TypeRoles, String> {
    // An empty frame says nothing about roles: the types come from the first frame with atoms.
    let first = frames
        .iter()
        .find(|f| !f.positions.is_empty())
        .or(frames.first())
        .ok_or("the dump has no frames")?;
    let mut counts = BTreeMap::new();
    for k in 0..first.positions.len() {
        *counts.entry(first.type_of(k)).or_insert(0usize) += 1;
    }
    let (walls, rule) = match given {
        Some(g) => {
            for t in g {
                if !counts.contains_key(t) {
                    let have: Vec<String> = counts.keys().map(u32::to_string).collect();
                    return Err(format!(
                        "--walls names type {t}, but the dump has types {} only",
                        have.join(",")
                    ));
                }
            }
            (g.to_vec(), RoleRule::Given)
        }
        None if first.periodic[2] => (vec![], RoleRule::NoFaces),
        None => (layer_types(frames, &counts), RoleRule::Layers),
    };
    let grains: Vec<u32> = counts
        .keys()
        .copied()
        .filter(|t| !walls.contains(t))
        .collect();
    if grains.is_empty() {
        return Err(format!(
            "every type ({}) would be a wall: no grains left; name the wall types with --walls",
            walls
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(",")
        ));
    }
    let radii: Vec<f64> = (0..first.positions.len())
        .filter(|&k| !walls.contains(&first.type_of(k)))
        .map(|k| first.radii[k])
        .collect();
    let (species, radius_range) = species_of(&radii);
    Ok(TypeRoles {
        walls,
        grains,
        rule,
        counts,
        species,
        radius_range,
    })
}

/// Distinct radii (to 6 significant digits) with their counts, ascending; empty past
/// [`MAX_SPECIES`]. Also the radius range.
pub fn species_of(radii: &[f64]) -> (Vec<Species>, (f64, f64)) {
    let lo = radii.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = radii.iter().copied().fold(0.0, f64::max);
    let mut sorted = radii.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut out: Vec<Species> = Vec::new();
    for r in sorted {
        match out.last_mut() {
            Some(s) if (r - s.radius).abs() <= 1e-6 * s.radius.abs() => s.count += 1,
            _ => {
                if out.len() == MAX_SPECIES {
                    return (vec![], (lo, hi));
                }
                out.push(Species {
                    radius: r,
                    count: 1,
                });
            }
        }
    }
    (out, (lo, hi))
}

/// The types that form thin rigid layers at the bounded z faces (see [`RoleRule::Layers`]).
fn layer_types(frames: &[DumpFrame], counts: &BTreeMap<u32, usize>) -> Vec<u32> {
    let mut walls: Vec<u32> = counts.keys().copied().collect();
    for f in frames.iter().filter(|f| !f.positions.is_empty()) {
        // A frame without face layers has no wall type.
        let Some(faces) = FaceLayers::of(f) else {
            return vec![];
        };
        walls.retain(|&t| is_layer(f, &faces, t));
        if walls.is_empty() {
            break;
        }
    }
    walls
}

/// The face layers of one frame: the lowest and highest sphere surface, and the layer thickness.
struct FaceLayers {
    zlo: f64,
    zhi: f64,
    thick: f64,
}

impl FaceLayers {
    /// `None` for an empty frame (which [`layer_types`] skips) or a packing too thin to have two
    /// layers.
    fn of(f: &DumpFrame) -> Option<FaceLayers> {
        let n = f.positions.len();
        if n == 0 {
            return None;
        }
        let zlo = (0..n)
            .map(|k| f.positions[k][2] - f.radii[k])
            .fold(f64::INFINITY, f64::min);
        let zhi = (0..n)
            .map(|k| f.positions[k][2] + f.radii[k])
            .fold(f64::NEG_INFINITY, f64::max);
        let thick = 4.0 * f.radii.iter().copied().fold(0.0, f64::max);
        // A type spanning the whole height cannot be a layer; neither can a packing thinner
        // than two layers.
        if zhi - zlo <= 2.0 * thick {
            return None;
        }
        Some(FaceLayers { zlo, zhi, thick })
    }
}

/// True when every atom of type `t` in `f` lies within the face layers `l` and each face's
/// atoms of that type share one velocity.
fn is_layer(f: &DumpFrame, l: &FaceLayers, t: u32) -> bool {
    let mut faces: [Vec<usize>; 2] = [vec![], vec![]];
    for k in (0..f.positions.len()).filter(|&k| f.type_of(k) == t) {
        let z = f.positions[k][2];
        if z - f.radii[k] <= l.zlo + l.thick {
            faces[0].push(k);
        } else if z + f.radii[k] >= l.zhi - l.thick {
            faces[1].push(k);
        } else {
            return false;
        }
    }
    let Some(v) = &f.velocities else {
        return true;
    };
    faces.iter().all(|idx| {
        let Some(&k0) = idx.first() else {
            return true;
        };
        let v0 = v[k0];
        let scale = v0.iter().map(|c| c.abs()).fold(0.0, f64::max);
        idx.iter()
            .all(|&k| (0..3).all(|a| (v[k][a] - v0[a]).abs() <= 1e-9 * scale + 1e-12))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Grains of types 1 and 2 between two plates of type `wall` (or 2 and 3).
    fn cell(wall_types: [u32; 2], grain_types: [u32; 2], plate_v: f64) -> DumpFrame {
        let mut f = DumpFrame {
            lo: [0.0; 3],
            hi: [1.0, 1.0, 1.0],
            periodic: [true, true, false],
            ..DumpFrame::default()
        };
        let mut push = |ty: u32, p: [f64; 3], r: f64, v: [f64; 3]| {
            f.ids.push(f.ids.len() as u64 + 1);
            f.types.push(ty);
            f.positions.push(p);
            f.radii.push(r);
            f.velocities.get_or_insert_with(Vec::new).push(v);
        };
        for i in 0..10 {
            let x = 0.1 * i as f64;
            push(wall_types[0], [x, 0.5, 0.02], 0.02, [0.0; 3]);
            push(wall_types[1], [x, 0.5, 0.98], 0.02, [0.0, plate_v, -0.01]);
        }
        for i in 0..40 {
            let s = i as f64;
            let ty = grain_types[i % 2];
            let r = if i % 2 == 0 { 0.02 } else { 0.026 };
            push(
                ty,
                [0.02 * s, 0.3, 0.1 + 0.02 * s],
                r,
                [0.01 * (s * 0.7).sin(), 0.1 * s, 0.0],
            );
        }
        f
    }

    #[test]
    fn fivefold_layout_is_detected() {
        let f = cell([2, 3], [1, 1], 1.0);
        let r = decide_roles(&[f], None).unwrap();
        assert_eq!(r.walls, [2, 3]);
        assert_eq!(r.grains, [1]);
        assert_eq!(r.rule, RoleRule::Layers);
        assert_eq!(r.species.len(), 2);
        assert_eq!(r.species[0].count + r.species[1].count, 40);
    }

    #[test]
    fn two_flowing_species_and_one_wall_type() {
        let f = cell([3, 3], [1, 2], 1.0);
        let r = decide_roles(std::slice::from_ref(&f), None).unwrap();
        assert_eq!(r.walls, [3]);
        assert_eq!(r.grains, [1, 2]);
        let line = r.to_string();
        assert!(line.contains("walls 3 (20 spheres)"), "{line}");
        assert!(line.contains("grains 1,2 (40 spheres"), "{line}");
        // Given roles win, and a missing type is refused.
        let g = decide_roles(std::slice::from_ref(&f), Some(&[3])).unwrap();
        assert_eq!((g.walls.clone(), g.rule), (vec![3], RoleRule::Given));
        let e = decide_roles(std::slice::from_ref(&f), Some(&[4])).unwrap_err();
        assert!(e.contains("type 4"), "{e}");
        let e = decide_roles(&[f], Some(&[1, 2, 3])).unwrap_err();
        assert!(e.contains("no grains"), "{e}");
    }

    /// A frame with no atoms (LAMMPS writes one for an empty group) changes no role, first or
    /// among others.
    #[test]
    fn an_empty_frame_changes_no_role() {
        let f = cell([2, 3], [1, 1], 1.0);
        let empty = DumpFrame {
            timestep: 5,
            ..DumpFrame::default()
        };
        for frames in [
            vec![f.clone(), empty.clone(), f.clone()],
            vec![empty.clone(), f.clone()],
        ] {
            let r = decide_roles(&frames, None).unwrap();
            assert_eq!(
                (r.walls.clone(), r.grains.clone()),
                (vec![2, 3], vec![1]),
                "{r}"
            );
            assert_eq!(r.species[0].count + r.species[1].count, 40);
        }
    }

    #[test]
    fn a_layer_that_does_not_move_rigidly_is_a_grain_type() {
        let mut f = cell([3, 3], [1, 2], 1.0);
        // One top-plate sphere moves differently: the top layer is no rigid plate.
        let k = f.types.iter().position(|&t| t == 3).unwrap() + 1;
        f.velocities.as_mut().unwrap()[k][0] = 0.3;
        let r = decide_roles(&[f], None).unwrap();
        assert!(r.walls.is_empty(), "{r}");
        assert_eq!(r.grains, [1, 2, 3]);
    }

    #[test]
    fn periodic_z_has_no_walls_and_types_parse() {
        let mut f = cell([2, 3], [1, 1], 1.0);
        f.periodic[2] = true;
        let r = decide_roles(&[f], None).unwrap();
        assert_eq!(r.rule, RoleRule::NoFaces);
        assert_eq!(r.grains, [1, 2, 3]);
        assert_eq!(parse_types("3, 2,3").unwrap(), [2, 3]);
        assert!(parse_types("0").is_err());
        assert!(parse_types("a").unwrap_err().contains("`a`"));
    }

    #[test]
    fn many_radii_are_polydisperse() {
        let radii: Vec<f64> = (0..20).map(|k| 1.0 + 0.01 * k as f64).collect();
        let (sp, (lo, hi)) = species_of(&radii);
        assert!(sp.is_empty());
        assert_eq!((lo, hi), (1.0, 1.19));
    }
}
