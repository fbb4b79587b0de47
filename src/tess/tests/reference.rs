//! Tests against a brute-force reference cell, and edge cases: empty and degenerate cells,
//! tiny boxes, far walls, bad input, the CSV.

use super::*;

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
    // a neighbour may face the cell through two periodic images: then by area
    v.sort_by(|a, b| {
        format!("{:?}", a.0)
            .cmp(&format!("{:?}", b.0))
            .then(a.1.total_cmp(&b.1))
    });
    v
}

/// Asserts that cells `a` and `b` of sphere `i` have the same faces, their areas within
/// `tol(area)`.
fn assert_same_faces(i: usize, a: &Cell, b: &Cell, tol: impl Fn(f64) -> f64) {
    let (fa, fb) = (face_list(a), face_list(b));
    assert_eq!(fa.len(), fb.len(), "cell {i}: {fa:?} vs {fb:?}");
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(x.0, y.0, "cell {i}");
        assert!((x.1 - y.1).abs() < tol(x.1), "cell {i}: {x:?} vs {y:?}");
    }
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
            assert_same_faces(i, &a, &b, |_| 1e-9);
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
fn columns_to_far_walls_match_brute_force() {
    // two plate-like layers in a tall box: their outer cells are columns up to the far walls,
    // which take the bounding-box tests of the search
    let mut rng = Rng(57);
    let n = 240;
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let z0 = if k % 2 == 0 { 0.0 } else { 20.0 };
            [
                rng.range(0.0, 6.0),
                rng.range(0.0, 6.0),
                z0 + rng.range(0.0, 2.0),
            ]
        })
        .collect();
    let rad: Vec<f64> = (0..n)
        .map(|k| if k % 3 == 0 { 0.45 } else { 0.3 })
        .collect();
    let s = Set {
        pos,
        rad,
        lo: [0.0, 0.0, -5.0],
        hi: [6.0, 6.0, 60.0],
        periodic: [true, true, false],
    };
    let tz = Tessellator::new(&s.input()).unwrap();
    let mut tall = 0;
    for i in 0..n {
        let (a, b) = match (tz.cell(i), brute_cell(&s, i)) {
            (Some(a), Some(b)) => (a, b),
            (None, None) => continue,
            (a, b) => panic!("cell {i}: {} vs {}", a.is_some(), b.is_some()),
        };
        assert_same_faces(i, &a, &b, |area| 1e-9 * area.max(1.0));
        assert!((a.volume() - b.volume()).abs() < 1e-9 * b.volume().max(1.0));
        tall += (a.volume() > 10.0) as usize;
    }
    assert!(tall > 20, "{tall} column cells");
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
fn csv_rows_keep_their_order_and_bytes_on_any_thread_count() {
    // more cells than one formatting chunk holds, with distinct volumes
    let s = random_set(5000, 7, [true, true, false], true);
    let t = tessellate(&s.input(), &Filters::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("tessdev_csv_chunks_{}", std::process::id()));
    let ids: Vec<u64> = (0..t.cells.len() as u64).map(|k| 7 * k + 3).collect();
    let write_on = |threads: usize| {
        let path = dir.join(format!("cells.{threads}.csv"));
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| write_cells_csv(&path, &ids, &t))
            .unwrap();
        std::fs::read(&path).unwrap()
    };
    let one = write_on(1);
    assert_eq!(one, write_on(3));
    let text = String::from_utf8(one).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), t.cells.len());
    for ((row, id), c) in rows.iter().zip(&ids).zip(&t.cells) {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f[0], id.to_string());
        assert_eq!(f[1].parse::<f64>().unwrap().to_bits(), c.volume.to_bits());
        assert_eq!(f[10].parse::<f64>().unwrap().to_bits(), c.lffs.to_bits());
    }
    std::fs::remove_dir_all(&dir).unwrap();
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
        assert_same_faces(i, &a, &b, |_| 1e-9);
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
