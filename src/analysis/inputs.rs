//! What `fivefold analyze` reads: LAMMPS text dumps (every frame), fivefold run folders
//! holding `snap.*.bin` snapshots, `timeseries.csv` and, when the run measured it,
//! `energy.csv`, and folders of an exported LAMMPS run (`fivefold export lammps`: its dumps,
//! `timeseries.csv` and `scene.toml`).
//!
//! Dumps carry no roles: the wall types are given or detected ([`crate::io::roles`]) and the
//! decision is returned for the command to state. Their material is the seed's unless the
//! dump's folder holds the `scene.toml` an export wrote.

use crate::dem::Material;
use crate::energy::{EnergyRow, read_energy};
use crate::io::dump::DumpFrame;
use crate::io::roles::{TypeRoles, decide_roles};
use crate::observe::{SeriesRow, read_series};
use crate::snapshot::Snapshot;
use std::path::{Path, PathBuf};

/// The snapshots of all inputs in step order, the time-series rows, and for every input read
/// from dumps the roles decided for its types.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    pub snapshots: Vec<Snapshot>,
    pub series: Vec<SeriesRow>,
    pub energy: Vec<EnergyRow>,
    /// (input, roles, material source) per dump input.
    pub roles: Vec<(PathBuf, TypeRoles, String)>,
    /// What was assumed or dropped while reading, for the command to state.
    pub notes: Vec<String>,
}

impl Inputs {
    /// The time series when any input had one.
    pub fn series(&self) -> Option<&[SeriesRow]> {
        (!self.series.is_empty()).then_some(self.series.as_slice())
    }

    /// The energy series when any input had one.
    pub fn energy(&self) -> Option<&[EnergyRow]> {
        (!self.energy.is_empty()).then_some(self.energy.as_slice())
    }
}

/// Reads every input: a folder as a run folder, anything else as a dump. `walls` are the
/// wall types of dumps (detected when `None`).
pub fn load_inputs(inputs: &[PathBuf], walls: Option<&[u32]>) -> anyhow::Result<Inputs> {
    anyhow::ensure!(
        !inputs.is_empty(),
        "no inputs: give dump files or run folders"
    );
    // the same file or folder twice would count each of its snapshots twice
    let mut seen = std::collections::BTreeMap::new();
    for input in inputs {
        let key = std::fs::canonicalize(input).unwrap_or_else(|_| input.clone());
        if let Some(first) = seen.insert(key, input) {
            anyhow::bail!(
                "{} is given twice (also as {}): its snapshots would count twice",
                input.display(),
                first.display()
            );
        }
    }
    let mut all = Inputs::default();
    // where each snapshot came from, in the order of `all.snapshots`
    let mut sources = Vec::new();
    // each input with the index of its first snapshot
    let mut firsts = Vec::new();
    for input in inputs {
        let before = all.snapshots.len();
        if input.is_dir() {
            read_run_folder(input, walls, &mut all, &mut sources)?;
        } else {
            let frames = crate::io::dump::read_dump(input)?;
            all.notes
                .extend(crate::io::dump::flagless_note(input, &frames));
            let files = vec![input.clone(); frames.len()];
            add_dump_frames(input, &frames, &files, walls, &mut all, &mut sources)?;
        }
        if all.snapshots.len() > before {
            firsts.push((input.clone(), before));
        }
    }
    one_numbering(&mut all, &mut sources)?;
    note_differences(&mut all, &firsts);
    let mut pairs: Vec<(Snapshot, Source)> = std::mem::take(&mut all.snapshots)
        .into_iter()
        .zip(sources)
        .collect();
    // stable: snapshots of one step stay in input order
    pairs.sort_by_key(|(s, _)| s.step);
    let mut kept: Vec<(Snapshot, Source)> = Vec::with_capacity(pairs.len());
    for (s, src) in pairs {
        let Some((first, first_src)) = kept.last_mut().filter(|(p, _)| p.step == s.step) else {
            kept.push((s, src));
            continue;
        };
        let (a, b) = (first_src.file.display(), src.file.display());
        if let Err((id, what)) = same_spheres(first, &s) {
            let why = id.map_or(what.clone(), |id| format!("{} {what}", src.name(id)));
            anyhow::bail!(
                "{}",
                if first_src.file == src.file {
                    format!(
                        "{a}: step {} is given twice with different spheres ({why}): a restart that wrote the step again, or frames of different runs; remove one of the two frames",
                        s.step
                    )
                } else {
                    format!(
                        "step {} is given twice with different spheres ({a} and {b}: {why}): snapshots of different runs, or a restart that wrote the step again; leave one of them out",
                        s.step
                    )
                }
            );
        }
        let both = if first_src.file == src.file {
            format!("twice in {a}")
        } else {
            format!("{a} and {b}")
        };
        if src.exact && !first_src.exact {
            all.notes.push(format!(
                "step {} is given twice with the same spheres ({both}); it is analysed once, from {b} (full precision)",
                s.step
            ));
            *first = s;
            *first_src = src;
        } else {
            all.notes.push(format!(
                "step {} is given twice with the same spheres ({both}); it is analysed once, from {a}",
                s.step
            ));
        }
    }
    all.snapshots = kept.into_iter().map(|(s, _)| s).collect();
    Ok(all)
}

