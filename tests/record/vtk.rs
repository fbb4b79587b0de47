//! VTK files for ParaView: frames written by the run's series and the tessellation's cells,
//! read back with the real VTK reader (python3 `vtk`, `vtkXMLPolyDataReader`) and checked
//! against the snapshot they came from.

use super::snapshot;
use fivefold::record::vtk::{
    CELL_ARRAYS, CONTACT_ARRAYS, Collection, GRAIN_ARRAYS, PLATE_ARRAYS, SERIES, VtkSeries,
};
use fivefold::snapshot::Snapshot;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};

/// Prints every `.vtp` the arguments name (or a `.pvd` lists) as lines:
/// `FILE path points verts lines polys`, then `ARRAY point|cell name components tuples values…`;
/// for a `.pvd`, `PVD time file` per DataSet (parsed as XML) before its files.
const READER: &str = r#"
import sys, os, xml.etree.ElementTree as ET
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
def dump(path):
    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    if r.GetErrorCode() != 0:
        sys.exit("reader error %d on %s" % (r.GetErrorCode(), path))
    d = r.GetOutput()
    print("FILE", os.path.basename(path), d.GetNumberOfPoints(), d.GetNumberOfVerts(),
          d.GetNumberOfLines(), d.GetNumberOfPolys())
    pts = d.GetPoints()
    if pts is not None:
        print("ARRAY points xyz 3", d.GetNumberOfPoints(),
              " ".join(repr(v) for k in range(d.GetNumberOfPoints()) for v in pts.GetPoint(k)))
    for kind, data in (("point", d.GetPointData()), ("cell", d.GetCellData())):
        for a in range(data.GetNumberOfArrays()):
            arr = data.GetArray(a)
            nc, nt = arr.GetNumberOfComponents(), arr.GetNumberOfTuples()
            vals = [repr(float(arr.GetComponent(t, c))) for t in range(nt) for c in range(nc)]
            print("ARRAY", kind, arr.GetName(), nc, nt, " ".join(vals))
for p in sys.argv[1:]:
    if p.endswith(".pvd"):
        root = ET.parse(p).getroot()
        assert root.get("type") == "Collection", root.attrib
        for ds in root.iter("DataSet"):
            print("PVD", ds.get("timestep"), ds.get("file"))
            dump(os.path.join(os.path.dirname(p), ds.get("file")))
    else:
        dump(p)
"#;

/// One file as the VTK reader saw it.
#[derive(Debug, Default)]
struct Read {
    counts: [usize; 4],
    /// (point|cell|points, name) → (components, values)
    arrays: BTreeMap<(String, String), (usize, Vec<f64>)>,
}

impl Read {
    fn get(&self, kind: &str, name: &str) -> &[f64] {
        &self.arrays[&(kind.to_string(), name.to_string())].1
    }
    fn names(&self, kind: &str) -> Vec<String> {
        self.arrays
            .keys()
            .filter(|(k, _)| k == kind)
            .map(|(_, n)| n.clone())
            .collect()
    }
}

/// Whether python3 with `vtk` is here (CI installs it; a local run without it skips).
fn have_vtk() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import vtkmodules.vtkIOXML"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        let why = "python3 with the `vtk` package is missing; install it with `pip install vtk`";
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI=true and {why}");
        }
        eprintln!("skipped: {why}");
    }
    ok
}

/// The files (and `.pvd` entries) the VTK reader reads from `paths`.
fn read_back(paths: &[&Path]) -> (BTreeMap<String, Read>, Vec<(f64, String)>) {
    let out = Command::new("python3")
        .arg("-c")
        .arg(READER)
        .args(paths)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "VTK reader failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut files = BTreeMap::new();
    let mut pvd = Vec::new();
    let mut current = String::new();
    for line in String::from_utf8(out.stdout).unwrap().lines() {
        let w: Vec<&str> = line.split(' ').collect();
        match w[0] {
            "PVD" => pvd.push((w[1].parse().unwrap(), w[2].to_string())),
            "FILE" => {
                current = w[1].to_string();
                let c = [w[2], w[3], w[4], w[5]].map(|x| x.parse().unwrap());
                files.insert(
                    current.clone(),
                    Read {
                        counts: c,
                        ..Default::default()
                    },
                );
            }
            "ARRAY" => {
                let (nc, nt): (usize, usize) = (w[3].parse().unwrap(), w[4].parse().unwrap());
                let vals: Vec<f64> = w[5..]
                    .iter()
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse().unwrap())
                    .collect();
                assert_eq!(vals.len(), nc * nt, "{line}");
                let f = files.get_mut(&current).unwrap();
                f.arrays
                    .insert((w[1].to_string(), w[2].to_string()), (nc, vals));
            }
            _ => panic!("unexpected reader line {line}"),
        }
    }
    (files, pvd)
}

fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
}

