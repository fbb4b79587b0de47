//! `fivefold tessellate` against Voro++ (`voro++ -r -px -py`) on the same spheres and box: every
//! cell's volume, face count and faces by edge count; and `fivefold bench voro`, which times the
//! two. Skips what needs `voro++` without it on `PATH` (CI installs Debian's, Voro++ 0.4.6).

use fivefold::export::on_path;
use fivefold::io::table::read_csv;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_fivefold");

/// One cell: volume, face count, and faces with 3 … 8 edges.
#[derive(Debug, PartialEq)]
struct Cell {
    volume: f64,
    faces: u32,
    by_edges: [u32; 6],
}

/// A bi-disperse packing on a jittered cubic lattice, `n × n × layers` spheres of spacing 1, in a
/// box periodic in x and y whose z range leaves empty room above the spheres (as a LAMMPS box
/// does above a top plate). Returns the spheres (x, y, z, r) and the box.
fn packing(n: usize, layers: usize, seed: u64) -> (Vec<[f64; 4]>, [[f64; 2]; 3]) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut spheres = Vec::new();
    for k in 0..layers {
        for j in 0..n {
            for i in 0..n {
                let jitter = |rng: &mut ChaCha8Rng| rng.gen_range(-0.3..0.3);
                let x = (i as f64 + 0.5 + jitter(&mut rng)).rem_euclid(n as f64);
                let y = (j as f64 + 0.5 + jitter(&mut rng)).rem_euclid(n as f64);
                let z = k as f64 + 0.5 + jitter(&mut rng);
                let r = if rng.gen_bool(0.5) { 0.35 } else { 0.455 };
                spheres.push([x, y, z, r]);
            }
        }
    }
    let top = layers as f64 + 3.0;
    (spheres, [[0.0, n as f64], [0.0, n as f64], [-0.25, top]])
}

fn write_inputs(dir: &Path, spheres: &[[f64; 4]], bx: &[[f64; 2]; 3]) -> (PathBuf, PathBuf) {
    let mut dump = format!(
        "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS pp pp ff\n",
        spheres.len()
    );
    for [lo, hi] in bx {
        writeln!(dump, "{lo} {hi}").unwrap();
    }
    dump.push_str("ITEM: ATOMS id type x y z radius\n");
    let mut pts = String::new();
    for (i, [x, y, z, r]) in spheres.iter().enumerate() {
        writeln!(dump, "{} 1 {x} {y} {z} {r}", i + 1).unwrap();
        writeln!(pts, "{} {x} {y} {z} {r}", i + 1).unwrap();
    }
    let (d, p) = (dir.join("dump.txt"), dir.join("pts.txt"));
    std::fs::write(&d, dump).unwrap();
    std::fs::write(&p, pts).unwrap();
    (d, p)
}

/// fivefold's cells with both filters off, so that every face of the radical cell counts.
fn fivefold_cells(dump: &Path, out: &Path) -> HashMap<u64, Cell> {
    let run = Command::new(BIN)
        .arg("tessellate")
        .arg(dump)
        .arg("--out")
        .arg(out)
        .args(["--min-face-area", "0", "--min-edge-length", "0"])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "tessellate failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let rows: Vec<CellRow> = read_csv(&out.join("cells.7.csv")).unwrap();
    rows.into_iter()
        .map(|r| {
            assert_eq!(
                r.empty, 0,
                "an empty cell where Voro++ has one: sphere {}",
                r.id
            );
            let cell = Cell {
                volume: r.volume,
                faces: r.faces,
                by_edges: [r.n3, r.n4, r.n5, r.n6, r.n7, r.n8],
            };
            (r.id, cell)
        })
        .collect()
}

/// The columns of `cells.<timestep>.csv` that are compared, read by name.
#[derive(serde::Deserialize)]
struct CellRow {
    id: u64,
    volume: f64,
    faces: u32,
    n3: u32,
    n4: u32,
    n5: u32,
    n6: u32,
    n7: u32,
    n8: u32,
    empty: u8,
}

/// Voro++'s cells: `%i %v %s %A` is id, volume, face count and the faces' edge-count table.
fn voro_cells(voro: &Path, pts: &Path, bx: &[[f64; 2]; 3]) -> HashMap<u64, Cell> {
    let mut cmd = Command::new(voro);
    cmd.args(["-r", "-px", "-py", "-c", "%i %v %s %A"]);
    for [lo, hi] in bx {
        cmd.arg(lo.to_string()).arg(hi.to_string());
    }
    let run = cmd.arg(pts).output().unwrap();
    assert!(
        run.status.success(),
        "voro++ failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(pts.with_extension("txt.vol")).unwrap();
    text.lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let table: Vec<u32> = f[3..].iter().map(|t| t.parse().unwrap()).collect();
            let by_edges = std::array::from_fn(|k| table.get(k + 3).copied().unwrap_or(0));
            let cell = Cell {
                volume: f[1].parse().unwrap(),
                faces: f[2].parse().unwrap(),
                by_edges,
            };
            (f[0].parse().unwrap(), cell)
        })
        .collect()
}

