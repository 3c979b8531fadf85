//! The plant of the PAC co-simulation: the paper's 2-DOF pantograph under a catenary stiffness.
//!
//! Pure math ([`model`], [`catenary`], [`integrator`]) is kept apart from the co-simulation
//! wrapper ([`participant`]) that hosts it.

pub mod catenary;
pub mod integrator;
pub mod model;
pub mod participant;
pub mod tools;
pub mod wire;

pub use model::{Pantograph, Polytope};
pub use participant::Plant;
