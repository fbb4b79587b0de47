//! The plane-shear cell: compaction, servo, shear, outputs, checkpoints, scene errors.

mod cell;
mod checkpoints;
mod lammps;
mod packings;
mod reliability;
mod scenes;
mod voro;
mod with_compaction;
