//! The plant participant of the PAC co-simulation: the model of `plant-model` (re-exported here
//! under the same paths), hosted over Zenoh ([`host`]), exported as an FMU or replaced by an
//! external one ([`fmi::export`], [`fmi::external`]), its stiffness maps plotted
//! ([`spatial::plot`]).

pub use plant_model::{
    build, catenary, contact, error, fe, fidelity, integrator, model, motion, participant, sensors,
    tools, BuildError, Contact, Pantograph, Plant, PlantError, Polytope, SpatialMap, SpeedProfile,
};

pub mod figure;
pub mod host;

/// The FMI unit of `plant-model`, with the archive writer and the external-FMU host.
pub mod fmi {
    pub use plant_model::fmi::*;
    pub mod export;
    pub mod external;
}

/// The stiffness maps of `plant-model`, with their plots.
pub mod spatial {
    pub use plant_model::spatial::*;
    pub mod plot;
}
