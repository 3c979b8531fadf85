//! The plant's model, without transport, plotting or FMU loading: the paper's 2-DOF pantograph
//! under a catenary stiffness (two-stiffness, spatial maps, the finite-element line), contact,
//! motion, sensors, the RK4 integrator, and the FMI-style co-simulation unit around them.
//!
//! The design, the FMU library and the observer use this crate alone; the `plant` crate adds the
//! Zenoh host, FMU export and hosting, and map plots.

pub mod build;
pub mod catenary;
pub mod contact;
pub mod discrete;
pub mod error;
pub mod fe;
pub mod fidelity;
pub mod fmi;
pub mod integrator;
pub mod model;
pub mod motion;
pub mod participant;
pub mod sensors;
pub mod spatial;
pub mod tools;

pub use contact::Contact;
pub use error::{BuildError, PlantError};
pub use model::{Pantograph, Polytope};
pub use motion::SpeedProfile;
pub use participant::Plant;
pub use spatial::SpatialMap;
