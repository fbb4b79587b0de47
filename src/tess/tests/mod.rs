//! Tests of the radical tessellation against lattices, Poisson–Voronoi
//! statistics, a brute-force reference and geometric invariants.

use super::cell::{Cell, Clip, Poly};
use super::*;

mod clip;
mod reference;

/// SplitMix64, enough for test data.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f64()
    }
}

struct Set {
    pos: Vec<[f64; 3]>,
    rad: Vec<f64>,
    lo: [f64; 3],
    hi: [f64; 3],
    periodic: [bool; 3],
}

impl Set {
    fn input(&self) -> TessInput<'_> {
        TessInput {
            positions: &self.pos,
            radii: &self.rad,
            lo: self.lo,
            hi: self.hi,
            periodic: self.periodic,
        }
    }
    fn box_volume(&self) -> f64 {
        (0..3).map(|a| self.hi[a] - self.lo[a]).product()
    }
    fn perturb(&mut self, rel: f64, scale: f64, seed: u64) {
        let mut rng = Rng(seed);
        for p in &mut self.pos {
            for x in p.iter_mut() {
                *x += rel * scale * rng.range(-1.0, 1.0);
            }
        }
    }
}

/// Lattice from a basis in an orthorhombic unit cell, `n` cells per axis.
fn lattice(basis: &[[f64; 3]], cell: [f64; 3], n: [usize; 3], shift: [f64; 3]) -> Set {
    let mut pos = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for b in basis {
                    pos.push([
                        (i as f64 + b[0]) * cell[0] + shift[0],
                        (j as f64 + b[1]) * cell[1] + shift[1],
                        (k as f64 + b[2]) * cell[2] + shift[2],
                    ]);
                }
            }
        }
    }
    let rad = vec![0.3; pos.len()];
    Set {
        pos,
        rad,
        lo: [0.0; 3],
        hi: [
            n[0] as f64 * cell[0],
            n[1] as f64 * cell[1],
            n[2] as f64 * cell[2],
        ],
        periodic: [true; 3],
    }
}

fn fcc(n: usize) -> Set {
    let b = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    lattice(&b, [1.0; 3], [n; 3], [0.0; 3])
}

fn bcc(n: usize) -> Set {
    lattice(&[[0.0; 3], [0.5; 3]], [1.0; 3], [n; 3], [0.0; 3])
}

/// hcp with nearest-neighbour distance `a` in an orthorhombic cell.
fn hcp(a: f64, n: [usize; 3]) -> Set {
    let s3 = 3f64.sqrt();
    let c = a * (8.0f64 / 3.0).sqrt();
    let b = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 1.0 / 6.0, 0.5],
        [0.0, 2.0 / 3.0, 0.5],
    ];
    lattice(&b, [a, a * s3, c], n, [0.0; 3])
}

fn random_set(n: usize, seed: u64, periodic: [bool; 3], bidisperse: bool) -> Set {
    let mut rng = Rng(seed);
    let l = (n as f64).cbrt();
    let lo = [0.0; 3];
    let hi = [l; 3];
    let pos = (0..n)
        .map(|_| [rng.range(0.0, l), rng.range(0.0, l), rng.range(0.0, l)])
        .collect();
    let rad = (0..n)
        .map(|_| {
            if bidisperse && rng.f64() < 0.5 {
                0.3 * 1.3
            } else {
                0.3
            }
        })
        .collect();
    Set {
        pos,
        rad,
        lo,
        hi,
        periodic,
    }
}

fn check_all_index(t: &Tessellation, want: [u32; 8], what: &str) {
    assert!(t.empty_cells.is_empty(), "{what}: empty cells");
    for (i, c) in t.cells.iter().enumerate() {
        assert_eq!(
            c.index,
            want,
            "{what}: cell {i} has {} (raw faces {})",
            voronoi_index_string(c),
            c.raw_faces
        );
    }
}

fn volume_sum(t: &Tessellation) -> f64 {
    t.cells.iter().map(|c| c.volume).sum()
}

const FCC: [u32; 8] = [0, 12, 0, 0, 0, 0, 0, 0];
const BCC: [u32; 8] = [0, 6, 0, 8, 0, 0, 0, 0];

