//! VTK files for ParaView: XML PolyData (`.vtp`, written by `vtkio`, raw binary, no
//! compression) and `.pvd` collections that give every file its simulated time.
//!
//! A run's frames go to `<out>/vtk/` as three series, one reader each in ParaView (open the three
//! `.pvd` together), as DEM exporters commonly split them:
//!
//! | collection     | files                   | geometry                               | data |
//! |----------------|-------------------------|----------------------------------------|------|
//! | `grains.pvd`   | `grains_<step>.vtp`     | one point (and vertex cell) per grain  | point data [`GRAIN_ARRAYS`] |
//! | `plates.pvd`   | `plates_<step>.vtp`     | one point per glued plate sphere       | point data [`PLATE_ARRAYS`] |
//! | `contacts.pvd` | `contacts_<step>.vtp`   | one line per contact that involves a grain, from i's centre along the minimum-image branch vector (so a contact across a periodic boundary sticks out of the box on i's side) | cell data [`CONTACT_ARRAYS`] |
//!
//! The per-grain values are those of [`crate::analysis::grain::grain_fields`] (one radical
//! tessellation per frame, default filters); LFFS and φ_local are NaN for an empty cell. The
//! Voronoi index is eight integer arrays `voronoi_n3` … `voronoi_n10` (faces with 3 … 10 edges).
//! Strong contacts are those above the mean normal force of the grain contacts (the SFN/WFN split
//! of [`crate::analysis::network`]).
//!
//! Every file is written whole to `FILE.tmp` and renamed; each collection is rewritten after
//! each frame, so a reader never sees a half-written file and a killed run leaves a valid series.

use crate::analysis::grain::{FieldOptions, GrainFields, Slab, grain_fields};
use crate::analysis::network::{grain_contacts, networks};
use crate::io::atomic_write;
use crate::snapshot::Snapshot;
use crate::tess::{Cell, CellStats};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataSet, IOBuffer, PolyDataPiece, Version, VertexNumbers, Vtk,
};

/// Point-data arrays of `grains_<step>.vtp` (name, components).
pub const GRAIN_ARRAYS: [(&str, u32); 21] = [
    ("id", 1),
    ("radius", 1),
    ("species", 1),
    ("velocity", 3),
    ("omega", 3),
    ("spin", 1),
    ("lffs", 1),
    ("phi_local", 1),
    ("voronoi_n3", 1),
    ("voronoi_n4", 1),
    ("voronoi_n5", 1),
    ("voronoi_n6", 1),
    ("voronoi_n7", 1),
    ("voronoi_n8", 1),
    ("voronoi_n9", 1),
    ("voronoi_n10", 1),
    ("coordination", 1),
    ("dE_k", 1),
    ("E_el", 1),
    ("shear_rate", 1),
    ("z", 1),
];

/// Point-data arrays of `plates_<step>.vtp`.
pub const PLATE_ARRAYS: [(&str, u32); 4] =
    [("id", 1), ("radius", 1), ("plate", 1), ("velocity", 3)];

/// Cell-data arrays of `contacts_<step>.vtp` (one value per line).
pub const CONTACT_ARRAYS: [(&str, u32); 9] = [
    ("F_n", 1),
    ("F_t", 1),
    ("F", 3),
    ("strong", 1),
    ("F_n_over_mean", 1),
    ("overlap", 1),
    ("E_el", 1),
    ("id_i", 1),
    ("id_j", 1),
];

/// Cell-data arrays of the tessellation's `cells.<timestep>.vtp` (one value per face).
pub const CELL_ARRAYS: [(&str, u32); 6] = [
    ("id", 1),
    ("lffs", 1),
    ("volume", 1),
    ("phi_local", 1),
    ("faces", 1),
    ("edges", 1),
];

fn scalars(name: &str, data: impl Into<IOBuffer>) -> Attribute {
    Attribute::scalars(name, 1).with_data(data)
}

fn vectors(name: &str, v: impl Iterator<Item = glam::DVec3>) -> Attribute {
    Attribute::vectors(name).with_data(v.flat_map(|x| x.to_array()).collect::<Vec<f64>>())
}

fn i32s(v: impl Iterator<Item = u32>) -> Vec<i32> {
    v.map(|x| i32::try_from(x).unwrap_or(i32::MAX)).collect()
}

