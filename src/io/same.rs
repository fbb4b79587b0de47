//! Whether two inputs of one step hold the same spheres: the test that tells a repeated step
//! (a restart's appended frame, MPI's unsorted atom order, a dump beside its full-precision
//! snapshot) from two different states of that step.

use crate::dem::Domain;
use glam::DVec3;

/// The spheres of one step as one input gives them.
#[derive(Clone, Copy, Debug)]
pub struct Spheres<'a> {
    pub ids: &'a [u64],
    pub pos: &'a [DVec3],
    pub radii: &'a [f64],
    /// Each sphere's kind (a dump's atom type), compared exactly where both inputs give it.
    pub kinds: Option<&'a [u32]>,
}

/// What differs first between two inputs of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    /// The sphere it concerns, by the inputs' id; `None` when it concerns no single sphere.
    pub id: Option<u64>,
    /// What differs, worded to follow the sphere's name ("lies 2.0e-4 m from …").
    pub what: String,
}

impl Difference {
    fn all(what: impl Into<String>) -> Self {
        Difference {
            id: None,
            what: what.into(),
        }
    }
    fn of(id: u64, what: impl Into<String>) -> Self {
        Difference {
            id: Some(id),
            what: what.into(),
        }
    }
}

/// How precisely two inputs of one step may give one value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// One input may be six-digit text (LAMMPS's `%g`) and the other full precision: a value
    /// may also differ by 1e-5 of itself, which `%g` rounds it by at most (5e-6).
    SixDigits,
    /// Both were written by one program at one precision (frames of one dump): only the
    /// absolute share of the mean diameter, which stays small far from 0.
    OneWriter,
}

impl Precision {
    fn relative(self) -> f64 {
        match self {
            Precision::SixDigits => 1e-5,
            Precision::OneWriter => 0.0,
        }
    }
}

/// The share of the first input's mean sphere diameter that two places of one sphere may
/// differ by; two different runs at one step differ far more.
const PLACE_TOL_DIAMETERS: f64 = 1e-3;
/// Radii may differ by this share of themselves.
const RADIUS_TOL: f64 = 1e-5;

/// How two inputs found the same agree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Agreement {
    /// Every value the same, bit for bit.
    pub bitwise: bool,
    /// The spheres in the same order.
    pub same_order: bool,
}

