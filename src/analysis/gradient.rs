//! Local linear velocity gradient of a grain.
//!
//! Estimator: the least-squares fit of the neighbours' relative velocities against their
//! relative positions (minimum image), v_j − v_i ≈ L (x_j − x_i), i.e.
//! L = (Σ Δv Δxᵀ)(Σ Δx Δxᵀ)⁻¹. The reported scalar is the shear-rate magnitude
//! γ̇ = √(2 D:D) of the strain-rate tensor D = ½ (L + Lᵀ); it equals γ̇ for simple shear
//! v_y = γ̇ z and vanishes for rigid translation and rotation (L antisymmetric).

use crate::snapshot::Snapshot;
use glam::{DMat3, DVec3};

/// Which neighbours enter the fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NeighbourKind {
    /// Spheres sharing a (kept) face of the radical tessellation.
    Voronoi,
    /// Contact partners.
    Contacts,
}

/// a bᵀ
pub fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

pub fn frobenius2(m: &DMat3) -> f64 {
    m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()
}

/// Least-squares velocity gradient of sphere `i` from neighbours `nb`; `None` when fewer than 3
/// neighbours or their offsets are (nearly) coplanar.
pub fn velocity_gradient(s: &Snapshot, i: usize, nb: &[u32]) -> Option<DMat3> {
    if nb.len() < 3 {
        return None;
    }
    let mut m = DMat3::ZERO;
    let mut b = DMat3::ZERO;
    for &j in nb {
        let j = j as usize;
        let dx = s.domain.delta(s.pos[i], s.pos[j]);
        let dv = s.vel[j] - s.vel[i];
        m += outer(dx, dx);
        b += outer(dv, dx);
    }
    let tr = (m.x_axis.x + m.y_axis.y + m.z_axis.z) / 3.0;
    let det = m.determinant();
    if (tr.is_nan() || tr <= 0.0) || det.abs() < 1e-6 * tr * tr * tr {
        return None;
    }
    Some(b * m.inverse())
}

/// √(2 D:D) with D the symmetric part of L.
pub fn shear_rate_of(l: &DMat3) -> f64 {
    let d = (*l + l.transpose()) * 0.5;
    (2.0 * frobenius2(&d)).sqrt()
}

/// Shear-rate magnitude of sphere `i` (NaN when the fit is ill-posed).
pub fn local_shear_rate(s: &Snapshot, i: usize, nb: &[u32]) -> f64 {
    velocity_gradient(s, i, nb).map_or(f64::NAN, |l| shear_rate_of(&l))
}
