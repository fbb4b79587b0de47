//! `fivefold export lammps SCENE|CHECKPOINT --out DIR`: the case as a LAMMPS run folder.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    #[command(subcommand)]
    pub target: ExportTarget,
}

#[derive(clap::Subcommand, Debug)]
pub enum ExportTarget {
    /// A LAMMPS data file, input deck (pair_style granular, fix move plates with the servo,
    /// the stages), scene copy and README, from a scene or from a checkpoint (a case
    /// compacted here, sheared there).
    Lammps {
        /// Scene file (TOML), `default`, a checkpoint file (`checkpoint.bin`) or a run folder
        /// holding one.
        input: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Runs `fivefold export`.
pub fn run(a: &ExportArgs) -> Result<()> {
    let ExportTarget::Lammps { input, out } = &a.target;
    let state = load_state(input)?;
    let export = crate::export::export_lammps(&state)?;
    export.write_to(out).map_err(anyhow::Error::msg)?;
    println!(
        "exported step {} of {} ({} grains, {} plate spheres) to {}: mpirun -np N lmp -in in.fivefold",
        state.world.step,
        state.scene_file,
        state.world.n_free,
        state.world.pos.len() - state.world.n_free,
        out.display()
    );
    for d in &export.departures {
        println!("  differs from fivefold: {d}");
    }
    Ok(())
}

/// The state of a scene (built fresh), a checkpoint file, or a run folder's checkpoint.
pub fn load_state(input: &str) -> Result<crate::run::RunState> {
    use crate::scene::{DEFAULT_SCENE, DEFAULT_SCENE_FILE, Scene};
    let path = Path::new(input);
    if input == "default" {
        let scene = Scene::parse(DEFAULT_SCENE, DEFAULT_SCENE_FILE)?;
        return Ok(crate::run::start(&scene, DEFAULT_SCENE_FILE, DEFAULT_SCENE)?.0);
    }
    if path.is_dir() {
        let r = crate::run::resume_dir(path).map_err(|e| match e {
            // the resume's advice (run without --resume) does not fit an export
            crate::run::ResumeError::Nothing { dir } => anyhow::anyhow!(
                "nothing to export in {dir}: it holds no checkpoint.bin; give a scene file, a checkpoint, or a run folder that has written one"
            ),
            e => e.into(),
        })?;
        if let Some(why) = &r.refused {
            eprintln!("{why}; exporting {} instead", r.file.display());
        }
        return Ok(r.state);
    }
    if path.extension().is_some_and(|e| e == "bin") {
        return Ok(crate::run::resume(path)?);
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    // a dump holds positions but no scene (material, plates, driving): say so, not a TOML error
    if text.trim_start().starts_with("ITEM:") {
        anyhow::bail!(
            "{}: a LAMMPS dump, which holds no scene (material, plates, driving) to export; give a scene file, a checkpoint or a run folder",
            path.display()
        );
    }
    let scene = Scene::parse(&text, input)?;
    Ok(crate::run::start(&scene, input, &text)?.0)
}

#[cfg(test)]
mod tests {
    /// A dump given to `export` is named as a dump, not met with a TOML error.
    #[test]
    fn a_dump_is_refused_as_a_dump() {
        let dir = tempfile::tempdir().unwrap();
        let dump = dir.path().join("dump.5.txt");
        std::fs::write(&dump, "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n0\n").unwrap();
        let e = super::load_state(dump.to_str().unwrap())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.ends_with("dump.5.txt: a LAMMPS dump, which holds no scene (material, plates, driving) to export; give a scene file, a checkpoint or a run folder"),
            "{e}"
        );
        // a folder without a checkpoint gets advice for an export, not for a resume
        let e = super::load_state(dir.path().to_str().unwrap())
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("nothing to export in "), "{e}");
        assert!(!e.contains("--resume"), "{e}");
    }
}