/// Whether `a` and `b` hold the same spheres at the same places, matched by id in any order:
/// every id in both, each centre coordinate within 1e-3 of `a`'s mean diameter (and, at
/// [`Precision::SixDigits`], within 1e-5 of its value where that is more; by minimum image in
/// `domain`), radii within 1e-5 of each other, and the same kind where both give kinds. Values
/// that are not finite match only themselves, bit for bit.
pub fn same_spheres(
    domain: &Domain,
    a: Spheres<'_>,
    b: Spheres<'_>,
    precision: Precision,
) -> Result<Agreement, Difference> {
    for s in [a, b] {
        let n = s.ids.len();
        if s.pos.len() != n || s.radii.len() != n || s.kinds.is_some_and(|k| k.len() != n) {
            return Err(Difference::all(
                "an input gives its ids, places, radii or kinds in different numbers",
            ));
        }
    }
    if a.ids.len() != b.ids.len() {
        return Err(Difference::all(format!(
            "{} spheres against {}",
            a.ids.len(),
            b.ids.len()
        )));
    }
    let abs_tol = place_tolerance(a.radii);
    let at: std::collections::HashMap<u64, usize> =
        a.ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    if at.len() != a.ids.len() {
        return Err(Difference::all(
            "an id is repeated, so spheres cannot be matched",
        ));
    }
    let mut agreement = Agreement {
        bitwise: true,
        same_order: true,
    };
    let same_bits = |x: f64, y: f64| x.to_bits() == y.to_bits();
    // each of `a`'s spheres is matched once, so an id that `b` repeats is found
    let mut matched = vec![false; a.ids.len()];
    for (kb, &id) in b.ids.iter().enumerate() {
        let Some(&ka) = at.get(&id) else {
            return Err(Difference::of(id, "is not in the first"));
        };
        if std::mem::replace(&mut matched[ka], true) {
            return Err(Difference::of(id, "is repeated in the second"));
        }
        agreement.same_order &= ka == kb;
        let (pa, pb) = (a.pos[ka], b.pos[kb]);
        let delta = domain.delta(pa, pb);
        let placed = (0..3).all(|k| {
            let tol = abs_tol.max(precision.relative() * pa[k].abs().max(pb[k].abs()));
            close(pa[k], pb[k], delta[k], tol)
        });
        if !placed {
            let what = if delta.is_finite() {
                format!("lies {:.3e} m from its place in the other", delta.length())
            } else {
                "has a coordinate that is not finite, or too large to compare, in one of them"
                    .into()
            };
            return Err(Difference::of(id, what));
        }
        let (ra, rb) = (a.radii[ka], b.radii[kb]);
        if !close(ra, rb, ra - rb, RADIUS_TOL * ra.abs()) {
            return Err(Difference::of(
                id,
                format!("has radius {ra:e} m against {rb:e} m"),
            ));
        }
        let kind = |kinds: Option<&[u32]>, k: usize| kinds.and_then(|t| t.get(k).copied());
        if let (Some(ta), Some(tb)) = (kind(a.kinds, ka), kind(b.kinds, kb))
            && ta != tb
        {
            return Err(Difference::of(id, format!("has type {ta} against {tb}")));
        }
        agreement.bitwise &= (0..3).all(|k| same_bits(pa[k], pb[k])) && same_bits(ra, rb);
    }
    Ok(agreement)
}

/// Whether two boxes are the same: the same periodic axes and each bound within the place
/// tolerance of [`same_spheres`] for spheres of `radii` at `precision`.
pub fn same_box(
    a: &Domain,
    b: &Domain,
    radii: &[f64],
    precision: Precision,
) -> Result<(), Difference> {
    const AXES: [&str; 3] = ["x", "y", "z"];
    let abs_tol = place_tolerance(radii);
    for (k, axis) in AXES.iter().enumerate() {
        if a.periodic[k] != b.periodic[k] {
            return Err(Difference::all(format!(
                "the box is periodic in {axis} in one only"
            )));
        }
        for (side, x, y) in [("low", a.lo[k], b.lo[k]), ("high", a.hi[k], b.hi[k])] {
            let tol = abs_tol.max(precision.relative() * x.abs().max(y.abs()));
            if !close(x, y, x - y, tol) {
                return Err(Difference::all(format!(
                    "the box's {side} {axis} bound is {x} m against {y} m"
                )));
            }
        }
    }
    Ok(())
}

/// 1e-3 mean diameters of `radii` (0 when there are none or their mean is not finite).
fn place_tolerance(radii: &[f64]) -> f64 {
    if radii.is_empty() {
        return 0.0;
    }
    let d_mean = 2.0 * radii.iter().sum::<f64>() / radii.len() as f64;
    if d_mean.is_finite() {
        PLACE_TOL_DIAMETERS * d_mean
    } else {
        0.0
    }
}

