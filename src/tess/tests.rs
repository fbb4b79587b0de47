//! Tests of the radical tessellation against lattices, Poisson–Voronoi
//! statistics, a brute-force reference and geometric invariants.

use super::cell::{Cell, Clip, Poly};
use super::*;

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
    let t = tz.run(&Filters::NONE);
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

/// Brute-force reference: cut the start box by all spheres and the periodic
/// images in −1..=1 on periodic axes.
fn brute_cell(s: &Set, i: usize) -> Option<Cell> {
    let xi = s.pos[i];
    let ri2 = s.rad[i] * s.rad[i];
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    let mut src = [FaceSource::Grain(i as u32); 6];
    for a in 0..3 {
        let l = s.hi[a] - s.lo[a];
        if s.periodic[a] {
            lo[a] = -0.5 * l;
            hi[a] = 0.5 * l;
        } else {
            lo[a] = s.lo[a] - xi[a];
            hi[a] = s.hi[a] - xi[a];
            src[2 * a] = FaceSource::Boundary {
                axis: a as u8,
                upper: false,
            };
            src[2 * a + 1] = FaceSource::Boundary {
                axis: a as u8,
                upper: true,
            };
        }
    }
    let mut p = Poly::default();
    p.reset_box(lo, hi, src);
    let r = |a: usize| if s.periodic[a] { -1..=1 } else { 0..=0 };
    for (j, xj) in s.pos.iter().enumerate() {
        for ix in r(0) {
            for iy in r(1) {
                for iz in r(2) {
                    if j == i && ix == 0 && iy == 0 && iz == 0 {
                        continue;
                    }
                    let sh = [ix, iy, iz];
                    let d: [f64; 3] =
                        std::array::from_fn(|a| xj[a] + sh[a] as f64 * (s.hi[a] - s.lo[a]) - xi[a]);
                    let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    let rhs = 0.5 * (d2 + ri2 - s.rad[j] * s.rad[j]);
                    match p.clip(d, rhs, 1e-11 * d2.sqrt(), FaceSource::Grain(j as u32)) {
                        Clip::Empty => return None,
                        Clip::Failed => panic!("brute force clip failed"),
                        _ => {}
                    }
                }
            }
        }
    }
    Some(Cell::from_poly(i, xi, s.rad[i], &p))
}

fn face_list(c: &Cell) -> Vec<(FaceSource, f64)> {
    let mut v: Vec<(FaceSource, f64)> = c
        .faces
        .iter()
        .filter(|f| f.area > 1e-12)
        .map(|f| (f.source, f.area))
        .collect();
    v.sort_by(|a, b| format!("{:?}", a.0).cmp(&format!("{:?}", b.0)));
    v
}

#[test]
fn matches_brute_force() {
    for (seed, bidisperse) in [(21, false), (22, true), (23, true)] {
        let mut s = random_set(200, seed, [true, true, false], bidisperse);
        // keep positions strictly inside (random_set is in [0, l))
        for p in &mut s.pos {
            p[2] = p[2].clamp(1e-3, s.hi[2] - 1e-3);
        }
        let tz = Tessellator::new(&s.input()).unwrap();
        for i in 0..s.pos.len() {
            let a = tz.cell(i).expect("non-empty");
            let b = brute_cell(&s, i).expect("non-empty");
            let fa = face_list(&a);
            let fb = face_list(&b);
            assert_eq!(fa.len(), fb.len(), "cell {i}: {fa:?} vs {fb:?}");
            for (x, y) in fa.iter().zip(&fb) {
                assert_eq!(x.0, y.0, "cell {i}");
                assert!((x.1 - y.1).abs() < 1e-9, "cell {i}: {x:?} vs {y:?}");
            }
            assert!((a.volume() - b.volume()).abs() < 1e-9);
        }
    }
}

