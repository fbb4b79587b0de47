//! Handing a case to another engine: `fivefold export lammps` writes a LAMMPS data file, an
//! input deck that reproduces SPEC §2 and the stages, and a README ([`lammps`]). The library
//! builds the files as text; the command writes them.

pub mod lammps;
pub mod lammps_deck;

pub use lammps::{ExportError, LammpsExport, export_lammps, law_mapping};

/// The file `name` in a folder of `PATH`, when there is one.
pub fn on_path(name: &str) -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// The `lmp` executable on `PATH` (LAMMPS), when there is one that runs.
pub fn find_lmp() -> Option<std::path::PathBuf> {
    let exe = on_path("lmp")?;
    let ok = std::process::Command::new(&exe)
        .arg("-h")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(exe)
}

/// `mpirun` on `PATH`, when there is one.
pub fn find_mpirun() -> Option<std::path::PathBuf> {
    on_path("mpirun")
}