/// One vertex cell per point, so that ParaView's Surface representation draws them.
fn vertex_cells(n: usize) -> VertexNumbers {
    VertexNumbers::XML {
        connectivity: (0..n as u64).collect(),
        offsets: (1..=n as u64).collect(),
    }
}

/// The grains of `s` with the per-grain fields `f` (of the same snapshot).
pub fn grains_piece(s: &Snapshot, f: &GrainFields) -> PolyDataPiece {
    let n = s.n_free.min(s.len());
    let mut point = vec![
        scalars("id", i32s(s.ids[..n].iter().copied())),
        scalars("radius", s.radius[..n].to_vec()),
        scalars("species", i32s(s.species().into_iter().map(u32::from))),
        vectors("velocity", f.vel.iter().copied()),
        vectors("omega", f.omega.iter().copied()),
        scalars("spin", f.spin.clone()),
        scalars("lffs", f.lffs.clone()),
        scalars("phi_local", f.phi.clone()),
    ];
    for k in 0..8 {
        point.push(scalars(
            &format!("voronoi_n{}", k + 3),
            i32s(f.voronoi.iter().map(|v| v[k])),
        ));
    }
    point.extend([
        scalars("coordination", i32s(f.coordination.iter().copied())),
        scalars("dE_k", f.dek.clone()),
        scalars("E_el", f.elastic.clone()),
        scalars("shear_rate", f.shear_rate.clone()),
        scalars("z", f.z.clone()),
    ]);
    PolyDataPiece {
        points: IOBuffer::F64(s.pos[..n].iter().flat_map(|p| p.to_array()).collect()),
        verts: Some(vertex_cells(n)),
        data: Attributes {
            point,
            cell: Vec::new(),
        },
        ..Default::default()
    }
}

/// The glued plate spheres of `s`.
pub fn plates_piece(s: &Snapshot) -> PolyDataPiece {
    let r = s.n_free.min(s.len())..s.len();
    let m = r.len();
    let plate = s.body[r.clone()]
        .iter()
        .map(|&b| i32::from(b) - 1)
        .collect::<Vec<i32>>();
    PolyDataPiece {
        points: IOBuffer::F64(s.pos[r.clone()].iter().flat_map(|p| p.to_array()).collect()),
        verts: Some(vertex_cells(m)),
        data: Attributes {
            point: vec![
                scalars("id", i32s(s.ids[r.clone()].iter().copied())),
                scalars("radius", s.radius[r.clone()].to_vec()),
                scalars("plate", plate),
                vectors("velocity", s.vel[r].iter().copied()),
            ],
            cell: Vec::new(),
        },
        ..Default::default()
    }
}

/// The contacts of `s` that involve a grain, as lines.
pub fn contacts_piece(s: &Snapshot) -> PolyDataPiece {
    let cs: Vec<_> = grain_contacts(s).collect();
    let threshold = networks(s, Slab::of(s).volume()).threshold;
    let mut points = Vec::with_capacity(6 * cs.len());
    for c in &cs {
        let a = s.pos[c.i as usize];
        points.extend(a.to_array());
        points.extend((a + c.branch).to_array());
    }
    let m = cs.len() as u64;
    let rel = |f: f64| {
        if threshold > 0.0 {
            f / threshold
        } else {
            f64::NAN
        }
    };
    PolyDataPiece {
        points: IOBuffer::F64(points),
        lines: Some(VertexNumbers::XML {
            connectivity: (0..2 * m).collect(),
            offsets: (1..=m).map(|k| 2 * k).collect(),
        }),
        data: Attributes {
            point: Vec::new(),
            cell: vec![
                scalars("F_n", cs.iter().map(|c| c.normal_force).collect::<Vec<_>>()),
                scalars(
                    "F_t",
                    cs.iter()
                        .map(|c| c.tangential_force().length())
                        .collect::<Vec<_>>(),
                ),
                vectors("F", cs.iter().map(|c| c.force)),
                scalars(
                    "strong",
                    cs.iter()
                        .map(|c| i32::from(c.normal_force > threshold))
                        .collect::<Vec<_>>(),
                ),
                scalars(
                    "F_n_over_mean",
                    cs.iter().map(|c| rel(c.normal_force)).collect::<Vec<_>>(),
                ),
                scalars("overlap", cs.iter().map(|c| c.overlap).collect::<Vec<_>>()),
                scalars(
                    "E_el",
                    cs.iter().map(|c| c.elastic_energy).collect::<Vec<_>>(),
                ),
                scalars("id_i", i32s(cs.iter().map(|c| s.ids[c.i as usize]))),
                scalars("id_j", i32s(cs.iter().map(|c| s.ids[c.j as usize]))),
            ],
        },
        ..Default::default()
    }
}