/// Names and lengths of every array of one file against the expected list (the module's
/// documented lists, so that they say what the files hold).
fn check_arrays(r: &Read, kind: &str, expected: &[(&str, u32)], tuples: usize) {
    let mut want: Vec<String> = expected.iter().map(|(n, _)| n.to_string()).collect();
    want.sort();
    assert_eq!(r.names(kind), want);
    for &(name, nc) in expected {
        let nc = nc as usize;
        let (c, v) = &r.arrays[&(kind.to_string(), name.to_string())];
        assert_eq!((*c, v.len()), (nc, nc * tuples), "{kind} array {name}");
    }
}

fn check_frame(files: &BTreeMap<String, Read>, s: &Snapshot) {
    let n = s.n_free;
    let g = &files[&VtkSeries::file_name("grains", s.step)];
    assert_eq!(g.counts, [n, n, 0, 0]);
    check_arrays(g, "point", &GRAIN_ARRAYS, n);
    let xyz = g.get("points", "xyz");
    let vel = g.get("point", "velocity");
    let omega = g.get("point", "omega");
    let coordination = g.get("point", "coordination");
    let lffs = g.get("point", "lffs");
    let faces: Vec<f64> = (0..n)
        .map(|i| {
            (3..=10)
                .map(|k| g.get("point", &format!("voronoi_n{k}"))[i])
                .sum()
        })
        .collect();
    for i in 0..n {
        for k in 0..3 {
            assert!(close(xyz[3 * i + k], s.pos[i][k]));
            assert!(close(vel[3 * i + k], s.vel[i][k]));
            assert!(close(omega[3 * i + k], s.omega[i][k]));
        }
        assert!(close(g.get("point", "radius")[i], s.radius[i]));
        assert_eq!(g.get("point", "id")[i], f64::from(s.ids[i]));
        let z = s
            .contacts
            .iter()
            .filter(|c| c.i as usize == i || c.j as usize == i)
            .count();
        assert_eq!(coordination[i], z as f64, "grain {i}");
        // A cell between neighbours in a lattice: faces, and a share of pentagons in [0, 1].
        assert!(faces[i] >= 4.0, "grain {i}: {} faces", faces[i]);
        assert!(
            (0.0..=1.0).contains(&lffs[i]),
            "grain {i}: LFFS {}",
            lffs[i]
        );
    }
    assert!(g.get("point", "E_el").iter().all(|&e| e > 0.0));

    let p = &files[&VtkSeries::file_name("plates", s.step)];
    let m = s.len() - n;
    assert_eq!(p.counts, [m, m, 0, 0]);
    check_arrays(p, "point", &PLATE_ARRAYS, m);
    assert_eq!(p.get("point", "plate")[0], f64::from(s.body[n]) - 1.0);

    let c = &files[&VtkSeries::file_name("contacts", s.step)];
    let grain: Vec<_> = s
        .contacts
        .iter()
        .filter(|c| (c.i as usize) < n || (c.j as usize) < n)
        .collect();
    assert!(
        grain.len() < s.contacts.len(),
        "plate–plate contacts are left out"
    );
    assert_eq!(c.counts, [2 * grain.len(), 0, grain.len(), 0]);
    check_arrays(c, "cell", &CONTACT_ARRAYS, grain.len());
    let mean = grain.iter().map(|c| c.normal_force).sum::<f64>() / grain.len() as f64;
    let strong = c.get("cell", "strong");
    for (k, ct) in grain.iter().enumerate() {
        assert!(close(c.get("cell", "F_n")[k], ct.normal_force));
        assert_eq!(strong[k], f64::from(u8::from(ct.normal_force > mean)));
        assert_eq!(c.get("cell", "id_j")[k], f64::from(s.ids[ct.j as usize]));
    }
    assert!(strong.contains(&1.0) && strong.contains(&0.0));
}

#[test]
fn a_run_series_reads_back_in_vtk_as_the_snapshots_it_came_from() {
    if !have_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let frames = [snapshot(0, 1), snapshot(400, 2)];
    let mut series = VtkSeries::open(dir.path(), 0).unwrap();
    for s in &frames {
        series.write_frame(s).unwrap();
    }
    assert_eq!(series.frames(), 2);
    let pvds: Vec<_> = SERIES
        .map(|k| dir.path().join(format!("{k}.pvd")))
        .into_iter()
        .collect();
    let paths: Vec<&Path> = pvds.iter().map(|p| p.as_path()).collect();
    let (files, pvd) = read_back(&paths);
    assert_eq!(files.len(), 6);
    assert_eq!(pvd.len(), 6);
    for (k, s) in frames.iter().enumerate() {
        check_frame(&files, s);
        assert_eq!(pvd[k], (s.time, VtkSeries::file_name("grains", s.step)));
    }
    // Nothing half-written is left.
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "{name}");
    }
    // A run resumed at step 100 keeps the frame of step 0, drops that of step 400, and adds
    // its own.
    let mut resumed = VtkSeries::open(dir.path(), 100).unwrap();
    resumed.write_frame(&snapshot(200, 4)).unwrap();
    let kept = Collection::open(&pvds[0], |_| true).unwrap();
    let steps: Vec<&str> = kept.entries.iter().map(|(_, f)| f.as_str()).collect();
    assert_eq!(steps, ["grains_0000000000.vtp", "grains_0000000200.vtp"]);
}

