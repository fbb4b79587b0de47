//! The discrete-element engine: pure contact law, neighbour search, walls, integration.

pub mod blocks;
pub mod contact;
pub mod contact_lanes;
pub mod domain;
pub mod invariants;
pub mod ledger;
pub mod material;
pub mod neighbor;
pub mod packing;
pub mod stability;
pub mod validation;
pub mod walls;
pub mod world;

pub use domain::Domain;
pub use material::Material;
pub use world::World;