/// The file a snapshot was read from, and whether it holds the state at full precision (a
/// `snap.*.bin`) rather than as a dump's text.
#[derive(Clone, Debug)]
struct Source {
    file: PathBuf,
    exact: bool,
    /// a dump's first atom id (a snapshot's id is the dump's id minus it); 0 for a snapshot
    first_id: u64,
}

impl Source {
    /// How a person finds the sphere of snapshot id `id` in this source.
    fn name(&self, id: u32) -> String {
        if self.exact {
            format!("sphere id {id}")
        } else {
            format!("atom id {}", u64::from(id) + self.first_id)
        }
    }
}

/// Whether two snapshots of one step hold the same spheres at the same places, matched by id
/// in any order: every id in both, each centre coordinate within the larger of 1e-3 mean
/// diameters and 1e-5 of its value (minimum image), and radii within 1e-5 of each other. A
/// dump's text (LAMMPS's `%g`, six digits) rounds a coordinate by at most 5e-6 of its value,
/// and two different runs at one step differ far more. `Err` says what differs first.
fn same_spheres(a: &Snapshot, b: &Snapshot) -> Result<(), (Option<u32>, String)> {
    if a.len() != b.len() {
        return Err((None, format!("{} spheres against {}", a.len(), b.len())));
    }
    let d_mean = if a.is_empty() {
        0.0
    } else {
        2.0 * a.radius.iter().sum::<f64>() / a.len() as f64
    };
    let abs_tol = if d_mean.is_finite() {
        1e-3 * d_mean
    } else {
        0.0
    };
    // values that are not finite (and a radius that is not) leave only exact agreement
    let close = |x: f64, y: f64, d: f64, tol: f64| {
        x.to_bits() == y.to_bits() || (x.is_finite() && y.is_finite() && d.abs() <= tol)
    };
    let at: std::collections::HashMap<u32, usize> =
        a.ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    if at.len() != a.len() {
        return Err((
            None,
            "an id is repeated, so spheres cannot be matched".into(),
        ));
    }
    for (kb, &id) in b.ids.iter().enumerate() {
        let Some(&ka) = at.get(&id) else {
            return Err((Some(id), "is in one only".into()));
        };
        let (pa, pb) = (a.pos[ka], b.pos[kb]);
        let delta = a.domain.delta(pa, pb);
        let placed = (0..3).all(|k| {
            let tol = abs_tol.max(1e-5 * pa[k].abs().max(pb[k].abs()));
            close(pa[k], pb[k], delta[k], tol)
        });
        if !placed {
            return Err((
                Some(id),
                format!("lies {:.3e} m from its place in the other", delta.length()),
            ));
        }
        let (ra, rb) = (a.radius[ka], b.radius[kb]);
        if !close(ra, rb, ra - rb, 1e-5 * ra.abs()) {
            return Err((Some(id), format!("has radius {ra:e} m against {rb:e} m")));
        }
    }
    Ok(())
}

