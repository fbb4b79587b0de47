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
use crate::io::same::{Precision, Spheres, same_spheres};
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
    note_interleaving(&mut all, &firsts);
    let snapshots = std::mem::take(&mut all.snapshots);
    all.snapshots = one_per_step(snapshots, sources, &mut all.notes)?;
    Ok(all)
}

/// The snapshots in step order with each step once: a step given twice with the same spheres
/// is kept once (the full-precision copy where there is one) with a note; with different
/// spheres it is refused, naming both files.
fn one_per_step(
    snapshots: Vec<Snapshot>,
    sources: Vec<Source>,
    notes: &mut Vec<String>,
) -> anyhow::Result<Vec<Snapshot>> {
    let mut pairs: Vec<(Snapshot, Source)> = snapshots.into_iter().zip(sources).collect();
    // stable: snapshots of one step stay in input order
    pairs.sort_by_key(|(s, _)| s.step);
    let mut kept: Vec<(Snapshot, Source)> = Vec::with_capacity(pairs.len());
    for (s, src) in pairs {
        let Some((first, first_src)) = kept.last_mut().filter(|(p, _)| p.step == s.step) else {
            kept.push((s, src));
            continue;
        };
        let (a, b) = (first_src.file.display(), src.file.display());
        let one_file = first_src.file == src.file;
        if let Err((id, what)) = same_snapshot_spheres(first, &s) {
            let why = match id {
                Some(id) => format!("{} {what}", src.name(id)),
                None => what,
            };
            if one_file {
                anyhow::bail!(
                    "{a}: step {} is given twice with different spheres ({why}): a restart that wrote the step again, or frames of different runs; remove one of the two frames",
                    s.step
                );
            }
            anyhow::bail!(
                "step {} is given twice with different spheres ({a} and {b}: {why}): snapshots of different runs, or a restart that wrote the step again; leave one of them out",
                s.step
            );
        }
        let both = if one_file {
            format!("twice in {a}")
        } else {
            format!("{a} and {b}")
        };
        let from = if src.exact && !first_src.exact {
            let from = format!("{b} (full precision)");
            *first = s;
            *first_src = src;
            from
        } else {
            a.to_string()
        };
        notes.push(format!(
            "step {} is given twice with the same spheres ({both}); it is analysed once, from {from}",
            first.step
        ));
    }
    Ok(kept.into_iter().map(|(s, _)| s).collect())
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

/// Whether two snapshots of one step hold the same spheres ([`same_spheres`]'s rule, in the
/// first one's box); `Err` names the first sphere that differs, by snapshot id.
fn same_snapshot_spheres(a: &Snapshot, b: &Snapshot) -> Result<(), (Option<u32>, String)> {
    let ids = |s: &Snapshot| s.ids.iter().map(|&id| u64::from(id)).collect::<Vec<_>>();
    let (ids_a, ids_b) = (ids(a), ids(b));
    fn spheres<'a>(s: &'a Snapshot, ids: &'a [u64]) -> Spheres<'a> {
        Spheres {
            ids,
            pos: &s.pos,
            radii: &s.radius,
            kinds: None,
        }
    }
    // one of them may be a dump's six-digit text, the other a full-precision snapshot
    same_spheres(
        &a.domain,
        spheres(a, &ids_a),
        spheres(b, &ids_b),
        Precision::SixDigits,
    )
    .map(|_| ())
    // a snapshot id is a u32, and so is the id of a difference
    .map_err(|d| (d.id.and_then(|id| u32::try_from(id).ok()), d.what))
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

/// Notes, in one line, the inputs whose steps fall between another input's at steps that one
/// lacks: two runs written at other intervals would be mixed into one series without it. A
/// pair that shares a step is one run ([`one_per_step`] compares that step), and an input of
/// one step (a run folder's dump beside its snapshots) is left out.
fn note_interleaving(all: &mut Inputs, firsts: &[(PathBuf, usize)]) {
    let steps: Vec<Vec<u64>> = (0..firsts.len())
        .map(|k| {
            let end = firsts.get(k + 1).map_or(all.snapshots.len(), |f| f.1);
            let mut steps: Vec<u64> = all.snapshots[firsts[k].1..end]
                .iter()
                .map(|s| s.step)
                .collect();
            steps.sort_unstable();
            steps.dedup();
            steps
        })
        .collect();
    // whether any of `b` lies strictly inside `a`'s span
    let inside = |a: &[u64], b: &[u64]| match (a.first(), a.last()) {
        (Some(&lo), Some(&hi)) => b.iter().any(|&t| lo < t && t < hi),
        _ => false,
    };
    let span = |s: &[u64]| format!("{}–{}", s[0], s[s.len() - 1]);
    let mut pairs = Vec::new();
    for i in 0..firsts.len() {
        for j in i + 1..firsts.len() {
            let (a, b) = (&steps[i], &steps[j]);
            let shared = a.iter().any(|t| b.binary_search(t).is_ok());
            if a.len() < 2 || b.len() < 2 || shared || !(inside(a, b) || inside(b, a)) {
                continue;
            }
            pairs.push(format!(
                "{} ({}) and {} ({})",
                firsts[i].0.display(),
                span(a),
                firsts[j].0.display(),
                span(b)
            ));
        }
    }
    if !pairs.is_empty() {
        all.notes.push(format!(
            "the steps of {} interleave without a step in common; they are analysed as one run: if they are different runs, analyse each alone",
            pairs.join(", of ")
        ));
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
mod tests;
