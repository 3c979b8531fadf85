//! [`PlantUnit`]: the FMI 3.0 co-simulation state machine around [`Plant`].
//!
//! Instantiated → (set parameters, u) → InitializationMode → StepMode ⇄ do_step → Terminated;
//! reset returns to Instantiated from anywhere. Every call checks everything before it changes
//! anything, so a failing call (Error or Discard) leaves the instance as it was.
//!
//! The plant is built from the scenario with the parameter values written into it; it is
//! rebuilt only when a parameter changed since (in InitializationMode a get sees the new
//! values). Stepping goes straight to [`Plant::do_step`], so results are bit for bit those of
//! `plant simulate` and the in-process engine.

use std::path::Path;

use protocol::lifecycle::LifecycleState;
use protocol::{CoSimulation, Scenario, Snapshot};

use super::variables::{self, lookup, Model, Parameters, Quantity, PARAMETERS};
use super::{FmiUnit, Phase};
use crate::{Plant, PlantError};

/// Relative tolerance on communication points and step sizes, in units of h: importers compute
/// t0 + k·h and (k+1)·h − k·h in floating point.
const TIME_TOLERANCE: f64 = 1e-9;

/// Where parameter errors point to (the values came through FMI, not from a file).
const PARAMETER_SOURCE: &str = "FMU parameters";

pub struct PlantUnit {
    /// The scenario resource: the model and all start values.
    scenario: Scenario,
    model: Model,
    parameters: Parameters,
    actuation: f64,
    phase: Phase,
    start_time: f64,
    stop_time: Option<f64>,
    plant: Plant,
    /// The parameters `plant` was built with (compared bit for bit).
    built_with: Parameters,
}

/// A complete copy of a unit's state (FMI get/set FMU state).
#[derive(Debug, Clone, PartialEq)]
pub struct UnitState {
    phase: Phase,
    start_time: f64,
    stop_time: Option<f64>,
    actuation: f64,
    parameters: Parameters,
    step: u64,
    state: [f64; 4],
    held: f64,
    /// The finite-element plant's checkpoint (empty for the lumped plants).
    fe: Vec<f64>,
}

const MAGIC: &[u8; 8] = b"PACPLNT1";
/// Magic, phase, stop flag, start/stop time, u, parameters, step, state, held u (then, for the
/// finite-element plant, its checkpoint: 8 bytes a value).
const SERIALIZED_LEN: usize = 8 + 2 + 8 * (3 + PARAMETERS) + 8 + 8 * 5;

impl PlantUnit {
    /// Instantiates the plant of a scenario (the FMU's resource) with its start values.
    pub fn new(scenario: Scenario) -> Result<PlantUnit, PlantError> {
        let parameters = variables::parameters_of(&scenario);
        let plant = Plant::new(&scenario)?;
        Ok(PlantUnit {
            model: Model::of(&scenario),
            scenario,
            parameters,
            actuation: 0.0,
            phase: Phase::Instantiated,
            start_time: 0.0,
            stop_time: None,
            plant,
            built_with: parameters,
        })
    }

    /// Instantiates from the scenario text of an FMU's resources, checking that it is the one
    /// the importer's model description was written for.
    pub fn from_resource(text: &str, token: &str) -> Result<PlantUnit, PlantError> {
        let expected = super::description::token(text);
        if token != expected {
            return Err(PlantError::Token {
                expected,
                got: token.to_string(),
            });
        }
        PlantUnit::new(Scenario::from_toml_str(
            text,
            Path::new("resources/scenario.toml"),
        )?)
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    fn require(&self, allowed: &[Phase], call: &'static str) -> Result<(), PlantError> {
        if allowed.contains(&self.phase) {
            Ok(())
        } else {
            Err(PlantError::WrongState {
                call,
                state: self.phase.name(),
            })
        }
    }

    /// FMI 2.0 fmi2SetupExperiment (FMI 3.0 passes the times to enter_initialization_mode).
    pub fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), PlantError> {
        self.require(&[Phase::Instantiated], "setup_experiment")?;
        for (name, value) in [("startTime", Some(start_time)), ("stopTime", stop_time)] {
            if let Some(value) = value.filter(|v| !v.is_finite()) {
                return Err(PlantError::NotFinite { name, value });
            }
        }
        self.start_time = start_time;
        self.stop_time = stop_time;
        Ok(())
    }

    /// FMI 2.0 fmi2EnterInitializationMode: the times set by setup_experiment.
    pub fn enter_initialization(&mut self) -> Result<(), PlantError> {
        self.require(&[Phase::Instantiated], "enter_initialization_mode")?;
        self.rebuild()?;
        self.phase = Phase::InitializationMode;
        self.sync_lifecycle();
        Ok(())
    }