#[test]
fn tessellate_vtk_writes_the_cells_as_polygons_with_their_values() {
    if !have_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let s = snapshot(7, 3);
    let dump = dir.path().join("dump.txt");
    std::fs::write(&dump, fivefold::io::dump_text(&s)).unwrap();
    let out = dir.path().join("tess");
    fivefold::cmd::tessellate::run(&fivefold::cmd::tessellate::TessellateArgs {
        dump: dump.clone(),
        out: out.clone(),
        min_face_area: 0.01,
        min_edge_length: 0.05,
        vtk: true,
        walls: None,
    })
    .unwrap();
    let (files, pvd) = read_back(&[&out.join("cells.pvd")]);
    assert_eq!(pvd, vec![(7.0, "cells.7.vtp".to_string())]);
    let c = &files["cells.7.vtp"];
    let faces = c.counts[3];
    assert!(faces >= 4 * s.n_free, "{faces} faces");
    assert_eq!(c.counts[..3], [c.counts[0], 0, 0]);
    check_arrays(c, "cell", &CELL_ARRAYS, faces);
    // Every grain (dump ids 1..=n_free) has its cell, plate spheres none; each face carries
    // its cell's LFFS and volume as the radical tessellation of the snapshot gives them.
    let t =
        fivefold::analysis::grain::tessellation(&s, &fivefold::tess::Filters::default()).unwrap();
    let ids = c.get("cell", "id");
    let mut seen = std::collections::BTreeSet::new();
    for (k, &id) in ids.iter().enumerate() {
        let i = id as usize - 1;
        assert!(i < s.n_free, "face {k} of sphere id {id}");
        seen.insert(i);
        assert!((c.get("cell", "lffs")[k] - t.cells[i].lffs).abs() < 1e-9);
        assert!((c.get("cell", "volume")[k] - t.cells[i].volume).abs() < 1e-9 * t.cells[i].volume);
        assert!(c.get("cell", "edges")[k] >= 3.0);
    }
    assert_eq!(seen.len(), s.n_free);
}

#[test]
fn run_vtk_writes_a_frame_series_that_a_resume_continues() {
    use fivefold::cmd::run::{RunArgs, run};
    let dir = tempfile::tempdir().unwrap();
    let args = |steps: u64, resume: bool| RunArgs {
        out: Some(dir.path().to_path_buf()),
        steps: Some(steps),
        quiet: true,
        resume,
        vtk: Some(Some(100)),
        ..Default::default()
    };
    run(args(200, false)).unwrap();
    run(args(100, true)).unwrap();
    for kind in SERIES {
        let c = Collection::open(&dir.path().join(format!("vtk/{kind}.pvd")), |_| true).unwrap();
        let files: Vec<String> = (0..4)
            .map(|k| VtkSeries::file_name(kind, 100 * k))
            .collect();
        assert_eq!(
            c.entries.iter().map(|(_, f)| f.clone()).collect::<Vec<_>>(),
            files
        );
        assert!(
            c.entries.windows(2).all(|w| w[0].0 < w[1].0),
            "{:?}",
            c.entries
        );
        assert_eq!(c.entries[0].0, 0.0);
        for f in &files {
            assert!(dir.path().join("vtk").join(f).is_file(), "{f}");
        }
    }
}

#[test]
fn the_scene_key_vtk_every_writes_frames_without_the_flag() {
    use fivefold::cmd::run::{RunArgs, run};
    let text =
        fivefold::scene::DEFAULT_SCENE.replace("dump_every = 0", "dump_every = 0\nvtk_every = 150");
    assert_ne!(text, fivefold::scene::DEFAULT_SCENE);
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, &text).unwrap();
    run(RunArgs {
        scene: Some(scene),
        out: Some(dir.path().join("out")),
        steps: Some(300),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let c = Collection::open(&dir.path().join("out/vtk/contacts.pvd"), |_| true).unwrap();
    let files: Vec<&str> = c.entries.iter().map(|(_, f)| f.as_str()).collect();
    assert_eq!(
        files,
        [
            "contacts_0000000000.vtp",
            "contacts_0000000150.vtp",
            "contacts_0000000300.vtp"
        ]
    );
    // A misspelt key is refused, naming it.
    let bad = fivefold::scene::Scene::parse(
        &fivefold::scene::DEFAULT_SCENE.replace("dump_every = 0", "vtk_evry = 5"),
        "bad.toml",
    )
    .unwrap_err();
    assert!(format!("{bad:#}").contains("vtk_evry"), "{bad:#}");
}
