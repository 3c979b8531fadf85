//! The co-simulation interface of a participant, after the FMI 3.0 co-simulation state machine.
//!
//! A participant is instantiated from its configuration, initialised, then stepped: at each
//! communication point `k` (time t0 + k·h) the host sets its inputs, reads its outputs and calls
//! `do_step(k)` to advance to k + 1. Which of `set_inputs`/`outputs` comes first depends on
//! whether the outputs feed through from the inputs at the same instant (the controller) or not
//! (plant, observer); the host calls them in the engine's documented order. State snapshots are a
//! separate concern ([`Snapshot`]) so checkpointing can be added without touching the step code.

use crate::StepError;

/// Where a participant is in its lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LifecycleState {
    Instantiated,
    Initialization,
    StepMode,
    Terminated,
}

impl LifecycleState {
    pub fn name(self) -> &'static str {
        match self {
            LifecycleState::Instantiated => "Instantiated",
            LifecycleState::Initialization => "InitializationMode",
            LifecycleState::StepMode => "StepMode",
            LifecycleState::Terminated => "Terminated",
        }
    }
}

/// FMU-style co-simulation unit. Defaults cover participants without initialisation work.
pub trait CoSimulation {
    type Input;
    type Output;

    /// Participant name used in error messages.
    fn name(&self) -> &'static str;

    fn lifecycle(&self) -> LifecycleState;

    fn set_lifecycle(&mut self, state: LifecycleState);

    fn enter_initialization_mode(&mut self) -> Result<(), StepError> {
        self.require(LifecycleState::Instantiated, "enter_initialization_mode")?;
        self.set_lifecycle(LifecycleState::Initialization);
        Ok(())
    }

    fn exit_initialization_mode(&mut self) -> Result<(), StepError> {
        self.require(LifecycleState::Initialization, "exit_initialization_mode")?;
        self.set_lifecycle(LifecycleState::StepMode);
        Ok(())
    }

    /// Inputs valid at the current communication point.
    fn set_inputs(&mut self, input: &Self::Input);

    /// Outputs at the current communication point.
    fn outputs(&self) -> Self::Output;

    /// Advances from communication point `step` to `step + 1`. `step` must be the current one.
    fn do_step(&mut self, step: u64) -> Result<(), StepError>;

    fn terminate(&mut self) -> Result<(), StepError> {
        self.set_lifecycle(LifecycleState::Terminated);
        Ok(())
    }

    /// Convenience: instantiate → initialise → step mode in one call.
    fn initialize(&mut self) -> Result<(), StepError> {
        self.enter_initialization_mode()?;
        self.exit_initialization_mode()
    }

    /// The checks every `do_step` starts with: the unit is in step mode and `step` is its
    /// current communication point `current`.
    fn require_step(&self, step: u64, current: u64) -> Result<(), StepError> {
        self.require(LifecycleState::StepMode, "do_step")?;
        if step == current {
            Ok(())
        } else {
            Err(StepError::WrongStep {
                participant: self.name(),
                expected: current,
                got: step,
            })
        }
    }

    fn require(&self, state: LifecycleState, call: &'static str) -> Result<(), StepError> {
        if self.lifecycle() == state {
            Ok(())
        } else {
            Err(StepError::WrongState {
                participant: self.name(),
                call,
                state: self.lifecycle().name(),
            })
        }
    }
}

/// Get and set the complete internal state (FMI get/set FMU state), as plain numbers.
pub trait Snapshot {
    fn get_state(&self) -> Vec<f64>;
    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError>;
}