    /// Builds the plant again if a parameter changed since it was built.
    fn rebuild(&mut self) -> Result<(), PlantError> {
        let same = self
            .parameters
            .iter()
            .zip(&self.built_with)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            return Ok(());
        }
        let scenario = variables::with_parameters(&self.scenario, &self.parameters);
        scenario.validate(Path::new(PARAMETER_SOURCE))?;
        self.plant = Plant::new(&scenario)?;
        self.built_with = self.parameters;
        self.sync_lifecycle();
        Ok(())
    }

    /// The plant's own lifecycle and start time follow the unit's phase.
    fn sync_lifecycle(&mut self) {
        self.plant.set_start_time(self.start_time);
        self.plant.lifecycle().set(match self.phase {
            Phase::Instantiated => LifecycleState::Instantiated,
            Phase::InitializationMode => LifecycleState::Initialization,
            Phase::StepMode => LifecycleState::StepMode,
            Phase::Terminated => LifecycleState::Terminated,
        });
    }

    /// Communication point of the plant's current step.
    pub fn time(&self) -> f64 {
        self.plant.time_of(self.plant.step())
    }

    /// FMI get FMU state.
    pub fn get_state(&self) -> UnitState {
        let snapshot = self.plant.get_state();
        let mut state = [0.0; 4];
        state.copy_from_slice(&snapshot[1..5]);
        UnitState {
            phase: self.phase,
            start_time: self.start_time,
            stop_time: self.stop_time,
            actuation: self.actuation,
            parameters: self.parameters,
            step: self.plant.step(),
            state,
            held: snapshot[5],
            fe: snapshot[6..].to_vec(),
        }
    }

    /// FMI set FMU state: the instance continues exactly as the one the state was taken from.
    pub fn set_state(&mut self, s: &UnitState) -> Result<(), PlantError> {
        let previous = self.parameters;
        self.parameters = s.parameters;
        if let Err(e) = self.rebuild() {
            self.parameters = previous;
            return Err(e);
        }
        let [x1, x1dot, x2, x2dot] = s.state;
        // Values above 2^53 steps cannot round-trip through the plant's f64 snapshot.
        if s.step > 1 << 53 {
            return Err(PlantError::BadState {
                reason: "step counter out of range",
            });
        }
        let mut snapshot = vec![s.step as f64, x1, x1dot, x2, x2dot, s.held];
        snapshot.extend_from_slice(&s.fe);
        self.plant.set_state(&snapshot)?;
        self.phase = s.phase;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.actuation = s.actuation;
        self.sync_lifecycle();
        Ok(())
    }
}

impl UnitState {
    /// Little-endian bytes; [`UnitState::deserialize`] gives back the same bits.
    pub fn serialize(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(SERIALIZED_LEN + 8 * self.fe.len());
        out.extend_from_slice(MAGIC);
        out.push(self.phase.code());
        out.push(u8::from(self.stop_time.is_some()));
        let numbers = [
            self.start_time,
            self.stop_time.unwrap_or(0.0),
            self.actuation,
        ];
        for x in numbers.iter().chain(&self.parameters) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&self.step.to_le_bytes());
        for x in self.state.iter().chain([&self.held]).chain(&self.fe) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }

    pub fn deserialize(bytes: &[u8]) -> Result<UnitState, PlantError> {
        let bad = |reason| PlantError::BadState { reason };
        if bytes.len() < SERIALIZED_LEN
            || !bytes[SERIALIZED_LEN..]
                .chunks_exact(8)
                .remainder()
                .is_empty()
        {
            return Err(bad("serialized state has the wrong length"));
        }
        if &bytes[..8] != MAGIC {
            return Err(bad("not a serialized state of this plant (magic)"));
        }
        let phase = Phase::from_code(bytes[8]).ok_or(bad("unknown phase code"))?;
        let has_stop = match bytes[9] {
            0 => false,
            1 => true,
            _ => return Err(bad("bad stop-time flag")),
        };
        let words: Vec<[u8; 8]> = bytes[10..]
            .chunks_exact(8)
            .map(|c| {
                let mut w = [0u8; 8];
                w.copy_from_slice(c);
                w
            })
            .collect();
        // The length check above guarantees every index below.
        let float = |i: usize| f64::from_le_bytes(words[i]);
        let (start_time, stop, actuation) = (float(0), float(1), float(2));
        let mut parameters = [0.0; PARAMETERS];
        for (i, p) in parameters.iter_mut().enumerate() {
            *p = float(3 + i);
        }
        let at = 3 + PARAMETERS;
        let step = u64::from_le_bytes(words[at]);
        let state = [float(at + 1), float(at + 2), float(at + 3), float(at + 4)];
        let held = float(at + 5);
        let fe = (at + 6..words.len()).map(float).collect();
        Ok(UnitState {
            phase,
            start_time,
            stop_time: has_stop.then_some(stop),
            actuation,
            parameters,
            step,
            state,
            held,
            fe,
        })
    }
}