/// The faces of radical cells as polygons, each face carrying its cell's values: `cells` pairs
/// each cell's geometry (unfiltered faces, as the tessellation computed them) with its
/// statistics (after the filters) and the sphere's id.
pub fn cells_piece<'a>(
    cells: impl IntoIterator<Item = (&'a Cell, &'a CellStats, u64)>,
) -> PolyDataPiece {
    let mut points = Vec::new();
    let mut connectivity = Vec::new();
    let mut offsets = Vec::new();
    let (mut id, mut lffs, mut volume, mut phi, mut faces, mut edges) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for (cell, st, sid) in cells {
        let base = (points.len() / 3) as u64;
        points.extend(cell.vertices.iter().flatten().copied());
        for face in &cell.faces {
            connectivity.extend(face.vertices.iter().map(|&v| base + u64::from(v)));
            offsets.push(connectivity.len() as u64);
            id.push(i64::try_from(sid).unwrap_or(i64::MAX));
            lffs.push(st.lffs);
            volume.push(st.volume);
            phi.push(st.packing_fraction);
            faces.push(i32::try_from(st.faces).unwrap_or(i32::MAX));
            edges.push(i32::try_from(face.vertices.len()).unwrap_or(i32::MAX));
        }
    }
    PolyDataPiece {
        points: IOBuffer::F64(points),
        polys: Some(VertexNumbers::XML {
            connectivity,
            offsets,
        }),
        data: Attributes {
            point: Vec::new(),
            cell: vec![
                scalars("id", id),
                scalars("lffs", lffs),
                scalars("volume", volume),
                scalars("phi_local", phi),
                scalars("faces", faces),
                scalars("edges", edges),
            ],
        },
        ..Default::default()
    }
}

/// The `.vtp` text of one piece (XML, raw data base64-encoded, little endian).
pub fn vtp_bytes(piece: PolyDataPiece, title: &str) -> Result<Vec<u8>> {
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: title.to_string(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    let mut out = Vec::new();
    vtk.write_xml(&mut out)
        .map_err(|e| anyhow::anyhow!("VTK encoding of {title}: {e}"))?;
    Ok(out)
}

/// Writes one piece to `path` (atomically).
pub fn write_vtp(path: &Path, piece: PolyDataPiece) -> Result<()> {
    let title = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let bytes = vtp_bytes(piece, &title)?;
    atomic_write(path, &bytes).with_context(|| format!("{}: cannot write", path.display()))
}

/// A `.pvd` collection: file names (relative to the collection's folder) with their times.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Collection {
    pub path: PathBuf,
    pub entries: Vec<(f64, String)>,
}

