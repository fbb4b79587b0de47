//! Validation of a parsed scene: every number against its physical range, table by table (key,
//! range, unit), and the checks that tie tables together. The first problem is reported, naming
//! its key.

use super::{Scene, SceneError, WallKind};

/// The range a value must lie in; every range refuses NaN and infinity.
#[derive(Clone, Copy, Debug)]
enum Range {
    /// `> lo`.
    Above(f64),
    /// `≥ lo`.
    AtLeast(f64),
    /// `(lo, hi)`.
    Open(f64, f64),
    /// `(lo, hi]`.
    OpenClosed(f64, f64),
    /// `[lo, hi]`.
    Closed(f64, f64),
}

impl Range {
    fn holds(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Range::Above(lo) => x > lo,
                Range::AtLeast(lo) => x >= lo,
                Range::Open(lo, hi) => x > lo && x < hi,
                Range::OpenClosed(lo, hi) => x > lo && x <= hi,
                Range::Closed(lo, hi) => x >= lo && x <= hi,
            }
    }

    /// "be > 0", "lie in (0, 1]", … (negative bounds with a true minus sign).
    fn describe(self) -> String {
        let n = |x: f64| {
            if x < 0.0 {
                format!("−{}", -x)
            } else {
                format!("{x}")
            }
        };
        match self {
            Range::Above(lo) => format!("be > {}", n(lo)),
            Range::AtLeast(lo) => format!("be ≥ {}", n(lo)),
            Range::Open(lo, hi) => format!("lie in ({}, {})", n(lo), n(hi)),
            Range::OpenClosed(lo, hi) => format!("lie in ({}, {}]", n(lo), n(hi)),
            Range::Closed(lo, hi) => format!("lie in [{}, {}]", n(lo), n(hi)),
        }
    }
}

const POSITIVE: Range = Range::Above(0.0);
const NON_NEGATIVE: Range = Range::AtLeast(0.0);
const UNIT_SHARE: Range = Range::OpenClosed(0.0, 1.0);

/// One row of a table: the key, its value (`None`: not given, nothing to check), the range and
/// the unit or note printed after the range.
type Rule<'a> = (&'a str, Option<f64>, Range, &'a str);

