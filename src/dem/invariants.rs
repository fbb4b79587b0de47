//! What every state the engine leaves after a step satisfies, checked before a loaded state (a
//! checkpoint, a cached benchmark world) takes its first step: counts and indices in range,
//! finite values, spheres where the last neighbour build and the displacement test put them,
//! the neighbour list exactly the one its reference positions give, springs only on touching
//! listed pairs. A state that passes can be stepped without a panic.
// `!(a > b)` on purpose: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

use super::material::{sphere_inertia, sphere_mass};
use super::neighbor::NeighborList;
use super::world::{Body, World};
use glam::DVec3;

/// Spheres a neighbour list can index (the list packs the image code above 27 bits).
pub const MAX_SPHERES: usize = 1 << 27;

/// Why a state is not one the engine could have produced.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InvalidState {
    #[error("{what} has {got} entries, expected {expected}")]
    Count {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("{what} of sphere {index}: {reason}")]
    Sphere {
        what: &'static str,
        index: usize,
        reason: String,
    },
    #[error("{what} = {value}: {reason}")]
    Value {
        what: String,
        value: String,
        reason: &'static str,
    },
    #[error("{0}")]
    Inconsistent(String),
}

fn value(what: impl Into<String>, v: impl std::fmt::Debug, reason: &'static str) -> InvalidState {
    InvalidState::Value {
        what: what.into(),
        value: format!("{v:?}"),
        reason,
    }
}

fn count(what: &'static str, got: usize, expected: usize) -> Result<(), InvalidState> {
    if got == expected {
        Ok(())
    } else {
        Err(InvalidState::Count {
            what,
            got,
            expected,
        })
    }
}

fn sphere(what: &'static str, index: usize, reason: impl Into<String>) -> InvalidState {
    InvalidState::Sphere {
        what,
        index,
        reason: reason.into(),
    }
}

fn positive(what: &str, x: f64) -> Result<(), InvalidState> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(value(what, x, "must be finite and > 0"))
    }
}

fn finite(what: &str, x: f64) -> Result<(), InvalidState> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(value(what, x, "must be finite"))
    }
}

fn finite3(what: &str, v: DVec3) -> Result<(), InvalidState> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(value(what, v, "must be finite"))
    }
}

fn unit_sign(what: &str, x: f64) -> Result<(), InvalidState> {
    if x == 1.0 || x == -1.0 {
        Ok(())
    } else {
        Err(value(what, x, "must be +1 or −1"))
    }
}

impl World {
    /// Checks every invariant of a state left by [`World::prepare`] or [`World::step`].
    pub fn check_invariants(&self) -> Result<(), InvalidState> {
        self.check_scalars()?;
        self.check_spheres()?;
        self.check_plates_and_planes()?;
        self.check_neighbors()?;
        self.check_motion()?;
        self.check_springs()
    }

