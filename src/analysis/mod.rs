//! The seed paper's analysis (SPEC §6): per-grain fields, z-profiles, time series against
//! strain, strong/weak force networks, LFFS ↔ dynamics correlations, g(r) and coordination,
//! and the seed's claims as computed verdicts, written as CSV tables, PNG figures and
//! `report.md`.
//!
//! Conventions:
//! - Lengths in the tables and figures are in mean grain diameters d of the flowing grains;
//!   heights z are measured from the bottom plate's centre plane.
//! - "Flowing grains" are spheres 0..n_free; plate spheres enter the tessellation (they bound
//!   the grains' cells) and the contacts, never the grain statistics.
//! - "Bulk" grains are flowing grains with a non-empty cell whose centre lies more than
//!   `wall_exclusion` diameters from both plates; the time series, the LFFS bins, the
//!   correlations, the coordination distribution and the claims use them. Profiles show all
//!   heights.
//! - "Steady" snapshots: those at or after the steady-state strain `observe::steady_state` finds in
//!   the run's time series; without one (or when it finds none), those in the upper half of
//!   the snapshots' strain range; without strains, the later half of the snapshots.
//! - Local velocity gradient: see [`gradient`] (shear-rate magnitude √(2 D:D)).

pub mod anchors;
pub mod bootstrap;
pub mod claims;
pub mod coarse;
pub mod dissipation;
pub mod dump;
pub mod gradient;
pub mod grain;
pub mod inputs;
pub mod network;
pub mod persistence;
pub mod plot;
pub mod profile;
pub mod referee;
pub mod referee_out;
pub mod regions;
pub mod report;
pub mod series;
pub mod stats;
pub mod structure;
#[cfg(test)]
mod tests;

pub use claims::{Claim, Thresholds, Verdict};
pub use dump::snapshot_from_dump;
pub use gradient::NeighbourKind;
pub use report::{Report, analyze, analyze_inputs};

use crate::tess::Filters;

/// Settings of [`analyze`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalysisOptions {
    /// Width of the z bins (profiles and the local mean flow of δE_k), mean grain diameters.
    pub bin_width: f64,
    /// Grains closer than this to a plate (mean diameters) are left out of the bulk.
    pub wall_exclusion: f64,
    /// Number of LFFS quantile bins.
    pub lffs_bins: usize,
    /// Neighbours of the velocity-gradient fit.
    pub neighbours: NeighbourKind,
    /// Tessellation filters for the Voronoi index and LFFS.
    pub filters: Filters,
    /// g(r) range and bin width, mean diameters.
    pub gr_max: f64,
    pub gr_dr: f64,
    /// Strain block of the steady-state detection in the run's time series.
    pub steady_block: f64,
    pub thresholds: Thresholds,
    /// Claim 3 by region: widths, bootstrap, threshold.
    pub regions: regions::RegionOptions,
    /// Write the PNG figures.
    pub figures: bool,
}

impl AnalysisOptions {
    /// The per-grain field settings these options imply.
    pub fn field_options(&self) -> grain::FieldOptions {
        grain::FieldOptions {
            bin_width: self.bin_width,
            neighbours: self.neighbours,
            filters: self.filters,
        }
    }
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        AnalysisOptions {
            bin_width: 1.0,
            wall_exclusion: 2.0,
            lffs_bins: 5,
            neighbours: NeighbourKind::Voronoi,
            filters: Filters::default(),
            gr_max: 5.0,
            gr_dr: 0.02,
            steady_block: 0.1,
            thresholds: Thresholds::default(),
            regions: regions::RegionOptions::default(),
            figures: true,
        }
    }
}