impl FmiUnit for PlantUnit {
    fn enter_initialization_mode(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), PlantError> {
        self.require(&[Phase::Instantiated], "enter_initialization_mode")?;
        self.setup_experiment(start_time, stop_time)?;
        self.enter_initialization()
    }

    fn exit_initialization_mode(&mut self) -> Result<(), PlantError> {
        self.require(&[Phase::InitializationMode], "exit_initialization_mode")?;
        self.rebuild()?;
        self.phase = Phase::StepMode;
        self.sync_lifecycle();
        Ok(())
    }

    fn set_float64(&mut self, references: &[u32], values: &[f64]) -> Result<(), PlantError> {
        const CALL: &str = "set_float64";
        if references.len() != values.len() {
            return Err(PlantError::Lengths {
                call: CALL,
                references: references.len(),
                values: values.len(),
            });
        }
        // All checks first: a refused call sets nothing.
        for (&r, &value) in references.iter().zip(values) {
            let v = lookup(&self.model, r).ok_or(PlantError::UnknownReference {
                call: CALL,
                reference: r,
            })?;
            let allowed: &[Phase] = match v.quantity {
                Quantity::Actuation => &[
                    Phase::Instantiated,
                    Phase::InitializationMode,
                    Phase::StepMode,
                ],
                Quantity::Parameter(_) => &[Phase::Instantiated, Phase::InitializationMode],
                _ => &[],
            };
            if !allowed.contains(&self.phase) {
                return Err(PlantError::NotSettable {
                    name: v.name,
                    causality: v.causality.name(),
                    state: self.phase.name(),
                });
            }
            // A non-finite u is stepped (the step then reports the non-finite state), as the
            // native plant does; a parameter must be finite.
            if matches!(v.quantity, Quantity::Parameter(_)) && !value.is_finite() {
                return Err(PlantError::NotFinite {
                    name: v.name,
                    value,
                });
            }
        }
        for (&r, &value) in references.iter().zip(values) {
            match variables::TABLE[r as usize].quantity {
                Quantity::Actuation => self.actuation = value,
                Quantity::Parameter(i) => self.parameters[i] = value,
                _ => {}
            }
        }
        Ok(())
    }

    fn get_float64(&mut self, references: &[u32], values: &mut [f64]) -> Result<(), PlantError> {
        const CALL: &str = "get_float64";
        self.require(
            &[
                Phase::InitializationMode,
                Phase::StepMode,
                Phase::Terminated,
            ],
            CALL,
        )?;
        if references.len() != values.len() {
            return Err(PlantError::Lengths {
                call: CALL,
                references: references.len(),
                values: values.len(),
            });
        }
        if let Some(&r) = references
            .iter()
            .find(|&&r| lookup(&self.model, r).is_none())
        {
            return Err(PlantError::UnknownReference {
                call: CALL,
                reference: r,
            });
        }
        if self.phase == Phase::InitializationMode {
            self.rebuild()?;
        }
        let o = self.plant.outputs();
        for (&r, value) in references.iter().zip(values.iter_mut()) {
            *value = match variables::TABLE[r as usize].quantity {
                Quantity::Time => self.time(),
                Quantity::Actuation => self.actuation,
                Quantity::Force => o.force,
                Quantity::Position => o.position,
                Quantity::Stiffness => o.stiffness,
                Quantity::State(i) => o.state[i],
                Quantity::Parameter(i) => self.parameters[i],
            };
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), PlantError> {
        self.require(&[Phase::StepMode], "do_step")?;
        let expected_h = self.plant.step_size();
        let tolerance = TIME_TOLERANCE * expected_h;
        if (h - expected_h).abs() > tolerance {
            return Err(PlantError::StepSize {
                expected: expected_h,
                got: h,
            });
        }
        let step = self.plant.step();
        let expected = self.plant.time_of(step);
        if (t - expected).abs() > tolerance || t.is_nan() {
            return Err(PlantError::CommunicationPoint {
                expected,
                got: t,
                step,
            });
        }
        self.plant.set_inputs(&self.actuation);
        self.plant.do_step(step)?;
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), PlantError> {
        self.require(&[Phase::InitializationMode, Phase::StepMode], "terminate")?;
        self.phase = Phase::Terminated;
        self.sync_lifecycle();
        Ok(())
    }

    fn reset(&mut self) -> Result<(), PlantError> {
        let fresh = PlantUnit::new(self.scenario.clone())?;
        *self = fresh;
        Ok(())
    }

    fn reference(&self, name: &str) -> Option<u32> {
        self.model.by_name(name).map(|v| v.reference)
    }
}

#[cfg(test)]
#[path = "../tests/fmi_unit.rs"]
mod tests;
