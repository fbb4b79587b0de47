//! Physics validation of the DEM core: analytic impacts, conservation, objectivity,
//! determinism, stiff and extreme cases, time-step convergence.

mod conservation;
mod convergence;
mod extreme;
mod impacts;
mod lammps;
mod plates;
