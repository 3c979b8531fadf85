//! Shared vocabulary of the PAC co-simulation.
//!
//! - [`scenario`]: the TOML scenario files and their validation.
//! - [`lifecycle`]: the FMU-style co-simulation interface every participant implements.
//! - [`signals`]: what plant, observer and controller exchange at each communication point.
//! - [`schedule`]: the step, declared once: who needs which output at point k.
//! - [`gains`]: the design the orchestrator hands to the observer and the controller.

pub mod actuator;
pub mod gains;
pub mod lifecycle;
pub mod scenario;
pub mod schedule;
pub mod signals;
pub mod wire;

use std::path::PathBuf;

pub use actuator::Actuator;
pub use gains::{ControllerGains, ObserverGains, ObserverIntegration, Resonator, Resonators};
pub use lifecycle::{CoSimulation, Snapshot};
pub use scenario::{with_overrides, Scenario};

/// Errors of reading or validating a scenario file.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{}: cannot read scenario file: {source}", file.display())]
    Read {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}{}: {}{message}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default(),
        key.as_ref().map(|k| format!("key `{k}`: ")).unwrap_or_default())]
    Parse {
        file: PathBuf,
        line: Option<usize>,
        key: Option<String>,
        message: String,
    },
    #[error("{}: key `{key}` = {value}: allowed is {allowed}", file.display())]
    OutOfRange {
        file: PathBuf,
        key: String,
        value: f64,
        allowed: String,
    },
    #[error("{}: key `{key}`: {message}", file.display())]
    Invalid {
        file: PathBuf,
        key: String,
        message: String,
    },
}

/// Errors a participant reports from its lifecycle calls (FMI status Error/Discard semantics).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("{participant}: do_step at step {got}, expected step {expected}")]
    WrongStep {
        participant: &'static str,
        expected: u64,
        got: u64,
    },
    #[error("{participant}: `{call}` is not allowed in state {state}")]
    WrongState {
        participant: &'static str,
        call: &'static str,
        state: &'static str,
    },
    #[error("{participant}: {quantity} became non-finite at step {step}")]
    NonFinite {
        participant: &'static str,
        quantity: &'static str,
        step: u64,
    },
    #[error("{participant}: the loop diverged in step {step} (to t_{}): {quantity} = {value:.4e} {unit} is beyond ±{bound:.4e} {unit} ({why})", step + 1)]
    Diverged {
        participant: &'static str,
        quantity: &'static str,
        /// The step whose result is beyond the bound (its do_step).
        step: u64,
        value: f64,
        bound: f64,
        unit: &'static str,
        /// Where the bound comes from.
        why: &'static str,
    },
    #[error("{participant}: cannot set up: {message}")]
    Setup {
        participant: &'static str,
        message: String,
    },
    #[error("{participant}: state snapshot has {got} values, expected {expected}")]
    BadSnapshot {
        participant: &'static str,
        expected: usize,
        got: usize,
    },
}

#[cfg(test)]
#[path = "tests/fuzz.rs"]
mod fuzz;
