//! The plant as an FMI co-simulation unit.
//!
//! - [`variables`]: the one variable table (name, value reference, causality, …) that defines
//!   the model; [`description`] writes modelDescription.xml for FMI 2.0 and 3.0 from it.
//! - [`unit`](mod@unit): [`PlantUnit`], the FMI 3.0 co-simulation state machine around [`crate::Plant`].
//! - In the `plant` crate (it needs zip and libloading): `plant::fmi::export`, the FMU archive
//!   around the `plant-fmu` shared library, and `plant::fmi::external`, any co-simulation FMU
//!   (FMI 3 or 2) loaded from its archive, as an
//!   [`FmiUnit`], so the plant participant can host it instead of [`PlantUnit`].

pub mod description;
pub mod unit;
pub mod variables;

pub use unit::{PlantUnit, UnitState};

use crate::PlantError;

/// The FMI status of a call (same codes in FMI 2.0 and 3.0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(i32)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    /// The call was refused but the instance is unchanged and may go on (a step it cannot take).
    Discard = 2,
    /// The call failed; the instance is unchanged (this plant checks before it changes anything).
    Error = 3,
    /// The instance is unusable; only freeing it is allowed.
    Fatal = 4,
}

impl Status {
    /// The status an FMI function returned (unknown codes count as Fatal).
    pub fn from_code(code: i32) -> Status {
        match code {
            0 => Status::Ok,
            1 => Status::Warning,
            2 => Status::Discard,
            3 => Status::Error,
            _ => Status::Fatal,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "OK",
            Status::Warning => "Warning",
            Status::Discard => "Discard",
            Status::Error => "Error",
            Status::Fatal => "Fatal",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a unit is in the FMI 3.0 co-simulation state machine (FMI 2.0's states map onto it:
/// slaveInitialized is StepMode). Configuration and event mode are not offered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    InitializationMode,
    StepMode,
    Terminated,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Instantiated => "Instantiated",
            Phase::InitializationMode => "InitializationMode",
            Phase::StepMode => "StepMode",
            Phase::Terminated => "Terminated",
        }
    }

    pub(crate) fn code(self) -> u8 {
        match self {
            Phase::Instantiated => 0,
            Phase::InitializationMode => 1,
            Phase::StepMode => 2,
            Phase::Terminated => 3,
        }
    }

    pub(crate) fn from_code(code: u8) -> Option<Phase> {
        Some(match code {
            0 => Phase::Instantiated,
            1 => Phase::InitializationMode,
            2 => Phase::StepMode,
            3 => Phase::Terminated,
            _ => return None,
        })
    }
}

/// An FMI co-simulation unit with Float64 variables: what the plant participant hosts. Calls
/// follow FMI 3.0 (FMI 2.0's setupExperiment is folded into `enter_initialization_mode`).
pub trait FmiUnit: Send {
    /// Start (and optional stop) time, then initialization mode.
    fn enter_initialization_mode(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), PlantError>;
    fn exit_initialization_mode(&mut self) -> Result<(), PlantError>;
    fn set_float64(&mut self, references: &[u32], values: &[f64]) -> Result<(), PlantError>;
    fn get_float64(&mut self, references: &[u32], values: &mut [f64]) -> Result<(), PlantError>;
    /// Advances from communication point `t` by `h`.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), PlantError>;
    fn terminate(&mut self) -> Result<(), PlantError>;
    /// Back to Instantiated with the start values.
    fn reset(&mut self) -> Result<(), PlantError>;
    /// The value reference of a Float64 variable by name (to map names once, before stepping).
    fn reference(&self, name: &str) -> Option<u32>;
}