/// Gives every dump input one numbering: when any of them holds atom id 0, all of them keep
/// their ids as they are (a run's later dump, after atom 0 left, would otherwise be read as
/// numbered from 1 and its ids shifted by one against the earlier ones).
fn one_numbering(all: &mut Inputs, sources: &mut [Source]) -> anyhow::Result<()> {
    let mut from_zero: Vec<String> = sources
        .iter()
        .filter(|s| !s.exact && s.first_id == 0)
        .map(|s| s.file.display().to_string())
        .collect();
    if from_zero.is_empty() {
        return Ok(());
    }
    from_zero.dedup();
    for (snap, src) in all.snapshots.iter_mut().zip(sources.iter_mut()) {
        if src.exact || src.first_id == 0 {
            continue;
        }
        for id in &mut snap.ids {
            *id = id.checked_add(1).ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: timestep {}: atom id {} is beyond {}, the largest id fivefold keeps when another dump numbers atoms from 0",
                    src.file.display(),
                    snap.step,
                    u64::from(*id) + 1,
                    u32::MAX
                )
            })?;
        }
        src.first_id = 0;
    }
    all.notes.push(format!(
        "atom ids start from 0 in {}, so every dump's ids are kept as they are (LAMMPS numbers from 1, and fivefold's snapshot ids are its atom ids minus 1)",
        from_zero.join(", ")
    ));
    Ok(())
}

/// Notes where an input's first snapshot differs from the first input's in grain count,
/// periodic lengths or material: such inputs are read as one run, which the note lets a reader
/// question (atoms may leave a run, and a dump's material is assumed).
fn note_differences(all: &mut Inputs, firsts: &[(PathBuf, usize)]) {
    let Some(&(ref a, ka)) = firsts.first() else {
        return;
    };
    for (b, kb) in &firsts[1..] {
        let (s, t) = (&all.snapshots[ka], &all.snapshots[*kb]);
        let mut differs = Vec::new();
        if s.n_free != t.n_free {
            differs.push(format!("{} grains against {}", s.n_free, t.n_free));
        }
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let (la, lb) = (s.domain.length()[k], t.domain.length()[k]);
            let (pa, pb) = (s.domain.periodic[k], t.domain.periodic[k]);
            if pa != pb {
                differs.push(format!("{axis} periodic in one only"));
            } else if pa && la != lb {
                differs.push(format!(
                    "a periodic length in {axis} of {la} m against {lb} m"
                ));
            }
        }
        if s.material != t.material {
            differs.push("another material".into());
        }
        if !differs.is_empty() {
            all.notes.push(format!(
                "{} differs from {} ({}); they are analysed as one run",
                b.display(),
                a.display(),
                differs.join(", ")
            ));
        }
    }
}

/// The material of dumps in `dir`: its `scene.toml` (written by an export) or the seed's.
pub fn dump_material(dir: Option<&Path>) -> anyhow::Result<(Material, String)> {
    if let Some(dir) = dir {
        let p = dir.join("scene.toml");
        if p.exists() {
            let scene = crate::scene::Scene::load(&p)?;
            return Ok((scene.material(), format!("material from {}", p.display())));
        }
    }
    Ok((
        Material::SEED,
        "seed material (no scene.toml beside the dump)".into(),
    ))
}