/// `x` and `y` (differing by `d`) agree: bit for bit, or both finite and within `tol`.
fn close(x: f64, y: f64, d: f64, tol: f64) -> bool {
    x.to_bits() == y.to_bits() || (x.is_finite() && y.is_finite() && d.abs() <= tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn domain() -> Domain {
        Domain {
            lo: DVec3::ZERO,
            hi: DVec3::splat(1.0),
            periodic: [true, true, false],
        }
    }

    const IDS: [u64; 3] = [1, 2, 3];
    const RADII: [f64; 3] = [0.01, 0.01, 0.012];
    const TYPES: [u32; 3] = [1, 1, 2];

    fn places() -> [DVec3; 3] {
        [
            DVec3::new(0.2, 0.5, 0.5),
            DVec3::new(0.7, 0.5, 0.5),
            DVec3::new(0.999_999, 0.5, 0.3),
        ]
    }

    fn spheres<'a>(ids: &'a [u64], pos: &'a [DVec3], radii: &'a [f64]) -> Spheres<'a> {
        Spheres {
            ids,
            pos,
            radii,
            kinds: Some(&TYPES),
        }
    }

    const SIX: Precision = Precision::SixDigits;
    const ONE: Precision = Precision::OneWriter;

    #[test]
    fn the_same_spheres_in_another_order_agree_and_say_how() {
        let p = places();
        let a = spheres(&IDS, &p, &RADII);
        let exact = Agreement {
            bitwise: true,
            same_order: true,
        };
        assert_eq!(same_spheres(&domain(), a, a, ONE), Ok(exact));
        // reversed, one coordinate a little off, and one across the periodic x bound
        let q = [
            DVec3::new(0.000_000_5, 0.5, 0.3),
            p[1],
            DVec3::new(0.200_000_4, 0.5, 0.5),
        ];
        let ids_b = [3, 2, 1];
        let radii_b = [0.012, 0.01, 0.01];
        let b = Spheres {
            kinds: Some(&[2, 1, 1]),
            ..spheres(&ids_b, &q, &radii_b)
        };
        let loose = Agreement {
            bitwise: false,
            same_order: false,
        };
        assert_eq!(same_spheres(&domain(), a, b, ONE), Ok(loose));
        let reversed = [p[2], p[1], p[0]];
        let c = Spheres {
            kinds: Some(&[2, 1, 1]),
            ..spheres(&ids_b, &reversed, &radii_b)
        };
        assert_eq!(
            same_spheres(&domain(), a, c, ONE),
            Ok(Agreement {
                bitwise: true,
                same_order: false
            })
        );
    }

    #[test]
    fn six_digit_rounding_far_from_0_passes_only_at_six_digits() {
        // at x = 1000 m, %g's six digits round by up to 5e-3 m, far beyond 1e-3 diameters
        let d = Domain {
            lo: DVec3::splat(999.0),
            hi: DVec3::splat(1001.0),
            periodic: [false; 3],
        };
        let (full, text) = (
            [DVec3::new(1000.5039, 1000.0, 1000.0)],
            [DVec3::new(1000.5, 1000.0, 1000.0)],
        );
        let one = [0.01];
        let (a, b) = (
            spheres(&IDS[..1], &full, &one),
            spheres(&IDS[..1], &text, &one),
        );
        let (a, b) = (Spheres { kinds: None, ..a }, Spheres { kinds: None, ..b });
        assert!(same_spheres(&d, a, b, SIX).is_ok());
        let e = same_spheres(&d, a, b, ONE).unwrap_err();
        assert_eq!(
            e,
            Difference::of(1, "lies 3.900e-3 m from its place in the other")
        );
        // a box bound likewise
        let mut taller = d;
        taller.hi.z = 1001.004;
        assert_eq!(same_box(&d, &taller, &one, SIX), Ok(()));
        let e = same_box(&d, &taller, &one, ONE).unwrap_err();
        assert_eq!(
            e.what,
            "the box's high z bound is 1001 m against 1001.004 m"
        );
    }

    #[test]
    fn a_moved_sphere_a_changed_radius_or_type_and_a_missing_id_are_named() {
        let p = places();
        let a = spheres(&IDS, &p, &RADII);
        let mut moved = p;
        // 1e-3 mean diameters is 2.13e-5 m here: 3e-5 m is beyond it
        moved[1].x += 3e-5;
        let e = same_spheres(&domain(), a, spheres(&IDS, &moved, &RADII), SIX).unwrap_err();
        assert_eq!(
            e,
            Difference::of(2, "lies 3.000e-5 m from its place in the other")
        );
        let radii = [0.01, 0.010_001, 0.012];
        let e = same_spheres(&domain(), a, spheres(&IDS, &p, &radii), SIX).unwrap_err();
        assert_eq!(
            e,
            Difference::of(2, "has radius 1e-2 m against 1.0001e-2 m")
        );
        let typed = Spheres {
            kinds: Some(&[1, 1, 1]),
            ..a
        };
        let e = same_spheres(&domain(), a, typed, SIX).unwrap_err();
        assert_eq!(e, Difference::of(3, "has type 2 against 1"));
        // without kinds on one side, types are not compared
        let untyped = Spheres { kinds: None, ..a };
        assert!(same_spheres(&domain(), a, untyped, SIX).is_ok());
        let other_ids = [1, 2, 4];
        let e = same_spheres(&domain(), a, spheres(&other_ids, &p, &RADII), SIX).unwrap_err();
        assert_eq!(e, Difference::of(4, "is not in the first"));
        let two = Spheres {
            kinds: None,
            ..spheres(&IDS[..2], &p[..2], &RADII[..2])
        };
        let e = same_spheres(&domain(), a, two, SIX).unwrap_err();
        assert_eq!(e, Difference::all("3 spheres against 2"));
        let twice = [1, 1, 3];
        let e = same_spheres(&domain(), spheres(&twice, &p, &RADII), a, SIX).unwrap_err();
        assert_eq!(e.id, None);
        let e = same_spheres(&domain(), a, spheres(&twice, &p, &RADII), SIX).unwrap_err();
        assert_eq!(e, Difference::of(1, "is repeated in the second"));
        // inconsistent inputs are refused, not indexed past their end
        let short = spheres(&IDS, &p[..2], &RADII);
        let e = same_spheres(&domain(), a, short, SIX).unwrap_err();
        assert_eq!(e.id, None);
        assert!(e.what.contains("different numbers"), "{e:?}");
    }

    #[test]
    fn values_that_are_not_finite_match_only_themselves() {
        let p = places();
        let a = spheres(&IDS, &p, &RADII);
        let mut far = p;
        far[0].z = f64::INFINITY;
        let b = spheres(&IDS, &far, &RADII);
        let e = same_spheres(&domain(), a, b, SIX).unwrap_err();
        assert_eq!(
            e,
            Difference::of(
                1,
                "has a coordinate that is not finite, or too large to compare, in one of them"
            )
        );
        assert!(same_spheres(&domain(), b, a, SIX).is_err());
        assert!(same_spheres(&domain(), b, b, SIX).is_ok());
        let mut nan = p;
        nan[0].z = f64::NAN;
        let c = spheres(&IDS, &nan, &RADII);
        assert!(same_spheres(&domain(), c, c, SIX).is_ok());
        assert!(same_spheres(&domain(), c, a, SIX).is_err());
    }

    #[test]
    fn boxes_agree_within_the_place_tolerance_and_name_what_differs() {
        let a = domain();
        let mut b = a;
        b.hi.z += 1e-5;
        assert_eq!(same_box(&a, &b, &RADII, ONE), Ok(()));
        b.hi.z += 1e-4;
        let e = same_box(&a, &b, &RADII, ONE).unwrap_err();
        assert!(
            e.what
                .starts_with("the box's high z bound is 1 m against 1.0001"),
            "{e:?}"
        );
        let mut low = a;
        low.lo.y = -1e-3;
        let e = same_box(&a, &low, &RADII, SIX).unwrap_err();
        assert_eq!(e.what, "the box's low y bound is 0 m against -0.001 m");
        let mut c = a;
        c.periodic[2] = true;
        assert_eq!(
            same_box(&a, &c, &RADII, SIX),
            Err(Difference::all("the box is periodic in z in one only"))
        );
    }
}
