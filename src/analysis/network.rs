//! Strong and weak force networks (SFN: contacts with normal force above the mean over all
//! contacts of the snapshot; WFN: the others), their share of contacts, of the normal force and
//! of the contact stress, and the fabric anisotropy of each.
//!
//! Contact stress: σ_ij = (1/V) Σ_c f_i l_j, with f = −contact.force (the force on j from i),
//! l = the branch vector i→j, V = the volume between the plates' centre planes (area × gap; the
//! grains' extent without plates). With this sign, compression is positive and the shear
//! stress the plates transmit shows up as σ_yz < 0; shares are ratios, so the sign cancels.
//! Shear stress used: the symmetric part ½ (σ_yz + σ_zy).
//!
//! Dissipation is an *estimate* from the contact law evaluated at the snapshot state: normal
//! damping η_n δ^{1/4} v_n² (when the damped normal force is not clamped at zero), plus, for
//! contacts whose tangential force sits at the Coulomb cap, the sliding power −F_t·v_t, and for
//! the others the tangential damping η_t δ^{1/4} |v_t|². Tangential spring states are not in a
//! snapshot, so the stick/slip decision uses |F_t| ≥ μ F_n (1 − 10⁻⁶); for snapshots built from
//! dumps (no tangential force known) every contact counts as sticking.

use super::gradient::{frobenius2, outer};
use crate::dem::contact::{contact_arm, normal_force};
use crate::snapshot::{Contact, Snapshot};
use glam::{DMat3, DVec3};

/// Statistics of one network (all, strong or weak contacts).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NetworkStats {
    pub count: usize,
    pub count_share: f64,
    /// Mean normal force, N.
    pub mean_force: f64,
    /// Σ F_n of the network / Σ F_n of all contacts.
    pub force_share: f64,
    /// Contact stress of the network, Pa (compression positive).
    pub stress: DMat3,
    /// ½ (σ_yz + σ_zy), Pa.
    pub shear: f64,
    /// shear / shear of all contacts.
    pub shear_share: f64,
    /// tr σ / 3, Pa.
    pub pressure: f64,
    pub pressure_share: f64,
    /// Fabric tensor ⟨n nᵀ⟩.
    pub fabric: DMat3,
    /// Frobenius norm of the fabric deviator F − tr F / 3 · I.
    pub anisotropy: f64,
    /// Estimated dissipated power, W.
    pub dissipation: f64,
    pub dissipation_share: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Networks {
    /// Mean normal force over all contacts: the SFN/WFN threshold, N.
    pub threshold: f64,
    pub all: NetworkStats,
    pub strong: NetworkStats,
    pub weak: NetworkStats,
}

/// Contacts that involve at least one flowing grain.
pub fn grain_contacts(s: &Snapshot) -> impl Iterator<Item = &Contact> {
    let n = s.n_free as u32;
    s.contacts.iter().filter(move |c| c.i < n || c.j < n)
}

/// Estimated dissipated power of one contact, W (see the module docs).
pub fn contact_dissipation(s: &Snapshot, c: &Contact) -> f64 {
    let (i, j) = (c.i as usize, c.j as usize);
    let p = s.pair_params(i, j);
    let n = c.normal;
    let d = c.overlap.max(0.0);
    let (ai, aj) = (contact_arm(s.radius[i], d), contact_arm(s.radius[j], d));
    let v_rel = s.vel[i] - s.vel[j] + s.omega[i].cross(ai * n) + s.omega[j].cross(aj * n);
    let v_n = v_rel.dot(n);
    let v_t = v_rel - v_n * n;
    let q = d.sqrt().sqrt();
    let mut power = 0.0;
    if normal_force(&p, d, d.sqrt(), v_n) > 0.0 {
        power += p.eta_n * q * v_n * v_n;
    }
    let f_t = c.force - c.force.dot(n) * n;
    let cap = p.mu * c.normal_force;
    if c.normal_force > 0.0 && f_t.length() >= cap * (1.0 - 1e-6) && f_t != DVec3::ZERO {
        power += (-f_t.dot(v_t)).max(0.0);
    } else {
        power += p.eta_t * q * v_t.length_squared();
    }
    power
}

fn stats_of(s: &Snapshot, contacts: &[&Contact], volume: f64, diss: &[f64]) -> NetworkStats {
    let mut st = NetworkStats {
        count: contacts.len(),
        ..Default::default()
    };
    let mut fsum = 0.0;
    let mut sigma = DMat3::ZERO;
    let mut fabric = DMat3::ZERO;
    for c in contacts {
        fsum += c.normal_force;
        sigma += outer(-c.force, c.branch);
        fabric += outer(c.normal, c.normal);
    }
    let _ = s;
    st.dissipation = diss.iter().sum();
    if !contacts.is_empty() {
        st.mean_force = fsum / contacts.len() as f64;
        fabric *= 1.0 / contacts.len() as f64;
    }
    st.force_share = fsum; // normalised by the caller
    st.stress = if volume > 0.0 {
        sigma * (1.0 / volume)
    } else {
        DMat3::ZERO
    };
    st.shear = 0.5 * (st.stress.z_axis.y + st.stress.y_axis.z);
    st.pressure = (st.stress.x_axis.x + st.stress.y_axis.y + st.stress.z_axis.z) / 3.0;
    st.fabric = fabric;
    let tr = (fabric.x_axis.x + fabric.y_axis.y + fabric.z_axis.z) / 3.0;
    st.anisotropy = frobenius2(&(fabric - DMat3::IDENTITY * tr)).sqrt();
    st
}

fn ratio(a: f64, b: f64) -> f64 {
    if b != 0.0 { a / b } else { f64::NAN }
}

/// Strong / weak networks of a snapshot, with the contact stress over `volume` (m³).
pub fn networks(s: &Snapshot, volume: f64) -> Networks {
    let all: Vec<&Contact> = grain_contacts(s).collect();
    let diss: Vec<f64> = all.iter().map(|c| contact_dissipation(s, c)).collect();
    let threshold = if all.is_empty() {
        0.0
    } else {
        all.iter().map(|c| c.normal_force).sum::<f64>() / all.len() as f64
    };
    let mut strong = Vec::new();
    let mut weak = Vec::new();
    let mut ds = Vec::new();
    let mut dw = Vec::new();
    for (c, d) in all.iter().zip(&diss) {
        if c.normal_force > threshold {
            strong.push(*c);
            ds.push(*d);
        } else {
            weak.push(*c);
            dw.push(*d);
        }
    }
    let mut a = stats_of(s, &all, volume, &diss);
    let mut st = stats_of(s, &strong, volume, &ds);
    let mut wk = stats_of(s, &weak, volume, &dw);
    let total_f = a.force_share;
    for x in [&mut a, &mut st, &mut wk] {
        x.count_share = ratio(x.count as f64, all.len() as f64);
        x.force_share = ratio(x.force_share, total_f);
    }
    let (sh, pr, di) = (a.shear, a.pressure, a.dissipation);
    for x in [&mut a, &mut st, &mut wk] {
        x.shear_share = ratio(x.shear, sh);
        x.pressure_share = ratio(x.pressure, pr);
        x.dissipation_share = ratio(x.dissipation, di);
    }
    Networks {
        threshold,
        all: a,
        strong: st,
        weak: wk,
    }
}
