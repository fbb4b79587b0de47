//! Each stage of the step called alone, and the workspace rebuilt after a save and load.

use super::*;
use crate::dem::contact::{contact_arm, contact_force, pair_params};

const R: f64 = 0.004;

/// A periodic box of side 10 R.
fn world(material: Material) -> World {
    let domain = Domain {
        lo: DVec3::ZERO,
        hi: DVec3::splat(10.0 * R),
        periodic: [true; 3],
    };
    World::new(domain, material, 1e-6, 0.2 * R)
}

/// Two grains overlapping by 1 % of R along x, approaching, one spinning.
fn pair(material: Material) -> World {
    let mut w = world(material);
    let c = DVec3::splat(5.0 * R);
    w.add_grain(c, DVec3::new(0.1, 0.0, 0.0), DVec3::ZERO, R);
    let d = DVec3::new(1.99 * R, 0.0, 0.0);
    w.add_grain(
        c + d,
        DVec3::new(-0.1, 0.02, 0.0),
        DVec3::new(0.0, 0.0, 30.0),
        R,
    );
    w.prepare();
    w
}

#[test]
fn drift_stage_moves_free_grains_by_half_kick_and_drift() {
    let mut w = world(Material::SEED);
    w.add_grain(
        DVec3::splat(2.0 * R),
        DVec3::new(0.5, 0.0, 0.0),
        DVec3::ZERO,
        R,
    );
    w.prepare();
    w.gravity = DVec3::new(0.0, 0.0, -9.81);
    let p0 = w.pos[0];
    let drift = w.drift_stage(None);
    let v = DVec3::new(0.5, 0.0, -9.81 * 0.5 * w.dt);
    assert_eq!(w.vel[0], v);
    assert_eq!(w.pos[0], p0 + v * w.dt);
    assert_eq!(drift.carried, DVec3::ZERO);
    assert_eq!(drift.moved, (w.pos[0] - p0).length_squared());
}

#[test]
fn neighbor_stage_rebuilds_only_past_the_skin() {
    let mut w = pair(Material::SEED);
    let builds = w.nlist.builds;
    w.neighbor_stage(integrate::Drift {
        moved: 0.0,
        carried: DVec3::ZERO,
    });
    assert_eq!(w.nlist.builds, builds, "no grain moved: the list stays");
    let skin = w.nlist.skin;
    w.neighbor_stage(integrate::Drift {
        moved: skin * skin,
        carried: DVec3::ZERO,
    });
    assert_eq!(w.nlist.builds, builds + 1, "a grain moved a skin: rebuild");
}

#[test]
fn force_stage_alone_is_the_contact_law_on_each_pair() {
    let mut w = pair(Material::SEED);
    assert_eq!(w.nlist.pairs.len(), 1);
    // Recompute the pair's force by hand from the state before the stage.
    let (i, j) = (w.nlist.pairs[0].i as usize, w.nlist.pairs[0].j as usize);
    let d = w.pos[j] - w.pos[i];
    let dist = d.length();
    let n = d * (1.0 / dist);
    let overlap = 2.0 * R - dist;
    let a = contact_arm(R, overlap);
    let v_rel = w.vel[i] - w.vel[j] + (a * w.omega[i] + a * w.omega[j]).cross(n);
    let p = pair_params(R, R, w.mass[i], w.mass[j], &w.material, &w.material);
    assert_eq!(w.params_of(0), p);
    let mut spring = w.springs[0];
    let c = contact_force(&p, n, overlap, v_rel, Some(&mut spring), w.dt);
    let stats = w.force_stage(false);
    assert_eq!(stats.contacts, 1);
    assert_eq!(w.last_contacts, 1);
    assert_eq!(w.force[i], c.force);
    assert_eq!(w.force[j], -c.force);
    assert_eq!(w.pair_force(0), c.force);
    assert_eq!(w.springs[0], spring);
    let g = n.cross(c.tangential);
    assert_eq!(w.torque[i], a * g);
    assert_eq!(w.torque[j], a * g);
    assert!((stats.max_ratio - overlap / R).abs() < 1e-12);
}

