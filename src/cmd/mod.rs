//! The command line: the clap [`Cli`], one file per subcommand, and the dispatch. Flags,
//! progress bars and printing live here and nowhere below.

pub mod analyze;
pub mod bench;
mod bench_scaling;
mod bench_voro;
pub mod convergence;
pub mod export;
#[cfg(feature = "gui")]
pub mod gui;
pub mod packings;
pub mod progress;
#[cfg(feature = "render")]
pub mod render;
pub mod run;
pub mod tessellate;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

pub use bench::BenchArgs;
#[cfg(feature = "render")]
pub use render::RenderArgs;
pub use run::RunArgs;
pub use tessellate::TessellateArgs;

#[derive(Parser, Debug)]
#[command(
    name = "fivefold",
    version,
    about = "Plane shear of frictional spheres: DEM, radical tessellation, analysis, rendering"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scene headless (the embedded default when no file is given).
    Run(RunArgs),
    /// Error of the analytic benchmarks against theory for several time steps, with wall time.
    Convergence {
        /// Output folder for convergence.csv.
        #[arg(long, default_value = "out/convergence")]
        out: PathBuf,
    },
    /// Engine benchmark: particle-steps per second with 1 and 2 threads.
    Bench(BenchArgs),
    /// PNG frames of a simulated scene (or `default`) or of a LAMMPS dump.
    #[cfg(feature = "render")]
    Render(RenderArgs),
    /// Open the interactive explorer (the default without a subcommand).
    #[cfg(feature = "gui")]
    Gui(gui::GuiArgs),
    /// Radical tessellation of a LAMMPS/LIGGGHTS text dump: per-grain CSV and a summary.
    Tessellate(TessellateArgs),
    /// Static random packings over a range of φ (friction during compaction) and their LFFS.
    Packings(packings::PackingsArgs),
    /// The seed's analysis of run folders (snap.*.bin + timeseries.csv) or dumps: CSV, PNG, report.md.
    Analyze {
        /// Run folders or dump files.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out/analysis")]
        out: PathBuf,
        /// Atom types of dumps that are wall or plate spheres, e.g. `3` or `2,3` (all others
        /// are grains). Without it the roles are detected and the rule is printed.
        #[arg(long, value_parser = parse_walls)]
        walls: Option<Walls>,
    },
    /// Hand a scene or checkpoint to another engine (`export lammps`).
    Export(export::ExportArgs),
}

/// The wall types of `--walls`.
#[derive(Clone, Debug)]
pub struct Walls(pub Vec<u32>);

/// Parses `--walls TYPES`.
pub fn parse_walls(s: &str) -> Result<Walls, String> {
    crate::io::roles::parse_types(s).map(Walls)
}

/// Runs the parsed command line.
pub fn main_with(cli: Cli) -> Result<()> {
    match cli.command {
        None => no_subcommand(),
        #[cfg(feature = "render")]
        Some(Command::Render(a)) => render::run(&a),
        #[cfg(feature = "gui")]
        Some(Command::Gui(a)) => gui::run(a),
        Some(Command::Run(a)) => run::run(a),
        Some(Command::Convergence { out }) => convergence::run(&out),
        Some(Command::Tessellate(a)) => tessellate::run(&a),
        Some(Command::Analyze { inputs, out, walls }) => {
            analyze::run(&inputs, &out, walls.as_ref().map(|w| w.0.as_slice()))
        }
        Some(Command::Export(a)) => export::run(&a),
        Some(Command::Bench(a)) => bench::run(&a),
        Some(Command::Packings(a)) => packings::run(&a),
    }
}

/// `fivefold` alone: the explorer on the default scene when there is a display; otherwise one
/// line saying so and the default scene headless, with a few PNG frames.
fn no_subcommand() -> Result<()> {
    #[cfg(feature = "gui")]
    {
        match gui::run(gui::GuiArgs::default()) {
            Ok(()) => return Ok(()),
            Err(e) => eprintln!("no window ({e:#}); running the default scene headless instead"),
        }
    }
    let a = RunArgs {
        #[cfg(feature = "render")]
        frames_every: Some(5000),
        ..RunArgs::default()
    };
    run::run(a)
}
