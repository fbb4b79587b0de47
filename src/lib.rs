//! fivefold: plane shear of frictional spheres (DEM), radical tessellation and structure
//! analysis, with a renderer and a live explorer.

pub mod dem;