#[test]
fn fused_kick_in_the_gather_equals_the_separate_kick() {
    let mut a = pair(Material::SEED);
    let mut b = a.clone();
    a.force_stage(true);
    b.force_stage(false);
    b.kick();
    for k in 0..2 {
        assert_eq!(a.vel[k], b.vel[k]);
        assert_eq!(a.omega[k], b.omega[k]);
    }
}

#[test]
fn wall_forces_push_a_grain_off_a_plane_and_total_the_plates() {
    let mut w = world(Material::SEED);
    w.domain.periodic[2] = false;
    w.add_grain(
        DVec3::new(5.0 * R, 5.0 * R, 0.99 * R),
        DVec3::ZERO,
        DVec3::ZERO,
        R,
    );
    w.planes.push(crate::dem::walls::PlaneWall {
        axis: 2,
        position: 0.0,
        facing: 1.0,
        rigid: true,
    });
    w.prepare();
    assert!(w.force[0].z > 0.0, "the plane pushes up: {:?}", w.force[0]);
    let f = w.force[0];
    w.wall_forces();
    assert_eq!(
        w.force[0],
        f + f,
        "a second call adds the plane force again"
    );
}

#[test]
fn check_names_the_grain_with_a_non_finite_velocity() {
    let mut w = pair(Material::SEED);
    let stats = w.force_stage(false);
    assert!(w.check(stats).is_ok());
    w.vel[1].x = f64::NAN;
    match w.check(stats) {
        Err(BlowUp::NonFinite { id, what, .. }) => {
            assert_eq!(id, w.id[1]);
            assert_eq!(what, "velocity");
        }
        other => panic!("expected a non-finite blow-up, got {other:?}"),
    }
}

#[test]
fn kind_table_matches_per_pair_constants() {
    // Two sizes: a 2 × 2 table.
    let mut w = world(Material::SEED);
    for k in 0..8 {
        let r = if k % 2 == 0 { R } else { 0.8 * R };
        let p = DVec3::new(1.7 * R * k as f64, 5.0 * R, 5.0 * R);
        w.add_grain(p, DVec3::ZERO, DVec3::ZERO, r);
    }
    w.prepare();
    assert_eq!(w.ws.params.n_kinds(), 2);
    assert!(!w.nlist.pairs.is_empty());
    for (k, p) in w.nlist.pairs.iter().enumerate() {
        let (i, j) = (p.i as usize, p.j as usize);
        let m = &w.material;
        let want = pair_params(w.radius[i], w.radius[j], w.mass[i], w.mass[j], m, m);
        assert_eq!(w.params_of(k), want, "pair {k}");
    }
    // More kinds than the table takes: constants per pair, the same values.
    let mut w = world(Material::SEED);
    for k in 0..=kinds::MAX_KINDS {
        let r = R * (1.0 - 0.01 * k as f64);
        let p = DVec3::new(1.9 * R * (k % 5) as f64, 1.9 * R * (k / 5) as f64, 5.0 * R);
        w.add_grain(p, DVec3::ZERO, DVec3::ZERO, r);
    }
    w.prepare();
    assert_eq!(w.ws.params.n_kinds(), 0);
    assert!(!w.nlist.pairs.is_empty());
    for (k, p) in w.nlist.pairs.iter().enumerate() {
        let (i, j) = (p.i as usize, p.j as usize);
        let m = &w.material;
        let want = pair_params(w.radius[i], w.radius[j], w.mass[i], w.mass[j], m, m);
        assert_eq!(w.params_of(k), want, "pair {k}");
    }
}

/// A small frictional gas (its first build leaves the grains in insertion order when
/// `sorted` is false).
fn gas(sorted: bool) -> World {
    lattice(sorted, 2.3)
}

/// [`gas`] with its grains `spacing` radii apart.
fn lattice(sorted: bool, spacing: f64) -> World {
    let mut w = world(Material::SEED);
    let mut k = 0;
    for x in 0..4 {
        for y in 0..4 {
            for z in 0..4 {
                let p = DVec3::new(x as f64, y as f64, z as f64) * spacing * R + DVec3::splat(R);
                let s = if k % 3 == 0 { 1.0 } else { -1.0 };
                let v = DVec3::new(0.3 * s, 0.1 * (k % 5) as f64, -0.2 * s);
                let r = if k % 2 == 0 { R } else { 0.9 * R };
                w.add_grain(p, v, DVec3::new(0.0, 20.0 * s, 0.0), r);
                k += 1;
            }
        }
    }
    if !sorted {
        w.nlist.builds = 1;
    }
    w.prepare();
    w
}