#[test]
fn power_property() {
    let mut s = random_set(400, 31, [true, false, true], true);
    let mut rng = Rng(32);
    for r in &mut s.rad {
        *r = rng.range(0.1, 0.8);
    }
    let tz = Tessellator::new(&s.input()).unwrap();
    let cells: Vec<Option<Cell>> = (0..s.pos.len()).map(|i| tz.cell(i)).collect();
    let l: [f64; 3] = std::array::from_fn(|a| s.hi[a] - s.lo[a]);
    let mut checked = 0;
    for _ in 0..3000 {
        let q: [f64; 3] = std::array::from_fn(|a| rng.range(s.lo[a], s.hi[a]));
        // least power over all spheres and images
        let mut best = (f64::INFINITY, 0usize, [0.0; 3]);
        let mut second = f64::INFINITY;
        for (j, x) in s.pos.iter().enumerate() {
            for ix in -1..=1 {
                for iz in -1..=1 {
                    let sh = [ix as f64 * l[0], 0.0, iz as f64 * l[2]];
                    let d: [f64; 3] = std::array::from_fn(|a| q[a] - x[a] - sh[a]);
                    let pw = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - s.rad[j] * s.rad[j];
                    if pw < best.0 {
                        second = best.0;
                        best = (pw, j, sh);
                    } else if pw < second {
                        second = pw;
                    }
                }
            }
        }
        if second - best.0 < 1e-9 {
            continue;
        }
        let (_, j, sh) = best;
        let c = cells[j].as_ref().expect("winner has a cell");
        let qq: [f64; 3] = std::array::from_fn(|a| q[a] - sh[a]);
        assert!(c.contains(qq, 1e-9), "point {q:?} should be in cell {j}");
        // and in no other cell (the other cells' images are not tried, so
        // only check the home images)
        for (k, ck) in cells.iter().enumerate() {
            if k != j
                && let Some(ck) = ck
            {
                assert!(!ck.contains(qq, -1e-9), "point {q:?} also in cell {k}");
            }
        }
        checked += 1;
    }
    assert!(checked > 2900);
}

#[test]
fn empty_cell_inside_big_sphere() {
    let mut s = random_set(300, 41, [true, true, false], false);
    s.pos[0] = [3.0, 3.0, 3.0];
    s.rad[0] = 1.5;
    s.pos[1] = [3.2, 3.0, 3.1];
    s.rad[1] = 0.1;
    // coincident equal spheres: the lower index keeps the cell
    s.pos[3] = s.pos[2];
    let t = tessellate(&s.input(), &Filters::default()).unwrap();
    assert!(t.empty_cells.contains(&1), "{:?}", t.empty_cells);
    assert!(t.empty_cells.contains(&3));
    assert!(!t.cells[2].empty);
    assert!(t.cells[1].empty && t.cells[1].volume == 0.0);
    assert!(t.cells[1].packing_fraction.is_infinite());
    assert!((volume_sum(&t) / s.box_volume() - 1.0).abs() < 1e-10);
    assert!(compute_cell(&s.input(), 1).is_none());
    let sm = summarize(&t, |_| true);
    assert_eq!(sm.empty, t.empty_cells.len());
}

#[test]
fn tiny_periodic_boxes() {
    // one sphere in a periodic box: the cell is the box, faces with itself
    let pos = [[0.3, 0.2, 0.9]];
    let rad = [0.1];
    let input = TessInput {
        positions: &pos,
        radii: &rad,
        lo: [0.0; 3],
        hi: [1.0, 2.0, 3.0],
        periodic: [true; 3],
    };
    let t = tessellate(&input, &Filters::NONE).unwrap();
    assert!((t.cells[0].volume - 6.0).abs() < 1e-12);
    assert_eq!(t.cells[0].faces, 6);
    assert_eq!(t.cells[0].neighbours, vec![0; 6]);
    // single bcc conventional cell (2 spheres)
    let s = bcc(1);
    let t = tessellate(&s.input(), &Filters::NONE).unwrap();
    check_all_index(&t, BCC, "bcc 1x1x1");
    // fcc 2x2x2
    let t = tessellate(&fcc(2).input(), &Filters::NONE).unwrap();
    check_all_index(&t, FCC, "fcc 2x2x2");
}

