//! `fivefold analyze`: the seed's analysis of run folders or dumps, written into one folder.

use crate::analysis::inputs::load_inputs;
use crate::analysis::{AnalysisOptions, analyze_inputs};
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Analyses the snapshots of `inputs` in step order; the report goes to `out`. `walls` are
/// the wall types of dump inputs (detected when `None`).
pub fn run(inputs: &[PathBuf], out: &Path, walls: Option<&[u32]>) -> Result<()> {
    let all = load_inputs(inputs, walls)?;
    for (input, roles, material) in &all.roles {
        println!("{}: {roles}; {material}", input.display());
    }
    for note in &all.notes {
        println!("{note}");
    }
    let report = analyze_inputs(&all, out, &AnalysisOptions::default())?;
    println!(
        "analysis of {} snapshots: {}",
        all.snapshots.len(),
        out.join("report.md").display()
    );
    for c in &report.claims {
        println!("  claim {}: {}", c.id, c.verdict);
    }
    Ok(())
}
