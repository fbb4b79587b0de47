//! The reference face-loop clip of `cell.rs` on a cube.

use super::*;

const B: FaceSource = FaceSource::Boundary {
    axis: 0,
    upper: false,
};

fn vol(p: &Poly) -> f64 {
    Cell::from_poly(0, [0.0; 3], 0.0, p).volume()
}

#[test]
fn cube_cut_in_half() {
    let mut p = Poly::default();
    p.reset_box([-1.0; 3], [1.0; 3], [B; 6]);
    assert!((vol(&p) - 8.0).abs() < 1e-12);
    assert_eq!(
        p.clip([0.0, 0.0, 1.0], 0.0, 1e-12, FaceSource::Grain(1)),
        Clip::Cut
    );
    assert!((vol(&p) - 4.0).abs() < 1e-12);
    let c = Cell::from_poly(0, [0.0; 3], 0.0, &p);
    assert_eq!(c.faces.len(), 6);
    assert_eq!(c.euler_characteristic(), 2);
    // the new face has outward normal +z
    let f = c
        .faces
        .iter()
        .find(|f| f.source == FaceSource::Grain(1))
        .unwrap();
    assert!((f.normal[2] - 1.0).abs() < 1e-12);
    assert!((f.area - 4.0).abs() < 1e-12);
}

#[test]
fn cut_through_vertices_and_corner() {
    let mut p = Poly::default();
    p.reset_box([-1.0; 3], [1.0; 3], [B; 6]);
    // plane x + y = 0 goes through 4 vertices (on-plane reuse path)
    assert_eq!(
        p.clip([1.0, 1.0, 0.0], 0.0, 1e-12, FaceSource::Grain(1)),
        Clip::Cut
    );
    assert!((vol(&p) - 4.0).abs() < 1e-12);
    let c = Cell::from_poly(0, [0.0; 3], 0.0, &p);
    assert_eq!(c.faces.len(), 5);
    assert_eq!(c.vertices.len(), 6);
    assert_eq!(c.euler_characteristic(), 2);
    // cut off a corner tetrahedron
    assert_eq!(
        p.clip([-1.0, -1.0, -1.0], 2.0, 1e-12, FaceSource::Grain(2)),
        Clip::Cut
    );
    assert!((vol(&p) - (4.0 - 1.0 / 6.0)).abs() < 1e-12);
    assert_eq!(
        p.clip([1.0, 0.0, 0.0], 5.0, 1e-12, FaceSource::Grain(3)),
        Clip::Unchanged
    );
    assert_eq!(
        p.clip([1.0, 0.0, 0.0], -5.0, 1e-12, FaceSource::Grain(3)),
        Clip::Empty
    );
}
