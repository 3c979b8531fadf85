//! The plant as a co-simulation FMU: hand-written `extern "C"` entry points of
//! FMI 2.0 ([`fmi2`]) and FMI 3.0 ([`fmi3`]) in one shared library (their symbol names do not
//! clash), over the plant's FMI state machine [`plant_model::fmi::PlantUnit`].
//!
//! The C types are written here from the FMI headers: `fmi-export` (crates.io) serves FMI 3.0
//! only, and `fmi-sys` generates its bindings with bindgen, which needs libclang to build.
//!
//! Every entry point checks its pointers (null, and counts against lengths), catches panics
//! (the instance then answers Fatal to everything but freeing it) and logs each error through
//! the importer's callback with the instance name.

pub mod common;
pub mod fmi2;
pub mod fmi3;

use plant_model::fmi::Status;
use plant_model::PlantError;

/// Errors of the C layer; the plant's own errors pass through with their FMI status.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error("{function}: argument `{argument}` is null")]
    Null {
        function: &'static str,
        argument: &'static str,
    },
    #[error(
        "{function}: {references} value references but {values} values (all variables are scalars)"
    )]
    Counts {
        function: &'static str,
        references: usize,
        values: usize,
    },
    #[error("{function}: this FMU has no variables of this type")]
    NoSuchType { function: &'static str },
    #[error("{function} is not supported by this FMU ({reason})")]
    Unsupported {
        function: &'static str,
        reason: &'static str,
    },
    #[error("{function}: buffer of {got} bytes, the serialized state has {needed}")]
    Buffer {
        function: &'static str,
        got: usize,
        needed: usize,
    },
    #[error("cannot read the scenario resource {path}: {message}")]
    Resource { path: String, message: String },
    #[error("{function}: the instance is unusable after a panic: {message}")]
    Panic {
        function: &'static str,
        message: String,
    },
}

impl FmuError {
    pub fn status(&self) -> Status {
        match self {
            FmuError::Plant(e) => e.status(),
            FmuError::Panic { .. } => Status::Fatal,
            _ => Status::Error,
        }
    }
}

#[cfg(test)]
mod tests;
