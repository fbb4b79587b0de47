//! Recording of runs: Rerun `.rrd` files and live streams (feature `rerun`: the recorder
//! re-exported here, and [`live`]), and VTK files for ParaView ([`vtk`], always built).

#[cfg(feature = "rerun")]
pub mod live;
#[cfg(feature = "rerun")]
mod rrd;
#[cfg(feature = "rerun")]
pub use rrd::*;
pub mod vtk;