/// Adds the snapshots of `frames` (read from `files`, one each) of the input `input`.
fn add_dump_frames(
    input: &Path,
    frames: &[DumpFrame],
    files: &[PathBuf],
    walls: Option<&[u32]>,
    all: &mut Inputs,
    sources: &mut Vec<Source>,
) -> anyhow::Result<()> {
    let roles =
        decide_roles(frames, walls).map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
    let dir = if input.is_dir() {
        Some(input)
    } else {
        input.parent()
    };
    let (material, source) = dump_material(dir)?;
    // LAMMPS numbers atoms from 1; a dump numbered from 0 keeps its ids as they are (and
    // `load_inputs` makes every dump input of a run follow one numbering)
    let first_id = u64::from(!frames.iter().any(|f| f.ids.contains(&0)));
    for (f, file) in frames.iter().zip(files) {
        check_ids(file, f, first_id)?;
        let s = super::dump::snapshot_from_dump_numbered(f, &material, &roles, first_id);
        check_images(input, &s)?;
        all.snapshots.push(s);
        sources.push(Source {
            file: file.clone(),
            exact: false,
            first_id,
        });
    }
    all.roles.push((input.to_path_buf(), roles, source));
    Ok(())
}

/// Refuses atom ids that a snapshot's 32-bit ids (the dump's id − `first_id`) cannot hold.
fn check_ids(file: &Path, f: &DumpFrame, first_id: u64) -> anyhow::Result<()> {
    let last = u64::from(u32::MAX) + first_id;
    if let Some(id) = f.ids.iter().find(|&&id| id > last) {
        anyhow::bail!(
            "{}: timestep {}: atom id {id} is beyond {last}, the largest id fivefold keeps",
            file.display(),
            f.timestep
        );
    }
    Ok(())
}

/// Most periodic images the widest coarse-graining of the claims may sum over. A LAMMPS 2D
/// dump whose periodic z is one grain thick needs about 300, one a hundredth of a grain thick
/// about 30,000.
const MAX_IMAGES: f64 = 1e5;

/// Refuses a frame whose grains are so large against a periodic length that the claims'
/// coarse-graining would sum over more than [`MAX_IMAGES`] images (a radius of 1e300 m in a
/// 0.2 m box would need ~1e602, and the analysis would never end).
fn check_images(input: &Path, s: &Snapshot) -> anyhow::Result<()> {
    // the analysis's own length unit (0 without grains: nothing to coarse-grain)
    let d_mean = super::grain::Slab::of(s).d_mean;
    let w = super::regions::WIDTHS.iter().copied().fold(0.0, f64::max);
    let sigma = w * d_mean;
    if !sigma.is_finite() {
        // a radius that is not finite: the analysis gives NaN for it, as before this check
        return Ok(());
    }
    let images = super::coarse::images(&super::coarse::Geometry::of_domain(&s.domain), sigma);
    anyhow::ensure!(
        images <= MAX_IMAGES,
        "{}: timestep {}: the widest coarse-graining ({w} mean diameters, {sigma:.3e} m) would sum over {images:.3e} periodic images of the box, more than {MAX_IMAGES:.0e}: the grains are far larger than a periodic length",
        input.display(),
        s.step
    );
    Ok(())
}

/// The dump files of an exported LAMMPS run in `dir` (`dump.*.txt`, `*.lammpstrj`), by name.
pub fn dump_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                (n.starts_with("dump.") && n.ends_with(".txt")) || n.ends_with(".lammpstrj")
            })
        })
        .collect();
    files.sort();
    Ok(files)
}

