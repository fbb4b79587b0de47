//! `fivefold convergence`: the accuracy–cost table of the analytic impact benchmarks
//! ([`crate::dem::validation`]).

use crate::dem::validation::convergence_table;
use anyhow::{Context, Result};
use std::path::Path;

/// `fivefold convergence`: prints the table and writes `convergence.csv` into `out`.
pub fn run(out: &Path) -> Result<()> {
    let rows = convergence_table();
    let csv = crate::io::Csv::new(&[
        "test",
        "dt_over_TR",
        "dt",
        "err_overlap",
        "err_force",
        "err_contact_time",
        "err_restitution",
        "steps",
        "wall_s",
    ]);
    println!(
        "{:<11} {:>7} {:>10} {:>11} {:>11} {:>11} {:>11} {:>7} {:>10}",
        "test",
        "dt/T_R",
        "dt [s]",
        "δ_max err",
        "F_max err",
        "t_c err",
        "e err",
        "steps",
        "wall [s]"
    );
    let mut text = String::new();
    for r in &rows {
        println!(
            "{:<11} {:>7.3} {:>10.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>7} {:>10.3e}",
            r.test,
            r.fraction,
            r.dt,
            r.err_overlap,
            r.err_force,
            r.err_time,
            r.err_restitution,
            r.steps,
            r.wall_seconds
        );
        text += &format!(
            "{},{},{},{},{},{},{},{},{}\n",
            r.test,
            r.fraction,
            r.dt,
            r.err_overlap,
            r.err_force,
            r.err_time,
            r.err_restitution,
            r.steps,
            r.wall_seconds
        );
    }
    let full = csv.text().to_string() + &text;
    let path = out.join("convergence.csv");
    crate::io::atomic_write(&path, full.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}