#[test]
fn fcc_exact_and_perturbed() {
    let mut s = fcc(5);
    let t = tessellate(&s.input(), &Filters::NONE).unwrap();
    check_all_index(&t, FCC, "fcc exact");
    for c in &t.cells {
        assert!((c.volume - 0.25).abs() < 1e-12);
        assert_eq!(voronoi_index_string(c), "<0,12,0,0>");
        assert_eq!(c.neighbours.len(), 12);
    }
    s.perturb(1e-9, 1.0, 1);
    let t = tessellate(&s.input(), &Filters::default()).unwrap();
    check_all_index(&t, FCC, "fcc perturbed");
    assert!((volume_sum(&t) / s.box_volume() - 1.0).abs() < 1e-10);
    // the perturbation really creates small features
    assert!(t.cells.iter().any(|c| c.raw_edges_per_face_sum > 48));
}

#[test]
fn bcc_exact_and_perturbed() {
    let mut s = bcc(5);
    let t = tessellate(&s.input(), &Filters::NONE).unwrap();
    check_all_index(&t, BCC, "bcc exact");
    for c in &t.cells {
        assert!((c.volume - 0.5).abs() < 1e-12);
        assert_eq!(voronoi_index_string(c), "<0,6,0,8>");
    }
    s.perturb(1e-9, 1.0, 2);
    let t = tessellate(&s.input(), &Filters::default()).unwrap();
    check_all_index(&t, BCC, "bcc perturbed");
}

#[test]
fn hcp_exact_and_perturbed() {
    let a = 1.3;
    let mut s = hcp(a, [6, 4, 4]);
    let t = tessellate(&s.input(), &Filters::NONE).unwrap();
    check_all_index(&t, FCC, "hcp exact");
    let v = a * a * a / 2f64.sqrt();
    for c in &t.cells {
        assert!((c.volume - v).abs() < 1e-12 * v, "{} vs {}", c.volume, v);
    }
    s.perturb(1e-9, a, 3);
    let t = tessellate(&s.input(), &Filters::default()).unwrap();
    check_all_index(&t, FCC, "hcp perturbed");
}

#[test]
fn fcc_slab_bounded_z() {
    // 6 conventional cells in x, y (periodic); lattice planes at z = 0.25 +
    // k/2 inside z ∈ [0, 4] bounded by walls
    let b = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut s = lattice(&b, [1.0; 3], [6, 6, 4], [0.0, 0.0, 0.25]);
    s.periodic = [true, true, false];
    s.perturb(1e-9, 1.0, 4);
    let t = tessellate(&s.input(), &Filters::default()).unwrap();
    assert!((volume_sum(&t) / s.box_volume() - 1.0).abs() < 1e-10);
    for (i, c) in t.cells.iter().enumerate() {
        let z = s.pos[i][2];
        let near_wall = !(0.5..=3.5).contains(&z);
        assert_eq!(c.touches_boundary, near_wall, "cell {i} at z={z}");
        if !near_wall {
            assert_eq!(
                c.index,
                FCC,
                "interior cell {i}: {}",
                voronoi_index_string(c)
            );
        } else {
            // bottom/top layer: 8 grain faces and one wall face
            assert_eq!(c.neighbours.len(), 8, "wall cell {i}");
            assert_eq!(c.faces, 9);
        }
    }
    let sm = summarize(&t, |i| s.pos[i][2] > 0.5 && s.pos[i][2] < 3.5);
    assert_eq!(sm.touching_boundary, 0);
    assert!((sm.mean_faces - 12.0).abs() < 1e-12);
    assert!((sm.mean_lffs).abs() < 1e-12);
}

