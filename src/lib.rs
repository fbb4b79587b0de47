//! fivefold: plane shear of frictional spheres (DEM), radical tessellation and structure
//! analysis, with a renderer and a live explorer.

pub mod analysis;
#[cfg(feature = "gui")]
pub mod app;
pub mod cmd;
pub mod cputime;
pub mod dem;
pub mod energy;
pub mod export;
pub mod io;
pub mod observe;
pub mod record;
#[cfg(feature = "render")]
pub mod render;
pub mod run;
pub mod scene;
pub mod snapshot;
pub mod tess;