    fn check_scalars(&self) -> Result<(), InvalidState> {
        let m = &self.material;
        positive("material.density", m.density)?;
        positive("material.youngs_modulus", m.youngs_modulus)?;
        if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
            return Err(value(
                "material.poisson_ratio",
                m.poisson_ratio,
                "must lie in (−1, 0.5)",
            ));
        }
        for (what, e) in [
            ("material.restitution", m.restitution),
            ("material.tangential_restitution", m.tangential_restitution),
        ] {
            if !(e > 0.0 && e <= 1.0) {
                return Err(value(what, e, "must lie in (0, 1]"));
            }
        }
        if !(m.friction >= 0.0 && m.friction.is_finite()) {
            return Err(value("material.friction", m.friction, "must be ≥ 0"));
        }
        if self.tangential != (m.friction > 0.0) {
            return Err(InvalidState::Inconsistent(format!(
                "tangential springs are {} but the friction is {}",
                if self.tangential { "on" } else { "off" },
                m.friction
            )));
        }
        if self.tangential && !self.rotation {
            return Err(InvalidState::Inconsistent(
                "friction without integrated rotation".into(),
            ));
        }
        let d = &self.domain;
        finite3("domain.lo", d.lo)?;
        finite3("domain.hi", d.hi)?;
        if !(d.hi.cmpgt(d.lo).all()) {
            return Err(value(
                "domain",
                (d.lo, d.hi),
                "every edge must be longer than 0",
            ));
        }
        positive("dt", self.dt)?;
        finite3("gravity", self.gravity)?;
        if !(self.rayleigh_time > 0.0) || self.dt > self.rayleigh_time {
            return Err(value(
                "rayleigh_time",
                self.rayleigh_time,
                "must be > 0 and at least the time step",
            ));
        }
        if !(self.time.is_finite() && self.time >= 0.0) {
            return Err(value("time", self.time, "must be finite and ≥ 0"));
        }
        // time is dt added step times: the sum's rounding stays far below a millionth.
        let expected = self.step as f64 * self.dt;
        if (self.time - expected).abs() > 1e-6 * expected.max(self.dt) {
            return Err(InvalidState::Inconsistent(format!(
                "time {} s does not match step {} × dt {} s",
                self.time, self.step, self.dt
            )));
        }
        let l = &self.limits;
        if !(l.max_overlap_ratio > 0.0 && l.max_overlap_ratio <= 1.0) {
            return Err(value(
                "limits.max_overlap_ratio",
                l.max_overlap_ratio,
                "must lie in (0, 1]",
            ));
        }
        positive("limits.max_energy_factor", l.max_energy_factor)?;
        if !(l.reference_energy > 0.0) {
            return Err(value(
                "limits.reference_energy",
                l.reference_energy,
                "must be > 0",
            ));
        }
        if l.check_interval == 0 {
            return Err(value("limits.check_interval", 0, "must be ≥ 1"));
        }
        positive("neighbour skin", self.nlist.skin)
    }

    fn check_spheres(&self) -> Result<(), InvalidState> {
        let n = self.pos.len();
        if n >= MAX_SPHERES {
            return Err(value("spheres", n, "more than a neighbour list can index"));
        }
        if self.n_free > n {
            return Err(value("n_free", self.n_free, "exceeds the sphere count"));
        }
        count("id", self.id.len(), n)?;
        count("vel", self.vel.len(), n)?;
        count("omega", self.omega.len(), n)?;
        count("force", self.force.len(), n)?;
        count("torque", self.torque.len(), n)?;
        count("radius", self.radius.len(), n)?;
        count("mass", self.mass.len(), n)?;
        count("inv_mass", self.inv_mass.len(), n)?;
        count("inv_inertia", self.inv_inertia.len(), n)?;
        count("body", self.body.len(), n)?;
        // Grains keep ids 0..n_free in some order; plate spheres keep their place.
        let mut seen = vec![false; self.n_free];
        for (i, &id) in self.id.iter().enumerate() {
            let id = id as usize;
            if i < self.n_free {
                if id >= self.n_free || std::mem::replace(&mut seen[id], true) {
                    return Err(sphere("id", i, format!("{id} repeated or out of range")));
                }
            } else if id != i {
                return Err(sphere(
                    "id",
                    i,
                    format!("{id}: a plate sphere keeps its index"),
                ));
            }
        }
        let m = &self.material;
        for i in 0..n {
            for (what, v) in [
                ("position", self.pos[i]),
                ("velocity", self.vel[i]),
                ("angular velocity", self.omega[i]),
                ("force", self.force[i]),
                ("torque", self.torque[i]),
            ] {
                if !v.is_finite() {
                    return Err(sphere(what, i, format!("{v} is not finite")));
                }
            }
            let r = self.radius[i];
            if !(r.is_finite() && r > 0.0) {
                return Err(sphere("radius", i, format!("{r} must be finite and > 0")));
            }
            let (mass, inv_mass, inv_inertia) = if i < self.n_free {
                if self.body[i] != Body::Free {
                    return Err(sphere("body", i, "a grain must be free"));
                }
                let mass = sphere_mass(r, m);
                if !(mass.is_finite() && mass > 0.0) {
                    return Err(sphere(
                        "mass",
                        i,
                        format!("radius {r:e} gives no finite mass"),
                    ));
                }
                (mass, 1.0 / mass, 1.0 / sphere_inertia(r, m))
            } else {
                if self.omega[i] != DVec3::ZERO {
                    return Err(sphere(
                        "angular velocity",
                        i,
                        "a plate sphere does not spin",
                    ));
                }
                (f64::INFINITY, 0.0, 0.0)
            };
            // Bitwise: these are computed from the radius by the same functions.
            for (what, got, want) in [
                ("mass", self.mass[i], mass),
                ("inverse mass", self.inv_mass[i], inv_mass),
                ("inverse inertia", self.inv_inertia[i], inv_inertia),
            ] {
                if got.to_bits() != want.to_bits() {
                    return Err(sphere(
                        what,
                        i,
                        format!("{got:e} does not follow from radius {r:e} ({want:e})"),
                    ));
                }
            }
        }
        Ok(())
    }

    fn check_plates_and_planes(&self) -> Result<(), InvalidState> {
        if self.plates.len() > u8::MAX as usize + 1 {
            return Err(value("plates", self.plates.len(), "too many"));
        }
        let mut first = self.n_free;
        let scale = self.domain.length().max_element();
        for (k, p) in self.plates.iter().enumerate() {
            let name = |f: &str| format!("plate {k} {f}");
            if p.first != first {
                return Err(value(
                    name("first"),
                    p.first,
                    "plates follow the grains in order",
                ));
            }
            count("plate offsets", p.offsets.len(), p.count)?;
            let end = first
                .checked_add(p.count)
                .filter(|&e| e <= self.pos.len())
                .ok_or_else(|| value(name("count"), p.count, "runs past the last sphere"))?;
            finite3(&name("origin"), p.origin)?;
            finite3(&name("velocity"), p.velocity)?;
            unit_sign(&name("facing"), p.facing)?;
            let mut total = DVec3::ZERO;
            // Rebuilds put each sphere at wrap(origin + offset); both then move by the same
            // steps, so only rounding separates them.
            let tol = 1e-8 * scale.max(p.origin.abs().max_element());
            for (s, off) in (first..end).zip(&p.offsets) {
                finite3(&name("offset"), *off)?;
                if self.body[s] != Body::Plate(k as u8) {
                    return Err(sphere("body", s, format!("must belong to plate {k}")));
                }
                let at = self.domain.wrap(p.origin + *off);
                if self.domain.delta(at, self.pos[s]).length() > tol {
                    return Err(sphere(
                        "position",
                        s,
                        format!("{} is not where plate {k} carries it ({at})", self.pos[s]),
                    ));
                }
                total += self.force[s];
            }
            if total.to_array().map(f64::to_bits) != p.force.to_array().map(f64::to_bits) {
                return Err(InvalidState::Inconsistent(format!(
                    "plate {k} force {} is not the sum of its spheres' forces {total}",
                    p.force
                )));
            }
            if let Some(s) = &p.servo {
                positive(&name("servo pressure"), s.pressure)?;
                positive(&name("servo gain"), s.gain)?;
                positive(&name("servo area"), s.area)?;
                for (f, v) in [
                    ("servo max speed", s.max_speed),
                    ("servo floor speed", s.floor_speed),
                ] {
                    if !(v >= 0.0 && v.is_finite()) {
                        return Err(value(name(f), v, "must be finite and ≥ 0"));
                    }
                }
            }
            first = end;
        }
        count("spheres", self.pos.len(), first)?;
        for (w, p) in self.planes.iter().enumerate() {
            if p.axis > 2 {
                return Err(value(
                    format!("plane {w} axis"),
                    p.axis,
                    "must be 0, 1 or 2",
                ));
            }
            finite(&format!("plane {w} position"), p.position)?;
            unit_sign(&format!("plane {w} facing"), p.facing)?;
        }
        Ok(())
    }

    /// The list must be exactly the one a build over its reference positions gives.
    fn check_neighbors(&self) -> Result<(), InvalidState> {
        let n = self.pos.len();
        let nl = &self.nlist;
        count("neighbour reference positions", nl.reference.len(), n)?;
        count("neighbour rows", nl.row_start.len(), n + 1)?;
        if nl.builds == 0 {
            return Err(value("neighbour builds", 0, "the list was never built"));
        }
        let d = &self.domain;
        let r_max = self.radius.iter().cloned().fold(0.0, f64::max);
        let cutoff = 2.0 * r_max + nl.skin;
        for k in 0..3 {
            if d.periodic[k] && d.length()[k] < 2.0 * cutoff {
                return Err(InvalidState::Inconsistent(format!(
                    "periodic edge {k} = {} m is shorter than twice the interaction range {cutoff:e} m",
                    d.length()[k]
                )));
            }
        }
        for (i, r) in nl.reference.iter().enumerate() {
            for k in 0..3 {
                // Rebuilds wrap every periodic coordinate into the box.
                if !r[k].is_finite() || (d.periodic[k] && !(r[k] >= d.lo[k] && r[k] <= d.hi[k])) {
                    return Err(sphere(
                        "reference position",
                        i,
                        format!("{r} lies outside the periodic box"),
                    ));
                }
            }
        }
        let mut fresh = NeighborList::new(nl.skin);
        let body = &self.body;
        fresh.build(d, &nl.reference, &self.radius, |i, j| {
            body[i] == Body::Free || body[j] == Body::Free
        });
        if fresh.shifts.len() != nl.shifts.len()
            || fresh
                .shifts
                .iter()
                .zip(&nl.shifts)
                .any(|(a, b)| a.to_array().map(f64::to_bits) != b.to_array().map(f64::to_bits))
        {
            return Err(InvalidState::Inconsistent(
                "the periodic image shifts do not match the box".into(),
            ));
        }
        if fresh.row_start != nl.row_start || fresh.pairs != nl.pairs {
            let k = fresh
                .pairs
                .iter()
                .zip(&nl.pairs)
                .position(|(a, b)| a != b)
                .unwrap_or(fresh.pairs.len().min(nl.pairs.len()));
            return Err(InvalidState::Inconsistent(format!(
                "the neighbour list ({} pairs) is not the one its reference positions give ({} pairs; first difference at pair {k})",
                nl.pairs.len(),
                fresh.pairs.len()
            )));
        }
        Ok(())
    }

    /// Spheres moved no further since the last build than the displacement test allows, and
    /// grains lie between the walls that bound them.
    fn check_motion(&self) -> Result<(), InvalidState> {
        let d = &self.domain;
        let nl = &self.nlist;
        let plate_moved = self
            .plates
            .iter()
            .filter(|p| p.count > 0)
            .map(|p| d.delta(nl.reference[p.first], self.pos[p.first]).length())
            .fold(0.0, f64::max);
        let scale = d.length().max_element();
        let reach = 0.5 * nl.skin + plate_moved + 1e-9 * scale;
        for i in 0..self.pos.len() {
            // Grains are not wrapped between builds; plate spheres follow their plate.
            let moved = if i < self.n_free {
                (self.pos[i] - nl.reference[i]).length()
            } else {
                d.delta(nl.reference[i], self.pos[i]).length()
            };
            if !(moved <= reach) {
                return Err(sphere(
                    "position",
                    i,
                    format!(
                        "moved {moved:e} m since the last neighbour build; the displacement test allows {reach:e} m"
                    ),
                ));
            }
        }
        // Bounds of the grains on bounded axes, within a skin: the rough plates (on z) or the
        // planes. A bounded axis without walls lets grains leave: there finiteness is all.
        let mut lo = DVec3::splat(f64::NEG_INFINITY);
        let mut hi = DVec3::splat(f64::INFINITY);
        if self.plates.len() >= 2 && !d.periodic[2] {
            let z = self.plates.iter().map(|p| p.origin.z);
            lo.z = z.clone().fold(f64::INFINITY, f64::min);
            hi.z = z.fold(f64::NEG_INFINITY, f64::max);
        }
        for p in &self.planes {
            lo[p.axis] = lo[p.axis].max(d.lo[p.axis]);
            hi[p.axis] = hi[p.axis].min(d.hi[p.axis]);
        }
        let skin = nl.skin;
        for i in 0..self.n_free {
            let p = self.pos[i];
            for k in 0..3 {
                if !d.periodic[k] && !(p[k] >= lo[k] - skin && p[k] <= hi[k] + skin) {
                    return Err(sphere(
                        "position",
                        i,
                        format!(
                            "{p} lies beyond the walls along {} ({:e} to {:e} m)",
                            ["x", "y", "z"][k],
                            lo[k],
                            hi[k]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Springs sit on listed pairs that touch at the current positions (the force stage zeroes
    /// the others), and on grain–plane contacts that overlap.
    fn check_springs(&self) -> Result<(), InvalidState> {
        let nl = &self.nlist;
        let want = if self.tangential { nl.pairs.len() } else { 0 };
        count("tangential springs", self.springs.len(), want)?;
        let want = if self.tangential {
            self.n_free * self.planes.len()
        } else {
            0
        };
        count("plane springs", self.plane_springs.len(), want)?;
        for (k, (p, s)) in nl.pairs.iter().zip(&self.springs).enumerate() {
            if !s.is_finite() {
                return Err(InvalidState::Inconsistent(format!(
                    "spring of pair {k} is not finite: {s}"
                )));
            }
            if *s == DVec3::ZERO {
                continue;
            }
            let (i, j) = (p.i as usize, p.j as usize);
            // The force stage's own arithmetic, so that the test is exact.
            let dv = if p.image == super::neighbor::NO_SHIFT {
                self.pos[j] - self.pos[i]
            } else {
                self.pos[j] - self.pos[i] + nl.shifts[p.image as usize]
            };
            let rsum = self.radius[i] + self.radius[j];
            if dv.length_squared() >= rsum * rsum {
                return Err(InvalidState::Inconsistent(format!(
                    "pair {k} (spheres {i}, {j}) holds a spring but does not touch"
                )));
            }
        }
        let np = self.planes.len();
        for (k, s) in self.plane_springs.iter().enumerate() {
            if !s.is_finite() {
                return Err(InvalidState::Inconsistent(format!(
                    "plane spring {k} is not finite: {s}"
                )));
            }
            let (i, w) = (k / np, k % np);
            if *s != DVec3::ZERO && self.planes[w].overlap(self.pos[i], self.radius[i]).0 <= 0.0 {
                return Err(InvalidState::Inconsistent(format!(
                    "grain {i} holds a spring on plane {w} but does not touch it"
                )));
            }
        }
        Ok(())
    }
}