impl Scene {
    /// Checks every value against its physical range.
    pub fn validate(&self, file: &str) -> Result<(), SceneError> {
        let bad = |key: &str, reason: String| -> Result<(), SceneError> {
            Err(SceneError::Invalid {
                file: file.to_string(),
                key: key.to_string(),
                reason,
            })
        };
        let check = |rules: &[Rule]| -> Result<(), SceneError> {
            for &(key, value, range, unit) in rules {
                if let Some(v) = value
                    && !range.holds(v)
                {
                    let sep = if unit.is_empty() { "" } else { " " };
                    return bad(
                        key,
                        format!("must {}{sep}{unit}, got {v}", range.describe()),
                    );
                }
            }
            Ok(())
        };
        let m = &self.material;
        check(&[
            ("material.density", Some(m.density), POSITIVE, "kg/m³"),
            (
                "material.youngs_modulus",
                Some(m.youngs_modulus),
                POSITIVE,
                "Pa",
            ),
            (
                "material.poisson_ratio",
                Some(m.poisson_ratio),
                Range::Open(-1.0, 0.5),
                "",
            ),
            ("material.restitution", Some(m.restitution), UNIT_SHARE, ""),
            (
                "material.tangential_restitution",
                m.tangential_restitution,
                UNIT_SHARE,
                "",
            ),
            ("material.friction", Some(m.friction), NON_NEGATIVE, ""),
        ])?;
        if m.rolling_friction != 0.0 {
            return bad(
                "material.rolling_friction",
                "rolling resistance is not modelled yet (the seed has none); only 0 is accepted"
                    .into(),
            );
        }
        let d = &self.domain;
        for k in 0..3 {
            if !POSITIVE.holds(d.size[k]) {
                return bad(
                    "domain.size",
                    format!("every edge must be > 0 m, got {:?}", d.size),
                );
            }
            if !d.origin[k].is_finite() || !d.gravity[k].is_finite() {
                return bad("domain", "origin and gravity must be finite".into());
            }
        }
        check(&[(
            "domain.skin",
            Some(d.skin),
            UNIT_SHARE,
            "(share of the smallest diameter)",
        )])?;
        let g = &self.grains;
        if g.generate.is_none() && g.list.is_empty() {
            return bad(
                "grains",
                "give either [grains.generate] or at least one [[grains.list]] entry".into(),
            );
        }
        if let Some(gen_) = &g.generate {
            if gen_.count == 0 {
                return bad("grains.generate.count", "must be ≥ 1".into());
            }
            check(&[
                (
                    "grains.generate.diameter",
                    Some(gen_.diameter),
                    POSITIVE,
                    "m",
                ),
                (
                    "grains.generate.size_ratio",
                    Some(gen_.size_ratio),
                    Range::AtLeast(1.0),
                    "(large/small)",
                ),
                (
                    "grains.generate.small_fraction",
                    Some(gen_.small_fraction),
                    Range::Closed(0.0, 1.0),
                    "",
                ),
                ("grains.generate.speed", Some(gen_.speed), NON_NEGATIVE, ""),
            ])?;
            // Grains cannot hold more than the domain's volume (a mixture of sizes may pack
            // beyond fcc's 0.74, so 1 is the bound); this also keeps an absurd count from
            // reaching the allocator.
            let box_volume: f64 = d.size.iter().product();
            let filled = gen_.solid_volume() / box_volume;
            if filled >= 1.0 {
                return bad(
                    "grains.generate.count",
                    format!(
                        "{} grains hold {filled:.3e} times the domain's volume, so they cannot fit; enlarge domain.size or lower the count",
                        gen_.count
                    ),
                );
            }
        }
        for (k, gr) in g.list.iter().enumerate() {
            check(&[(
                &format!("grains.list[{k}].radius"),
                Some(gr.radius),
                POSITIVE,
                "m",
            )])?;
            if gr
                .position
                .iter()
                .chain(&gr.velocity)
                .chain(&gr.omega)
                .any(|x| !x.is_finite())
            {
                return bad(
                    &format!("grains.list[{k}]"),
                    "position, velocity and omega must be finite".into(),
                );
            }
        }
        // Far from 0, f64 positions are too coarse for contacts: a box at x = 1e20 m has every
        // edge rounded to 0 m.
        let smallest = g
            .list
            .iter()
            .map(|gr| 2.0 * gr.radius)
            .chain(g.generate.as_ref().map(|gen_| 2.0 * gen_.small_radius()))
            .fold(f64::INFINITY, f64::min);
        let coarse = |x: f64| x.abs() * f64::EPSILON > 1e-6 * smallest;
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let (lo, hi) = (d.origin[k], d.origin[k] + d.size[k]);
            let (key, edge, advice) = if coarse(lo) {
                ("domain.origin", lo, "move the origin nearer 0")
            } else if coarse(hi) {
                ("domain.size", hi, "make the box smaller")
            } else {
                continue;
            };
            return bad(
                key,
                format!(
                    "the box's edge at {axis} = {edge:e} m is so far from 0 that positions there are rounded to {:.1e} m, more than a millionth of the smallest diameter ({smallest:.3e} m); {advice}",
                    edge.abs() * f64::EPSILON
                ),
            );
        }
        if let Some(w) = &self.walls {
            if w.kind == WallKind::Rough && (d.periodic[2] || !d.periodic[0] || !d.periodic[1]) {
                return bad("walls.kind", "rough plates need x and y periodic and z bounded (domain.periodic = [true, true, false])".into());
            }
            if w.kind == WallKind::Flat && d.periodic.iter().all(|&p| p) {
                return bad(
                    "walls",
                    "a fully periodic box has no place for walls; remove [walls]".into(),
                );
            }
            check(&[(
                "walls.spacing",
                Some(w.spacing),
                Range::OpenClosed(0.2, 1.0),
                "of the small diameter so no grain passes",
            )])?;
        }
        if let Some(s) = &self.shear {
            if self.walls.as_ref().map(|w| w.kind) != Some(WallKind::Rough) {
                return bad(
                    "shear",
                    "plane shear needs rough walls ([walls] kind = \"rough\")".into(),
                );
            }
            check(&[
                ("shear.pressure", Some(s.pressure), POSITIVE, ""),
                ("shear.servo_gain", Some(s.servo_gain), POSITIVE, ""),
                (
                    "shear.servo_max_speed",
                    Some(s.servo_max_speed),
                    POSITIVE,
                    "",
                ),
                (
                    "shear.compaction_max_speed",
                    Some(s.compaction_max_speed),
                    POSITIVE,
                    "",
                ),
                (
                    "shear.compaction_tolerance",
                    Some(s.compaction_tolerance),
                    POSITIVE,
                    "",
                ),
                (
                    "shear.compaction_window",
                    Some(s.compaction_window),
                    POSITIVE,
                    "",
                ),
                (
                    "shear.compaction_max_time",
                    Some(s.compaction_max_time),
                    POSITIVE,
                    "",
                ),
                ("shear.velocity", Some(s.velocity), NON_NEGATIVE, "m/s"),
                ("shear.strain", Some(s.strain), NON_NEGATIVE, ""),
            ])?;
        } else if self.time.duration.is_none() {
            return bad(
                "time.duration",
                "a scene without [shear] must say how long to run".into(),
            );
        }
        let t = &self.time;
        let c = &self.checks;
        check(&[
            ("time.duration", t.duration, NON_NEGATIVE, "s"),
            (
                "time.rayleigh_fraction",
                t.rayleigh_fraction,
                UNIT_SHARE,
                "",
            ),
            ("time.expected_speed", t.expected_speed, POSITIVE, "m/s"),
            (
                "checks.max_overlap_ratio",
                Some(c.max_overlap_ratio),
                UNIT_SHARE,
                "",
            ),
            (
                "checks.max_energy_factor",
                Some(c.max_energy_factor),
                POSITIVE,
                "",
            ),
            (
                "output.checkpoint_minutes",
                Some(self.output.checkpoint_minutes),
                NON_NEGATIVE,
                "min",
            ),
        ])
    }
}