/// The folder's `snap.*.bin` snapshots (not the `.prev.bin` copies) in name order, or else its
/// dumps, and its `timeseries.csv` when there is one.
fn read_run_folder(
    input: &Path,
    walls: Option<&[u32]>,
    all: &mut Inputs,
    sources: &mut Vec<Source>,
) -> anyhow::Result<()> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(input)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with("snap.") && n.ends_with(".bin") && !n.ends_with(".prev.bin")
            })
        })
        .collect();
    files.sort();
    if files.is_empty() {
        let dumps = dump_files(input)?;
        anyhow::ensure!(
            !dumps.is_empty(),
            "{}: no snap.*.bin snapshots and no dump.*.txt / *.lammpstrj dumps in this folder",
            input.display()
        );
        let mut read = Vec::new();
        for d in &dumps {
            let frames = crate::io::dump::read_dump(d)?;
            all.notes.extend(crate::io::dump::flagless_note(d, &frames));
            read.extend(frames.into_iter().map(|f| (f, d.clone())));
        }
        // a step in two dumps is kept once or refused by `load_inputs`
        read.sort_by_key(|(f, _)| f.timestep);
        let (frames, files): (Vec<DumpFrame>, Vec<PathBuf>) = read.into_iter().unzip();
        add_dump_frames(input, &frames, &files, walls, all, sources)?;
    }
    for f in files {
        all.snapshots
            .push(crate::io::checkpoint::load::<Snapshot>(&f)?);
        sources.push(Source {
            file: f,
            exact: true,
            first_id: 0,
        });
    }
    let ts = input.join("timeseries.csv");
    if ts.exists() {
        all.series.extend(read_series(&ts)?);
    }
    let energy = input.join("energy.csv");
    if energy.exists() {
        all.energy.extend(read_energy(&energy)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Grains far larger than a periodic length are refused before any analysis, naming the
    /// file and the timestep; a dump periodic in z and one grain thick (LAMMPS 2D) is read.
    #[test]
    fn grains_far_larger_than_a_periodic_length_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let dump = |r: f64, z_len: f64| {
            format!(
                "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 {z_len}\n\
                 ITEM: ATOMS id type x y z radius\n1 1 0.25 0.5 0 {r}\n2 1 0.75 0.5 0 {r}\n"
            )
        };
        let huge = dir.path().join("huge.txt");
        std::fs::write(&huge, dump(1e300, 1.0)).unwrap();
        let e = load_inputs(&[huge], None).unwrap_err().to_string();
        assert!(
            e.contains("huge.txt: timestep 7: the widest coarse-graining (5 mean diameters")
                && e.contains("periodic images of the box, more than 1e5"),
            "{e}"
        );
        let thin = dir.path().join("thin.txt");
        std::fs::write(&thin, dump(0.05, 0.1)).unwrap();
        assert_eq!(load_inputs(&[thin], None).unwrap().snapshots.len(), 1);
        // (2⌈3σ/L⌉ + 1) a periodic axis: 5 × 5 × 31 for σ = 0.5 over 1 × 1 × 0.1
        let g = super::super::coarse::Geometry {
            lo: glam::DVec3::ZERO,
            len: glam::DVec3::new(1.0, 1.0, 0.1),
            periodic: [true, true, true],
        };
        assert_eq!(super::super::coarse::images(&g, 0.5), 775.0);
    }

    /// One input given twice, even under another spelling of its path, is refused.
    #[test]
    fn an_input_given_twice_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("d.txt");
        std::fs::write(
            &d,
            "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
             ITEM: ATOMS id type x y z radius\n1 1 0.5 0.5 0.5 0.1\n",
        )
        .unwrap();
        let other = dir.path().join(".").join("d.txt");
        let e = load_inputs(&[d.clone(), other], None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.txt is given twice (also as "), "{e}");
        assert_eq!(load_inputs(&[d], None).unwrap().snapshots.len(), 1);
    }

    fn frame(step: u64, x: f64, grains: usize) -> String {
        let mut t = format!(
            "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{grains}\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
             ITEM: ATOMS id type x y z radius\n"
        );
        for k in 0..grains {
            t += &format!("{} 1 {x} {} 0.5 0.05\n", k + 1, 0.1 + 0.2 * k as f64);
        }
        t
    }

    /// A step given twice is analysed once when both hold the same spheres (a restart's
    /// repeat, in any atom order, within text rounding), and refused when they differ, naming
    /// both files; inputs of different grain counts are read (atoms may leave a run).
    #[test]
    fn a_step_given_twice_is_read_once_or_refused() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: String| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let a = write("a.txt", frame(10, 0.5, 2) + &frame(20, 0.5, 2));
        // the repeat lists its atoms in the other order, rounded 1e-5 mean diameters away
        let shuffled = {
            let f = frame(20, 0.500001, 2);
            let (head, atoms) = f.split_at(f.find("radius\n").unwrap() + 7);
            let mut lines: Vec<&str> = atoms.lines().collect();
            lines.reverse();
            format!("{head}{}\n", lines.join("\n"))
        };
        let again = write("again.txt", shuffled + &frame(30, 0.5, 2));
        let all = load_inputs(&[a.clone(), again.clone()], None).unwrap();
        let steps: Vec<u64> = all.snapshots.iter().map(|s| s.step).collect();
        assert_eq!(steps, [10, 20, 30]);
        assert_eq!(all.notes.len(), 1, "{:?}", all.notes);
        assert!(
            all.notes[0].starts_with("step 20 is given twice with the same spheres (")
                && all.notes[0].contains("again.txt); it is analysed once, from "),
            "{:?}",
            all.notes
        );
        // the tolerance is 1e-3 mean diameters (1e-4 m) here: 5e-5 m passes, 2e-4 m does not
        let near = write("near.txt", frame(20, 0.50005, 2));
        assert_eq!(
            load_inputs(&[a.clone(), near], None)
                .unwrap()
                .snapshots
                .len(),
            2
        );
        let other = write("other.txt", frame(20, 0.5002, 2));
        let e = load_inputs(&[a.clone(), other], None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("step 20 is given twice with different spheres (")
                && e.contains("a.txt and ")
                && e.contains("other.txt: atom id 1 lies 2.000e-4 m from its place in the other): snapshots of different runs"),
            "{e}"
        );
        // far from 0, six digits round by more than 1e-3 diameters: 1e-5 of the value counts
        let far = |x: f64| {
            format!(
                "ITEM: TIMESTEP\n50\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n1000 1001\n0 1\n0 1\n\
                 ITEM: ATOMS id type x y z radius\n1 1 {x} 0.5 0.5 0.05\n"
            )
        };
        let full = write("full.txt", far(1000.5039));
        let rounded = write("rounded.txt", far(1000.5));
        assert_eq!(
            load_inputs(&[full, rounded], None).unwrap().snapshots.len(),
            1
        );
        let within = write("within.txt", frame(10, 0.5, 2) + &frame(10, 0.7, 2));
        let e = load_inputs(&[within], None).unwrap_err().to_string();
        assert!(
            e.contains("within.txt: step 10 is given twice with different spheres")
                && e.ends_with("remove one of the two frames"),
            "{e}"
        );
        let more = write("more.txt", frame(40, 0.5, 3));
        let all = load_inputs(&[a, more], None).unwrap();
        assert_eq!(all.snapshots.len(), 3);
        assert!(
            all.notes
                .iter()
                .any(|n| n.contains("more.txt differs from ")
                    && n.ends_with("a.txt (2 grains against 3); they are analysed as one run")),
            "{:?}",
            all.notes
        );
    }

    /// A run folder's full-precision snapshot is kept over a dump of the same state, whichever
    /// comes first.
    #[test]
    fn the_full_precision_snapshot_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let dump = dir.path().join("d.txt");
        std::fs::write(&dump, frame(20, 0.5, 2)).unwrap();
        let mut exact = load_inputs(std::slice::from_ref(&dump), None)
            .unwrap()
            .snapshots
            .remove(0);
        exact.pos[0].x = 0.500_01;
        let run = dir.path().join("run");
        std::fs::create_dir(&run).unwrap();
        crate::io::checkpoint::save(&run.join("snap.0000000020.bin"), &exact).unwrap();
        for inputs in [[dump.clone(), run.clone()], [run.clone(), dump.clone()]] {
            let all = load_inputs(&inputs, None).unwrap();
            assert_eq!(all.snapshots.len(), 1);
            assert_eq!(all.snapshots[0].pos[0].x, 0.500_01);
            assert!(
                all.notes
                    .iter()
                    .any(|n| n.contains("it is analysed once, from ")
                        && n.contains("snap.0000000020.bin")),
                "{:?}",
                all.notes
            );
        }
    }

    /// A dump numbered from 0 keeps its ids (with a line), one numbered from 1 (LAMMPS) takes
    /// id − 1, and ids a 32-bit snapshot id cannot hold are refused.
    #[test]
    fn dump_ids_from_0_or_1_are_kept_apart() {
        let dir = tempfile::tempdir().unwrap();
        let with_ids = |ids: [u64; 2]| {
            let p = dir.path().join(format!("ids-{}-{}.txt", ids[0], ids[1]));
            let text = frame(20, 0.5, 2)
                .replace("\n1 1 ", &format!("\n{} 1 ", ids[0]))
                .replace("\n2 1 ", &format!("\n{} 1 ", ids[1]));
            std::fs::write(&p, text).unwrap();
            load_inputs(&[p], None).map(|a| {
                let mut ids = a.snapshots[0].ids.clone();
                ids.sort_unstable();
                (ids, a.notes)
            })
        };
        let (ids, notes) = with_ids([1, 2]).unwrap();
        assert_eq!((ids, notes.len()), (vec![0, 1], 0));
        let (ids, notes) = with_ids([0, 1]).unwrap();
        assert_eq!(ids, [0, 1]);
        assert!(notes[0].starts_with("atom ids start from 0 in ") && notes[0].ends_with("ids-0-1.txt, so every dump's ids are kept as they are (LAMMPS numbers from 1, and fivefold's snapshot ids are its atom ids minus 1)"), "{notes:?}");
        assert_eq!(with_ids([1, 1 << 32]).unwrap().0, [0, u32::MAX]);
        let e = with_ids([1, (1 << 32) + 1]).unwrap_err().to_string();
        assert!(e.ends_with("timestep 20: atom id 4294967297 is beyond 4294967296, the largest id fivefold keeps"), "{e}");
        let e = with_ids([0, 1 << 32]).unwrap_err().to_string();
        assert!(
            e.ends_with("atom id 4294967296 is beyond 4294967295, the largest id fivefold keeps"),
            "{e}"
        );
    }

    /// One numbering for all dump inputs of a run: a later dump without atom 0 (it left the
    /// box) keeps its ids as the earlier one numbered from 0 does, so the same atom keeps its
    /// snapshot id, and its exact repeat is read once.
    #[test]
    fn dump_inputs_of_one_run_share_a_numbering() {
        let dir = tempfile::tempdir().unwrap();
        let three = frame(0, 0.5, 3)
            .replace("\n1 1 ", "\n0 1 ")
            .replace("\n2 1 ", "\n1 1 ")
            .replace("\n3 1 ", "\n2 1 ");
        let later = frame(1000, 0.5, 2);
        let a = dir.path().join("a.txt");
        std::fs::write(&a, three + &later).unwrap();
        let b = dir.path().join("b.txt");
        std::fs::write(&b, &later).unwrap();
        for inputs in [vec![a.clone(), b.clone()], vec![b.clone(), a.clone()]] {
            let all = load_inputs(&inputs, None).unwrap();
            assert_eq!(all.snapshots.len(), 2);
            let mut ids = all.snapshots[1].ids.clone();
            ids.sort_unstable();
            assert_eq!(ids, [1, 2]);
            assert!(
                all.notes
                    .iter()
                    .any(|n| n.starts_with("atom ids start from 0 in "))
            );
        }
    }

    /// A coordinate that is not finite matches only itself.
    #[test]
    fn a_coordinate_that_is_not_finite_matches_only_itself() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, x: &str| {
            let p = dir.path().join(name);
            std::fs::write(
                &p,
                frame(20, 0.5, 2).replacen("0.5 0.1 ", &format!("{x} 0.1 "), 1),
            )
            .unwrap();
            p
        };
        let (finite, inf) = (write("p.txt", "0.5"), write("q.txt", "inf"));
        for inputs in [[finite.clone(), inf.clone()], [inf.clone(), finite.clone()]] {
            let e = load_inputs(&inputs, None).unwrap_err().to_string();
            assert!(e.contains("atom id 1 lies "), "{e}");
        }
        let again = write("r.txt", "inf");
        assert_eq!(load_inputs(&[inf, again], None).unwrap().snapshots.len(), 1);
    }
}
