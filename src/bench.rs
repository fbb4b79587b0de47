//! Benchmarks that print figures (speed targets are checked here, never by timed tests).

use anyhow::{Result, bail};

pub fn cmd_bench(which: &str, steps: u64, grains: usize) -> Result<()> {
    match which {
        "engine" => engine(steps, grains),
        other => bail!("unknown benchmark `{other}` (known: engine)"),
    }
}

fn engine(_steps: u64, _grains: usize) -> Result<()> {
    bail!("engine benchmark not written yet")
}
