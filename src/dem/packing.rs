//! Initial packings: bi-disperse radii and random sequential insertion on a grid.

use super::domain::Domain;
use glam::DVec3;
use rand::{Rng, SeedableRng, seq::SliceRandom};
use rand_chacha::ChaCha8Rng;

/// Radii of a bi-disperse mixture: `small_fraction` of the grains have radius `r_small`, the rest
/// `r_small · size_ratio`, in a seeded random order.
pub fn bidisperse_radii(
    count: usize,
    r_small: f64,
    size_ratio: f64,
    small_fraction: f64,
    seed: u64,
) -> Vec<f64> {
    let n_small = (count as f64 * small_fraction).round() as usize;
    let mut radii: Vec<f64> = (0..count)
        .map(|k| {
            if k < n_small {
                r_small
            } else {
                r_small * size_ratio
            }
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_0001);
    radii.shuffle(&mut rng);
    radii
}

/// Small radius such that the number-weighted mean diameter is `d_mean`.
pub fn small_radius_from_mean_diameter(d_mean: f64, size_ratio: f64, small_fraction: f64) -> f64 {
    0.5 * d_mean / (small_fraction + (1.0 - small_fraction) * size_ratio)
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error(
    "only {placed} of {requested} grains fitted in the region without overlap (solid fraction reached {fraction:.3}); \
     enlarge the region or ask for fewer grains"
)]
pub struct PackingError {
    pub placed: usize,
    pub requested: usize,
    pub fraction: f64,
}

/// The 27 cells around a cell, its own first: a rejected try (the common case near the end)
/// usually finds its overlap there, and the answer does not depend on the order.
const STENCIL: [[isize; 3]; 27] = {
    let mut s = [[0isize; 3]; 27];
    let mut k = 1;
    let mut n = 0;
    while n < 27 {
        let d = [
            n as isize % 3 - 1,
            n as isize / 3 % 3 - 1,
            n as isize / 9 - 1,
        ];
        if !(d[0] == 0 && d[1] == 0 && d[2] == 0) {
            s[k] = d;
            k += 1;
        }
        n += 1;
    }
    s
};

/// Places spheres of the given radii (largest first) at random, without overlap, inside the box
/// [lo, hi]: fully inside on bounded axes, across the boundary (with periodic images) on periodic
/// ones. Each grain gets at most `attempts` tries, so it never loops forever. Returned positions
/// follow the order of `radii`.
pub fn random_sequential(
    domain: &Domain,
    lo: DVec3,
    hi: DVec3,
    radii: &[f64],
    seed: u64,
    attempts: usize,
) -> Result<Vec<DVec3>, PackingError> {
    random_sequential_around(domain, lo, hi, radii, &[], seed, attempts)
}

/// [`random_sequential`] clear of `obstacles` (centre, radius) too: spheres already placed,
/// such as a scene's listed grains. Each try is tested against every obstacle, so they should
/// be few; without any, the positions are those of [`random_sequential`].
pub fn random_sequential_around(
    domain: &Domain,
    lo: DVec3,
    hi: DVec3,
    radii: &[f64],
    obstacles: &[(DVec3, f64)],
    seed: u64,
    attempts: usize,
) -> Result<Vec<DVec3>, PackingError> {
    let n = radii.len();
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let cell = (2.0 * r_max).max(1e-12);
    let len = hi - lo;
    let dims = super::domain::grid_dims(len, cell, (4 * n).clamp(64, 1 << 22));
    let inv = DVec3::new(
        dims[0] as f64 / len.x,
        dims[1] as f64 / len.y,
        dims[2] as f64 / len.z,
    );
    // Flat linked cells: `head[c]` is 1 + the last sphere placed in cell c (0: empty), `next[g]`
    // the sphere placed before g in its cell (no allocation per cell, so a large grid stays
    // cheap to walk).
    let mut head: Vec<u32> = vec![0; dims[0] * dims[1] * dims[2]];
    let mut next: Vec<u32> = vec![0; n];
    let cell_of = |p: DVec3| -> [isize; 3] {
        std::array::from_fn(|k| {
            (((p[k] - lo[k]) * inv[k]).floor() as isize).clamp(0, dims[k] as isize - 1)
        })
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| radii[b].total_cmp(&radii[a]).then(a.cmp(&b)));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pos = vec![DVec3::ZERO; n];
    let mut placed_solid = 0.0;
    for (placed, &g) in order.iter().enumerate() {
        let r = radii[g];
        let mut ok = false;
        for _ in 0..attempts {
            let p = DVec3::from_array(std::array::from_fn(|k| {
                if domain.periodic[k] {
                    rng.gen_range(lo[k]..hi[k])
                } else {
                    let (a, b) = (lo[k] + r, hi[k] - r);
                    if a >= b {
                        0.5 * (lo[k] + hi[k])
                    } else {
                        rng.gen_range(a..b)
                    }
                }
            }));
            if !domain
                .periodic
                .iter()
                .enumerate()
                .all(|(k, &per)| per || (p[k] - r >= lo[k] - 1e-15 && p[k] + r <= hi[k] + 1e-15))
            {
                continue;
            }
            if obstacles.iter().any(|&(q, rq)| {
                let reach = r + rq;
                domain.delta(p, q).length_squared() < reach * reach
            }) {
                continue;
            }
            let c = cell_of(p);
            let mut clear = true;
            'search: for d in STENCIL {
                let mut idx = [0usize; 3];
                for k in 0..3 {
                    let mut v = c[k] + d[k];
                    let m = dims[k] as isize;
                    if v < 0 || v >= m {
                        if !domain.periodic[k] {
                            continue;
                        }
                        v = v.rem_euclid(m);
                    }
                    idx[k] = v as usize;
                }
                let mut o = head[idx[0] + dims[0] * (idx[1] + dims[1] * idx[2])];
                while o != 0 {
                    let g = o as usize - 1;
                    let reach = r + radii[g];
                    if domain.delta(p, pos[g]).length_squared() < reach * reach {
                        clear = false;
                        break 'search;
                    }
                    o = next[g];
                }
            }
            if clear {
                pos[g] = p;
                let c = cell_of(p);
                let cell =
                    &mut head[c[0] as usize + dims[0] * (c[1] as usize + dims[1] * c[2] as usize)];
                next[g] = *cell;
                *cell = g as u32 + 1;
                placed_solid += super::material::sphere_volume(r);
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(PackingError {
                placed,
                requested: n,
                fraction: placed_solid / (len.x * len.y * len.z),
            });
        }
    }
    Ok(pos)
}

/// A triangular monolayer of spheres filling the periodic x–y cross-section at height `z`: the
/// rough wall. Spacing is `spacing` stretched slightly so that the lattice tiles the periodic
/// cell; radii are drawn from `radii_pool` in seeded random order. Returns (centres, radii).
pub fn triangular_monolayer(
    domain: &Domain,
    z: f64,
    spacing: f64,
    radii_pool: &[f64],
    seed: u64,
) -> (Vec<DVec3>, Vec<f64>) {
    let l = domain.length();
    let nx = ((l.x / spacing).round() as usize).max(1);
    let row = spacing * 3f64.sqrt() / 2.0;
    // An even number of rows keeps the alternating offset periodic.
    let mut ny = ((l.y / row).round() as usize).max(2);
    if ny % 2 == 1 {
        ny += 1;
    }
    let (sx, sy) = (l.x / nx as f64, l.y / ny as f64);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x3a11);
    let mut centres = Vec::with_capacity(nx * ny);
    let mut radii = Vec::with_capacity(nx * ny);
    for jy in 0..ny {
        for ix in 0..nx {
            let shift = if jy % 2 == 1 { 0.5 * sx } else { 0.0 };
            centres.push(DVec3::new(
                domain.lo.x + (ix as f64 + 0.25) * sx + shift,
                domain.lo.y + (jy as f64 + 0.5) * sy,
                z,
            ));
            radii.push(radii_pool[rng.gen_range(0..radii_pool.len())]);
        }
    }
    (centres, radii)
}