#[test]
fn dilute_slab_with_far_wall() {
    // a thin layer at the bottom of a tall box: top cells reach the far wall
    let mut rng = Rng(51);
    let n = 2000;
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            [
                rng.range(0.0, 20.0),
                rng.range(0.0, 20.0),
                rng.range(0.0, 3.0),
            ]
        })
        .collect();
    let rad: Vec<f64> = (0..n).map(|_| rng.range(0.3, 0.4)).collect();
    let input = TessInput {
        positions: &pos,
        radii: &rad,
        lo: [0.0; 3],
        hi: [20.0, 20.0, 200.0],
        periodic: [true, true, false],
    };
    let t = tessellate(&input, &Filters::default()).unwrap();
    let v = volume_sum(&t);
    assert!((v / (20.0 * 20.0 * 200.0) - 1.0).abs() < 1e-10);
    assert!(t.cells.iter().filter(|c| c.touches_boundary).count() > 100);
}

#[test]
fn input_errors() {
    let pos = [[0.5, 0.5, 0.5], [0.5, 0.5, 1.5]];
    let rad = [0.1, 0.1];
    let mut input = TessInput {
        positions: &pos,
        radii: &rad,
        lo: [0.0; 3],
        hi: [1.0; 3],
        periodic: [true, true, false],
    };
    assert!(matches!(
        tessellate(&input, &Filters::NONE),
        Err(TessError::OutsideBox {
            index: 1,
            axis: 2,
            ..
        })
    ));
    input.periodic = [true; 3];
    let t = tessellate(&input, &Filters::NONE).unwrap();
    assert!(!t.empty_cells.is_empty(), "wrapped onto the same point");
    let bad = [0.1, -1.0];
    input.radii = &bad;
    assert!(matches!(
        tessellate(&input, &Filters::NONE),
        Err(TessError::BadRadius { index: 1, .. })
    ));
    input.radii = &rad[..1];
    assert!(matches!(
        tessellate(&input, &Filters::NONE),
        Err(TessError::LengthMismatch { .. })
    ));
    let nan = [[f64::NAN, 0.0, 0.0], [0.0; 3]];
    input.positions = &nan;
    input.radii = &rad;
    assert!(matches!(
        tessellate(&input, &Filters::NONE),
        Err(TessError::NonFinitePosition { index: 0 })
    ));
    let empty = tessellate(
        &TessInput {
            positions: &[],
            radii: &[],
            lo: [0.0; 3],
            hi: [1.0; 3],
            periodic: [false; 3],
        },
        &Filters::NONE,
    )
    .unwrap();
    assert!(empty.cells.is_empty());
}