#[test]
fn cells_agree_with_voro_plus_plus() {
    let Some(voro) = on_path("voro++") else {
        println!("skipped: no `voro++` on PATH (apt-get install voro++)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (spheres, bx) = packing(12, 10, 19);
    let (dump, pts) = write_inputs(dir.path(), &spheres, &bx);
    let ours = fivefold_cells(&dump, &dir.path().join("out"));
    let theirs = voro_cells(&voro, &pts, &bx);
    assert_eq!(ours.len(), spheres.len());
    assert_eq!(theirs.len(), spheres.len(), "Voro++ left cells out");
    let box_volume: f64 = bx.iter().map(|[lo, hi]| hi - lo).product();
    let total: f64 = ours.values().map(|c| c.volume).sum();
    assert!(
        (total - box_volume).abs() < 1e-9 * box_volume,
        "cells fill {total} of a {box_volume} box"
    );
    let mut worst: f64 = 0.0;
    for (id, c) in &ours {
        let v = &theirs[id];
        // Voro++ prints six significant digits.
        let rel = (c.volume - v.volume).abs() / c.volume;
        worst = worst.max(rel);
        assert!(
            rel < 1e-5,
            "cell {id}: volume {} against Voro++'s {}",
            c.volume,
            v.volume
        );
        assert_eq!(
            (c.faces, c.by_edges),
            (v.faces, v.by_edges),
            "cell {id}: faces and faces by edge count (3 … 8)"
        );
    }
    println!(
        "{} cells agree with Voro++: worst volume difference {worst:.1e} (relative)",
        ours.len()
    );
}

#[test]
fn bench_voro_compares_the_same_cells_and_states_its_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let (spheres, bx) = packing(12, 10, 3);
    let (dump, _) = write_inputs(dir.path(), &spheres, &bx);
    let bench = |args: &[&str], path: Option<&str>| bench_voro(dir.path(), args, path);
    let d = dump.to_str().unwrap();
    // Refusals that need no Voro++: too few rounds, and no `voro++` to be found.
    let (ok, text) = bench(&["--dump", d, "--rounds", "5"], None);
    assert!(!ok && text.contains("--rounds 5"), "{text}");
    let (ok, text) = bench(&["--dump", d], Some(""));
    assert!(!ok && text.contains("no `voro++` on PATH"), "{text}");
    if on_path("voro++").is_none() {
        println!("skipped the timed part: no `voro++` on PATH (apt-get install voro++)");
        return;
    }
    let (ok, text) = bench(&["--dump", d, "--rounds", "6"], None);
    assert!(ok, "{text}");
    assert!(
        text.contains(&format!("the same cells: {} volumes", spheres.len())),
        "{text}"
    );
    let worst: f64 = text
        .split("largest relative difference ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no volume difference in: {text}"));
    assert!(worst < 1e-5, "{text}");
    let verdict = text
        .lines()
        .find(|l| l.contains("round by round: median"))
        .unwrap_or_else(|| panic!("no ratio line in: {text}"));
    assert!(
        verdict.contains("interval for the median") && verdict.contains("target ≥ 10×"),
        "{verdict}"
    );
    // median [lo, hi] (coverage %): the interval holds the median, and 6 rounds give 96.9 %.
    let numbers: Vec<f64> = verdict
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter_map(|t| t.parse().ok())
        .collect();
    let [m, lo, hi, coverage] = numbers[..4] else {
        panic!("{verdict}")
    };
    assert!(0.0 < lo && lo <= m && m <= hi, "{verdict}");
    assert_eq!(coverage, 96.9, "{verdict}");
    // The box has room above the spheres: the box cut to them is timed too, on the same cells.
    assert!(
        text.contains(&format!(
            "cut box: the same cells: {} volumes",
            spheres.len()
        )),
        "{text}"
    );
    assert_eq!(text.matches("round by round: median").count(), 2, "{text}");
}

/// `fivefold bench voro` in `dir` with `args`, and `PATH` when given: success, and all it printed.
fn bench_voro(dir: &Path, args: &[&str], path: Option<&str>) -> (bool, String) {
    let mut c = Command::new(BIN);
    c.current_dir(dir).args(["bench", "voro"]).args(args);
    if let Some(p) = path {
        c.env("PATH", p);
    }
    let out = c.output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

#[test]
fn bench_voro_refuses_other_cells_and_several_frames() {
    // A stand-in `voro++` that writes every volume as 1 (its last argument is the input): the
    // benchmark must refuse to time different work. It needs no Voro++.
    use std::os::unix::fs::PermissionsExt as _;
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let stub = bin.join("voro++");
    std::fs::write(
        &stub,
        "#!/bin/sh\nfor last; do :; done\nawk '{print $1, $2, $3, $4, 1.0, $5}' \"$last\" > \"$last.vol\"\n",
    )
    .unwrap();
    std::fs::set_permissions(&stub, std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let (spheres, bx) = packing(12, 10, 5);
    let (dump, _) = write_inputs(dir.path(), &spheres, &bx);
    let (ok, text) = bench_voro(dir.path(), &["--dump", dump.to_str().unwrap()], Some(&path));
    assert!(
        !ok && text.contains("the cells differ from Voro++'s"),
        "{text}"
    );
    assert!(!text.contains("round by round"), "timed anyway: {text}");
    // A dump of two frames is refused, with its name.
    let two = dir.path().join("two.txt");
    let one = std::fs::read_to_string(&dump).unwrap();
    std::fs::write(&two, one.repeat(2)).unwrap();
    let (ok, text) = bench_voro(dir.path(), &["--dump", two.to_str().unwrap()], Some(&path));
    assert!(!ok && text.contains("two.txt: 2 frames"), "{text}");
}
