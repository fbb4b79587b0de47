//! Glued-sphere plates moving across the periodic boundary between neighbour rebuilds.

use fivefold::dem::walls::Plate;
use fivefold::dem::{Domain, Material, World};
use glam::DVec3;

/// A plate sphere pressing on a (pinned) grain slides across the y boundary of the box while the
/// neighbour list stands: the contact force must follow the true overlap, step by step.
#[test]
fn a_plate_sphere_crossing_the_periodic_edge_keeps_its_contacts() {
    let domain = Domain {
        lo: DVec3::ZERO,
        hi: DVec3::splat(0.02),
        periodic: [true, true, false],
    };
    let material = Material {
        friction: 0.0,
        ..Material::SEED
    };
    let r = 0.002;
    let mut w = World::new(domain, material, 1e-6, 0.3e-3);
    w.add_grain(DVec3::new(0.01, 0.0199, 0.008), DVec3::ZERO, DVec3::ZERO, r);
    let origin = DVec3::new(0.0, 0.0, 0.0);
    w.add_plate(
        Plate {
            name: "top".into(),
            first: 0,
            count: 0,
            origin,
            velocity: DVec3::new(0.0, 0.5, 0.0),
            offsets: vec![DVec3::new(0.01, 0.0199, 0.008 + 2.0 * r - 2e-5)],
            force: DVec3::ZERO,
            facing: -1.0,
            servo: None,
        },
        &[r],
    );
    // Pinned: the overlap is set by the plate's motion alone.
    w.inv_mass[0] = 0.0;
    w.inv_inertia[0] = 0.0;
    w.prepare();
    let builds = w.nlist.builds;
    let mut crossed = false;
    let mut last = None::<f64>;
    for _ in 0..400 {
        w.step().unwrap();
        let sep = domain.delta(w.pos[0], w.pos[1]).length();
        let overlap = 2.0 * r - sep;
        assert!(overlap > 0.0, "the test keeps the spheres touching");
        let f = w.force[0].length();
        assert!(
            f > 0.0,
            "step {}: contact lost at overlap {overlap:e}",
            w.step
        );
        if let Some(prev) = last {
            assert!(
                (f - prev).abs() < 0.02 * prev,
                "step {}: force jumps from {prev} to {f} N",
                w.step
            );
        }
        last = Some(f);
        crossed |= w.plates[0].origin.y + 0.0199 > domain.hi.y;
    }
    assert!(crossed, "the plate sphere never crossed the edge");
    assert_eq!(w.nlist.builds, builds, "a rebuild hid the crossing");
}