#[test]
fn csv_and_index_string() {
    let t = tessellate(&bcc(2).input(), &Filters::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("tessdev_csv_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cells.csv");
    let ids: Vec<u64> = (100..100 + t.cells.len() as u64).collect();
    write_cells_csv(&path, &ids, &t).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "id,volume,phi_local,faces,n3,n4,n5,n6,n7,n8,lffs,neighbours,touches_boundary,empty"
    );
    let first: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(first[0], "100");
    assert_eq!(&first[3..10], &["14", "0", "6", "0", "8", "0", "0"]);
    assert_eq!(first[11], "14");
    assert_eq!(text.lines().count(), 1 + t.cells.len());
    assert!(!dir.join("cells.csv.tmp").exists());
    assert!(write_cells_csv(&path, &ids[1..], &t).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
    let c = CellStats {
        index: [1, 2, 3, 4, 0, 5, 0, 0],
        ..CellStats::default()
    };
    assert_eq!(voronoi_index_string(&c), "<1,2,3,4,0,5>");
}

#[test]
fn simple_cubic_and_degenerate_subsets() {
    // simple cubic: 8 cells meet at each vertex, every plane passes through
    // existing vertices
    let s = lattice(&[[0.0; 3]], [1.0; 3], [6; 3], [0.0; 3]);
    let t = tessellate(&s.input(), &Filters::NONE).unwrap();
    check_all_index(&t, [0, 6, 0, 0, 0, 0, 0, 0], "sc");
    // random half of a simple cubic lattice, exact coordinates: massively
    // co-spherical, many coincident vertices and coplanar faces
    for (seed, periodic) in [(61, [true; 3]), (62, [true, true, false])] {
        let mut rng = Rng(seed);
        let mut full = lattice(&[[0.0; 3]], [1.0; 3], [8; 3], [0.5; 3]);
        full.periodic = periodic;
        let keep: Vec<bool> = (0..full.pos.len()).map(|_| rng.f64() < 0.5).collect();
        let mut k = keep.iter();
        full.pos.retain(|_| *k.next().unwrap());
        full.rad.truncate(full.pos.len());
        invariants(&full, false);
    }
}

#[test]
fn near_degenerate_lattice_matches_brute_force() {
    // fcc with 1e-7 jitter: every 4-valent vertex splits into tiny features,
    // the search order must not change the cell
    let b = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut s = lattice(&b, [1.0; 3], [4, 4, 4], [0.0, 0.0, 0.25]);
    s.periodic = [true, true, false];
    s.perturb(1e-7, 1.0, 71);
    let tz = Tessellator::new(&s.input()).unwrap();
    let mut total = 0.0;
    for i in 0..s.pos.len() {
        let a = tz.cell(i).expect("non-empty");
        let b = brute_cell(&s, i).expect("non-empty");
        let fa = face_list(&a);
        let fb = face_list(&b);
        assert_eq!(fa.len(), fb.len(), "cell {i}");
        for (x, y) in fa.iter().zip(&fb) {
            assert_eq!(x.0, y.0, "cell {i}");
            assert!((x.1 - y.1).abs() < 1e-9, "cell {i}: {x:?} vs {y:?}");
        }
        assert_eq!(a.euler_characteristic(), 2);
        total += a.volume();
    }
    assert!((total / s.box_volume() - 1.0).abs() < 1e-10);
}

#[test]
fn jitter_at_tolerance_scale() {
    // features of the size of the plane tolerance: topology may go either
    // way, but cells must stay closed, consistent and space-filling
    for (k, rel) in [1e-13, 1e-12, 1e-11, 1e-10].into_iter().enumerate() {
        let mut s = fcc(4);
        s.perturb(rel, 1.0, 80 + k as u64);
        invariants(&s, false);
        let t = tessellate(&s.input(), &Filters::default()).unwrap();
        check_all_index(&t, FCC, "fcc jittered");
        let mut s = bcc(4);
        s.perturb(rel, 1.0, 90 + k as u64);
        invariants(&s, false);
        let t = tessellate(&s.input(), &Filters::default()).unwrap();
        check_all_index(&t, BCC, "bcc jittered");
    }
}

#[test]
fn dual_measure_matches_face_loops() {
    // generic (jittered), exact lattice (copied vertices) and bounded inputs
    let mut sets = vec![
        random_set(400, 11, [true, true, false], true),
        random_set(300, 12, [true; 3], false),
        fcc(3),
    ];
    let mut f = fcc(3);
    f.perturb(1e-7, 1.0, 5);
    sets.push(f);
    for s in &sets {
        let t = Tessellator::new(&s.input()).unwrap();
        for filters in [Filters::default(), Filters::NONE] {
            let mut a = Scratch::default();
            let mut b = Scratch::default();
            for i in 0..t.len() {
                let x = t.stats(i, &filters, &mut a, false);
                let y = t.stats(i, &filters, &mut b, true);
                assert_eq!(x.1, y.1, "cell {i}");
                let (x, y) = (x.0, y.0);
                assert_eq!(x.volume.to_bits(), y.volume.to_bits(), "cell {i}");
                assert_eq!(x.area.to_bits(), y.area.to_bits(), "cell {i}");
                assert_eq!(x, y, "cell {i}");
            }
        }
    }
}
