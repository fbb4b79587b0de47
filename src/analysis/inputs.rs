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
    for input in inputs {
        if input.is_dir() {
            read_run_folder(input, walls, &mut all)?;
        } else {
            let frames = crate::io::dump::read_dump(input)?;
            add_dump_frames(input, &frames, walls, &mut all)?;
        }
    }
    all.snapshots.sort_by_key(|s| s.step);
    Ok(all)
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

fn add_dump_frames(
    input: &Path,
    frames: &[DumpFrame],
    walls: Option<&[u32]>,
    all: &mut Inputs,
) -> anyhow::Result<()> {
    let roles =
        decide_roles(frames, walls).map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
    let dir = if input.is_dir() {
        Some(input)
    } else {
        input.parent()
    };
    let (material, source) = dump_material(dir)?;
    for f in frames {
        let s = super::snapshot_from_dump(f, &material, &roles);
        check_images(input, &s)?;
        all.snapshots.push(s);
    }
    all.roles.push((input.to_path_buf(), roles, source));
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
fn read_run_folder(input: &Path, walls: Option<&[u32]>, all: &mut Inputs) -> anyhow::Result<()> {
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
        let mut frames = Vec::new();
        for d in &dumps {
            frames.extend(crate::io::dump::read_dump(d)?);
        }
        frames.sort_by_key(|f| f.timestep);
        frames.dedup_by_key(|f| f.timestep);
        add_dump_frames(input, &frames, walls, all)?;
    }
    for f in files {
        all.snapshots
            .push(crate::io::checkpoint::load::<Snapshot>(&f)?);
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
}
