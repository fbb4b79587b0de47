//! `fivefold gui`: the interactive explorer.

use anyhow::Result;

pub use crate::app::GuiArgs;

/// Opens the explorer window (or its headless benchmark).
pub fn run(args: GuiArgs) -> Result<()> {
    crate::app::run_gui(args)
}