/// A standard normal sample by Box–Muller (keeps the dependency list short).
pub fn sample_normal(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::EPSILON..1.0);
    let u2: f64 = rng.r#gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn domain() -> Domain {
        Domain {
            lo: DVec3::ZERO,
            hi: DVec3::new(0.05, 0.05, 0.1),
            periodic: [true, true, false],
        }
    }

    #[test]
    fn insertion_has_no_overlap_across_periodic_boundaries() {
        let d = domain();
        let radii = bidisperse_radii(800, 0.0025, 1.3, 0.5, 1);
        let pos = random_sequential(&d, d.lo, d.hi, &radii, 1, 10_000).unwrap();
        for i in 0..pos.len() {
            assert!(pos[i].z - radii[i] >= -1e-12 && pos[i].z + radii[i] <= 0.1 + 1e-12);
            for j in i + 1..pos.len() {
                let dist = d.delta(pos[i], pos[j]).length();
                assert!(dist >= radii[i] + radii[j] - 1e-12, "{i} {j}");
            }
        }
        // Same seed, same packing.
        let again = random_sequential(&d, d.lo, d.hi, &radii, 1, 10_000).unwrap();
        assert_eq!(pos, again);
    }

    #[test]
    fn overfull_request_reports_how_many_fitted() {
        let d = domain();
        let radii = vec![0.004; 5000];
        let err = random_sequential(&d, d.lo, d.hi, &radii, 3, 200).unwrap_err();
        assert!(err.placed > 100 && err.placed < 5000, "{err}");
        assert!(err.to_string().contains("of 5000 grains fitted"));
    }

    #[test]
    fn mixture_counts_and_mean_diameter() {
        let r = bidisperse_radii(1001, 1.0, 1.3, 0.5, 9);
        let small = r.iter().filter(|&&x| x == 1.0).count();
        assert_eq!(small, 501);
        let rs = small_radius_from_mean_diameter(0.007, 1.3, 0.5);
        assert!((rs * 2.0 * (0.5 + 0.5 * 1.3) - 0.007).abs() < 1e-15);
    }

    #[test]
    fn monolayer_holes_are_smaller_than_any_grain() {
        let d = domain();
        let (c, r) = triangular_monolayer(&d, 0.0, 0.005, &[0.0025, 0.00325], 4);
        // Largest hole of a triangular lattice with spacing s: circumradius s/√3 minus the smallest radius.
        let s = 0.05 / (0.05f64 / 0.005).round();
        let hole = s / 3f64.sqrt() - 0.0025;
        assert!(hole < 0.0025 * 0.2, "{hole}");
        assert_eq!(c.len(), r.len());
        assert!(
            c.iter()
                .all(|p| p.x >= 0.0 && p.x < 0.05 && p.y >= 0.0 && p.y < 0.05)
        );
    }
}
