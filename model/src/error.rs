//! The plant crate's errors: tools, the FMI co-simulation unit, FMU export and hosting.

use std::path::PathBuf;

use protocol::StepError;

use crate::fmi::Status;
use crate::motion::MotionError;
use crate::spatial::MapError;

#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Scenario(#[from] protocol::ScenarioError),
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Input {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("{}: {message}", path.display())]
    FiniteElement { path: PathBuf, message: String },
    #[error("plant: `{call}` is not allowed in state {state}")]
    WrongState {
        call: &'static str,
        state: &'static str,
    },
    #[error("plant: `{call}`: no Float64 variable has value reference {reference}")]
    UnknownReference { call: &'static str, reference: u32 },
    #[error("plant: variable `{name}` ({causality}) cannot be set in state {state}")]
    NotSettable {
        name: &'static str,
        causality: &'static str,
        state: &'static str,
    },
    #[error("plant: variable `{name}` = {value}: allowed is a finite number")]
    NotFinite { name: &'static str, value: f64 },
    #[error("plant: `{call}`: {references} value references but {values} values")]
    Lengths {
        call: &'static str,
        references: usize,
        values: usize,
    },
    #[error(
        "plant: do_step at t = {got}, expected the communication point t0 + {step}·h = {expected}"
    )]
    CommunicationPoint { expected: f64, got: f64, step: u64 },
    #[error("plant: do_step with step size {got} s, this FMU steps by h = {expected} s only")]
    StepSize { expected: f64, got: f64 },
    #[error("plant: FMU state: {reason}")]
    BadState { reason: &'static str },
    #[error("plant: instantiation token {got} does not match the resources' {expected}")]
    Token { expected: String, got: String },
    #[error("{}: cannot write the FMU archive: {message}", path.display())]
    Zip { path: PathBuf, message: String },
    #[error("{}: the FMU library is missing: build it with `cargo build --release -p plant-fmu` (or pass --library PATH)", path.display())]
    MissingLibrary { path: PathBuf },
    #[error("{}: not a usable FMU: {message}", path.display())]
    NotAnFmu { path: PathBuf, message: String },
    #[error("{}: `{function}` returned {status}", path.display())]
    Fmu {
        path: PathBuf,
        function: &'static str,
        status: Status,
    },
    #[error("{}: the FMU has no Float64 variable `{name}` ({needed})", path.display())]
    MissingVariable {
        path: PathBuf,
        name: String,
        needed: &'static str,
    },
}

impl PlantError {
    /// The FMI status a C entry point returns for this error: Discard where the importer may go
    /// on with the state unchanged (a step it cannot take), Error for misuse and bad data.
    pub fn status(&self) -> Status {
        match self {
            PlantError::StepSize { .. } => Status::Discard,
            PlantError::Step(StepError::NonFinite { .. }) => Status::Discard,
            PlantError::Fmu { status, .. } => *status,
            _ => Status::Error,
        }
    }
}

/// Why the plant of a loaded scenario cannot be built: what its validation does not see (a
/// file it carries, the line under its route). Each names the scenario key it concerns.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The scenario lacks what its fidelity needs.
    #[error("{key}: {message}")]
    Missing { key: &'static str, message: String },
    /// The finite-element catenary file does not parse.
    #[error("catenary.fe: {name}: {}", source.message())]
    FeSyntax {
        name: String,
        #[source]
        source: toml::de::Error,
    },
    /// The finite-element catenary: its parameters, its model, or its static stiffness
    /// (`what` says which, empty for the parameters).
    #[error("catenary.fe: {name}: {what}{source}")]
    Fe {
        name: String,
        what: &'static str,
        #[source]
        source: catenary_fe::FeError,
    },
    /// The route leaves the finite-element line.
    #[error("catenary.fe: the route [{from}, {to}] m (train, simulation.duration) must lie strictly inside the line (0, {length}) m of {name}: its wire ends are pinned")]
    RouteOffLine {
        from: f64,
        to: f64,
        length: f64,
        name: String,
    },
    /// The line's static stiffness samples cannot be used.
    #[error("catenary.fe: {message}")]
    Stiffness { message: String },
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("train.speed_points: {0}")]
    Motion(#[source] MotionError),
}