#[test]
fn poisson_voronoi_statistics() {
    let n = 100_000;
    let mut rng = Rng(12345);
    let l = (n as f64).cbrt();
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|_| [rng.range(0.0, l), rng.range(0.0, l), rng.range(0.0, l)])
        .collect();
    let rad = vec![0.0; n];
    let input = TessInput {
        positions: &pos,
        radii: &rad,
        lo: [0.0; 3],
        hi: [l; 3],
        periodic: [true; 3],
    };
    let t = tessellate(&input, &Filters::NONE).unwrap();
    assert!(t.empty_cells.is_empty() && t.degenerate_cells.is_empty());
    let s = summarize(&t, |_| true);
    let mean_faces = 2.0 + 48.0 * std::f64::consts::PI.powi(2) / 35.0;
    let pi2 = std::f64::consts::PI.powi(2);
    let mean_edges = 144.0 * pi2 / (24.0 * pi2 + 35.0);
    eprintln!("Poisson: {s:?}");
    assert!((s.mean_faces - mean_faces).abs() < 0.02, "{}", s.mean_faces);
    assert!(
        (s.mean_raw_edges_per_face - mean_edges).abs() < 0.005,
        "{}",
        s.mean_raw_edges_per_face
    );
    let shares = [0.135, 0.230, 0.242, 0.191, 0.116, 0.056];
    for k in 0..6 {
        assert!(
            (s.face_order_fraction[k] - shares[k]).abs() < 0.005,
            "{} edges: {}",
            k + 3,
            s.face_order_fraction[k]
        );
    }
    assert!((s.mean_lffs - 0.245).abs() < 0.01, "{}", s.mean_lffs);
    assert!((s.sd_lffs - 0.12).abs() < 0.02, "{}", s.sd_lffs);
    let v = volume_sum(&t);
    assert!((v / (l * l * l) - 1.0).abs() < 1e-10);
}

/// Euler characteristic, the Σ(6−k)n_k = 12 identity and volume sums.
fn invariants(s: &Set, generic: bool) {
    let tz = Tessellator::new(&s.input()).unwrap();
    let t = tz.run(&Filters::NONE).unwrap();
    assert!(t.degenerate_cells.is_empty());
    let vs = volume_sum(&t);
    assert!(
        (vs / s.box_volume() - 1.0).abs() < 1e-10,
        "volume sum {vs} vs {}",
        s.box_volume()
    );
    let mut simple = 0;
    for i in 0..s.pos.len() {
        let Some(c) = tz.cell(i) else {
            assert!(t.cells[i].empty);
            continue;
        };
        assert_eq!(c.euler_characteristic(), 2, "cell {i}");
        assert!((c.volume() - t.cells[i].volume).abs() < 1e-12 * c.volume().max(1.0));
        if c.vertex_degrees().iter().all(|&d| d == 3 || d == 0) {
            simple += 1;
            let sum: i64 = c.faces.iter().map(|f| 6 - f.vertices.len() as i64).sum();
            assert_eq!(sum, 12, "cell {i}");
        }
    }
    if generic {
        assert!(simple > s.pos.len() / 2);
    }
}

#[test]
fn invariants_random_periodic() {
    invariants(&random_set(3000, 7, [true; 3], false), true);
}

#[test]
fn invariants_bidisperse_slab() {
    let mut s = random_set(3000, 8, [true, true, false], true);
    // spheres may touch the walls exactly
    s.pos[0][2] = s.lo[2];
    s.pos[1][2] = s.hi[2];
    invariants(&s, true);
}

#[test]
fn invariants_polydisperse_overlapping() {
    // strongly polydisperse, overlapping: power cells may not contain their
    // centre, some may be empty
    let mut s = random_set(2000, 9, [true, false, true], false);
    let mut rng = Rng(99);
    for r in &mut s.rad {
        *r = rng.range(0.05, 1.2);
    }
    invariants(&s, true);
}

/// A cell far longer than a periodic length would need ~1e299 periodic images searched: it is
/// refused at once, naming the sphere. The same column 1e-4 m wide is computed, and its volume
/// is the column's.
#[test]
fn cell_far_longer_than_a_periodic_length_is_refused() {
    let positions = [[0.0, 0.0, 0.1]];
    let radii = [0.001];
    let column = |width: f64| TessInput {
        positions: &positions,
        radii: &radii,
        lo: [0.0, 0.0, -0.0182],
        hi: [width, width, 0.5462],
        periodic: [true, true, false],
    };
    let err = tessellate(&column(1e-300), &Filters::default()).unwrap_err();
    assert!(
        matches!(err, TessError::TooFar { index: 0, blocks } if blocks > 1e290),
        "{err}"
    );
    assert!(err.to_string().starts_with("sphere 0: "), "{err}");
    assert!(Tessellator::new(&column(1e-300)).unwrap().cell(0).is_none());
    let t = tessellate(&column(1e-4), &Filters::NONE).unwrap();
    let v = 1e-4 * 1e-4 * (0.5462 + 0.0182);
    assert!(
        (t.cells[0].volume / v - 1.0).abs() < 1e-9,
        "{}",
        t.cells[0].volume
    );
}