#[test]
fn rebuild_keeps_springs_with_their_pairs_through_a_renumbering() {
    let mut w = gas(false);
    assert!(w.id.iter().enumerate().all(|(k, &i)| k as u32 == i));
    for _ in 0..20_000 {
        w.step().unwrap();
        if w.springs.iter().filter(|s| **s != DVec3::ZERO).count() >= 3 {
            break;
        }
    }
    let loaded: Vec<_> = (0..w.nlist.pairs.len())
        .filter(|&k| w.springs[k] != DVec3::ZERO)
        .map(|k| {
            let p = w.nlist.pairs[k];
            ((w.id[p.i as usize], w.id[p.j as usize]), w.springs[k])
        })
        .collect();
    assert!(!loaded.is_empty(), "some springs must be loaded");
    // Make the next build renumber the grains.
    w.nlist.builds = 16 * (w.nlist.builds / 16 + 1);
    let before = w.id.clone();
    w.rebuild_neighbors();
    assert_ne!(w.id, before, "the build renumbers the grains");
    for ((a, b), s) in loaded {
        let i = w.id.iter().position(|&x| x == a).unwrap() as u32;
        let j = w.id.iter().position(|&x| x == b).unwrap() as u32;
        let k = w
            .nlist
            .find(i.min(j) as usize, i.max(j))
            .expect("pair kept");
        assert_eq!(w.springs[k], s, "spring of grains {a}, {b}");
    }
}

#[test]
fn a_loaded_world_steps_as_the_uninterrupted_one() {
    let mut w = gas(true);
    for _ in 0..500 {
        w.step().unwrap();
    }
    let bytes = bincode::serialize(&w).unwrap();
    let mut back: World = bincode::deserialize(&bytes).unwrap();
    back.after_load();
    assert_eq!(bincode::serialize(&back).unwrap(), bytes);
    for _ in 0..500 {
        w.step().unwrap();
        back.step().unwrap();
    }
    assert_eq!(
        bincode::serialize(&back).unwrap(),
        bincode::serialize(&w).unwrap()
    );
    for k in 0..w.nlist.pairs.len() {
        assert_eq!(w.pair_force(k), back.pair_force(k), "pair {k}");
    }
}

/// A rebuild that refills the memory of the list before last (whatever it holds) gives the
/// same list, springs and trajectory as one into fresh memory (a copy starts without spares),
/// through a build that renumbers the grains too.
#[test]
fn rebuilds_into_reused_memory_step_as_rebuilds_into_fresh_memory() {
    let mut w = lattice(true, 2.05);
    for _ in 0..3 {
        w.advance(300).unwrap();
        w.rebuild_neighbors();
    }
    assert!(w.ws.spare.pairs.capacity() > 0 && w.ws.spare.springs.capacity() > 0);
    assert!(
        w.springs.iter().any(|s| *s != DVec3::ZERO),
        "some springs are loaded"
    );
    let mut fresh = w.clone();
    assert_eq!(fresh.ws.spare.pairs.capacity(), 0);
    let builds = w.nlist.builds;
    for k in 0..4 {
        for v in [&mut w, &mut fresh] {
            v.advance(300).unwrap();
            if k == 2 {
                // The next build renumbers the grains.
                v.nlist.builds = 16 * (v.nlist.builds / 16 + 1);
            }
            v.rebuild_neighbors();
        }
    }
    assert!(w.nlist.builds > builds + 3);
    assert!(
        w.id.iter().enumerate().any(|(k, &i)| k as u32 != i),
        "renumbered"
    );
    assert!(
        w.springs.iter().any(|s| *s != DVec3::ZERO),
        "some springs are loaded"
    );
    assert_eq!(
        bincode::serialize(&w).unwrap(),
        bincode::serialize(&fresh).unwrap()
    );
}
