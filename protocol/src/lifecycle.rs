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

/// A unit's place in the state machine, with its name for the errors. The unit keeps one and
/// hands it to [`CoSimulation`], whose default methods are the only ones that move it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lifecycle {
    participant: &'static str,
    state: LifecycleState,
}

impl Lifecycle {
    /// A freshly instantiated unit named `participant`.
    pub fn new(participant: &'static str) -> Self {
        Lifecycle {
            participant,
            state: LifecycleState::Instantiated,
        }
    }

    pub fn participant(&self) -> &'static str {
        self.participant
    }

    pub fn state(&self) -> LifecycleState {
        self.state
    }

    /// Puts the unit in `state` (for a host whose own state machine leads, e.g. the FMU's).
    pub fn set(&mut self, state: LifecycleState) {
        self.state = state;
    }

    /// Moves from `from` to `to` for `call`, or says why not.
    fn advance(
        &mut self,
        from: LifecycleState,
        to: LifecycleState,
        call: &'static str,
    ) -> Result<(), StepError> {
        self.require(from, call)?;
        self.state = to;
        Ok(())
    }

    fn require(&self, state: LifecycleState, call: &'static str) -> Result<(), StepError> {
        if self.state == state {
            Ok(())
        } else {
            Err(StepError::WrongState {
                participant: self.participant,
                call,
                state: self.state.name(),
            })
        }
    }

    /// The checks every `do_step` starts with: the unit is in step mode and `step` is its
    /// current communication point `current`.
    pub fn require_step(&self, step: u64, current: u64) -> Result<(), StepError> {
        self.require(LifecycleState::StepMode, "do_step")?;
        if step == current {
            Ok(())
        } else {
            Err(StepError::WrongStep {
                participant: self.participant,
                expected: current,
                got: step,
            })
        }
    }
}

/// FMU-style co-simulation unit: the unit supplies its step; the lifecycle's transitions are
/// the defaults here, the same for every participant.
pub trait CoSimulation {
    type Input;
    type Output;

    /// The unit's lifecycle (its name and state).
    fn lifecycle(&mut self) -> &mut Lifecycle;

    fn enter_initialization_mode(&mut self) -> Result<(), StepError> {
        self.lifecycle().advance(
            LifecycleState::Instantiated,
            LifecycleState::Initialization,
            "enter_initialization_mode",
        )
    }

    fn exit_initialization_mode(&mut self) -> Result<(), StepError> {
        self.lifecycle().advance(
            LifecycleState::Initialization,
            LifecycleState::StepMode,
            "exit_initialization_mode",
        )
    }

    /// Inputs valid at the current communication point.
    fn set_inputs(&mut self, input: &Self::Input);

    /// Outputs at the current communication point.
    fn outputs(&self) -> Self::Output;

    /// Advances from communication point `step` to `step + 1`. `step` must be the current one
    /// (`self.lifecycle().require_step(step, current)` first).
    fn do_step(&mut self, step: u64) -> Result<(), StepError>;

    fn terminate(&mut self) -> Result<(), StepError> {
        self.lifecycle().set(LifecycleState::Terminated);
        Ok(())
    }

    /// Convenience: instantiate → initialise → step mode in one call.
    fn initialize(&mut self) -> Result<(), StepError> {
        self.enter_initialization_mode()?;
        self.exit_initialization_mode()
    }
}

/// Get and set the complete internal state (FMI get/set FMU state), as plain numbers.
pub trait Snapshot {
    fn get_state(&self) -> Vec<f64>;
    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError>;
}
