//! The command line's subcommands, one file each.

#[cfg(feature = "gui")]
pub mod gui;