impl Collection {
    /// The collection at `path`, with the entries an earlier run left there that `keep` accepts
    /// (by file name); none when the file does not exist. A file this module did not write is
    /// refused.
    pub fn open(path: &Path, keep: impl Fn(&str) -> bool) -> Result<Collection> {
        let mut c = Collection {
            path: path.to_path_buf(),
            entries: Vec::new(),
        };
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(c),
            Err(e) => return Err(e).with_context(|| format!("{}: cannot read", path.display())),
        };
        for (k, line) in text.lines().enumerate() {
            if !line.trim_start().starts_with("<DataSet") {
                continue;
            }
            let (Some(t), Some(f)) = (attribute(line, "timestep"), attribute(line, "file")) else {
                anyhow::bail!(
                    "{}:{}: a DataSet without timestep or file",
                    path.display(),
                    k + 1
                );
            };
            let t: f64 = t.parse().with_context(|| {
                format!(
                    "{}:{}: timestep {t:?} is not a number",
                    path.display(),
                    k + 1
                )
            })?;
            if keep(f) {
                c.entries.push((t, f.to_string()));
            }
        }
        Ok(c)
    }

    /// Adds (or replaces) the entry of `file`, keeping the entries in time order.
    pub fn push(&mut self, time: f64, file: &str) {
        self.entries.retain(|(_, f)| f != file);
        self.entries.push((time, file.to_string()));
        self.entries.sort_by(|a, b| a.0.total_cmp(&b.0));
    }

    pub fn text(&self) -> String {
        let mut t = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (time, file) in &self.entries {
            t += &format!(
                "    <DataSet timestep=\"{time}\" group=\"\" part=\"0\" file=\"{file}\"/>\n"
            );
        }
        t += "  </Collection>\n</VTKFile>\n";
        t
    }

    /// Writes the collection (atomically).
    pub fn write(&self) -> Result<()> {
        atomic_write(&self.path, self.text().as_bytes())
            .with_context(|| format!("{}: cannot write", self.path.display()))
    }
}

/// The value of `name="…"` in one XML line.
fn attribute<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = line.find(&key)? + key.len();
    let len = line[start..].find('"')?;
    Some(&line[start..start + len])
}

/// The step in a frame file name `<kind>_<step>.vtp`.
fn step_of(file: &str) -> Option<u64> {
    file.strip_suffix(".vtp")?.rsplit('_').next()?.parse().ok()
}

/// The three series of a run's folder.
pub const SERIES: [&str; 3] = ["grains", "plates", "contacts"];

/// A run's VTK series in one folder.
#[derive(Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    collections: Vec<Collection>,
    frames: u64,
}

impl VtkSeries {
    /// The series in `dir`, keeping the frames an earlier run wrote up to `step` (a resumed run
    /// goes on from its checkpoint's step; frames past it are dropped from the collections and
    /// overwritten as the run reaches them again).
    pub fn open(dir: &Path, step: u64) -> Result<VtkSeries> {
        let collections = SERIES
            .iter()
            .map(|k| {
                Collection::open(&dir.join(format!("{k}.pvd")), |f| {
                    step_of(f).is_some_and(|s| s <= step)
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(VtkSeries {
            dir: dir.to_path_buf(),
            collections,
            frames: 0,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Frames written by this series object.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The file of series `kind` at `step`.
    pub fn file_name(kind: &str, step: u64) -> String {
        format!("{kind}_{step:010}.vtp")
    }

    /// Writes the three files of one snapshot and adds them to the collections.
    pub fn write_frame(&mut self, s: &Snapshot) -> Result<()> {
        let fields = grain_fields(s, &FieldOptions::default())?;
        let pieces = [grains_piece(s, &fields), plates_piece(s), contacts_piece(s)];
        for ((kind, piece), c) in SERIES.iter().zip(pieces).zip(&mut self.collections) {
            let file = Self::file_name(kind, s.step);
            write_vtp(&self.dir.join(&file), piece)?;
            c.push(s.time, &file);
            c.write()?;
        }
        self.frames += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collection_round_trips_and_keeps_what_it_is_told() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("grains.pvd");
        let mut c = Collection::open(&p, |_| true).unwrap();
        assert!(c.entries.is_empty());
        c.push(0.5, &VtkSeries::file_name("grains", 500));
        c.push(0.1, &VtkSeries::file_name("grains", 100));
        c.push(0.1, &VtkSeries::file_name("grains", 100));
        c.write().unwrap();
        let back = Collection::open(&p, |_| true).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.entries[0], (0.1, "grains_0000000100.vtp".into()));
        let kept = Collection::open(&p, |f| step_of(f).is_some_and(|s| s <= 200)).unwrap();
        assert_eq!(kept.entries.len(), 1);
    }

    #[test]
    fn collection_with_a_bad_time_is_refused_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.pvd");
        std::fs::write(
            &p,
            "<VTKFile>\n<DataSet timestep=\"soon\" file=\"a_1.vtp\"/>\n",
        )
        .unwrap();
        let e = format!("{:#}", Collection::open(&p, |_| true).unwrap_err());
        assert!(e.contains("x.pvd:2") && e.contains("soon"), "{e}");
    }
}
