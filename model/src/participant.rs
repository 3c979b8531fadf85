//! The plant as an FMU-style co-simulation unit.
//!
//! Over one communication step [t_k, t_k+1) the actuator force u_k is held (zero-order hold) and
//! the state is integrated with `substeps` RK4 steps; the catenary stiffness k(s(t)) is evaluated
//! at every RK4 stage time, so the plant sees the stiffness vary inside the step.

use nalgebra::Vector4;
use protocol::lifecycle::Lifecycle;
use protocol::scenario::CatenaryModel;
use protocol::signals::PlantOutput;
use protocol::{Actuator, CoSimulation, Scenario, Snapshot, StepError};

use crate::catenary::Catenary;
use crate::fe::{FePlant, LineStiffness};
use crate::integrator::rk4_step;
use crate::model::Pantograph;
use crate::sensors::Sensors;
use crate::{Contact, SpeedProfile};

const NAME: &str = "plant";

/// The pantograph under a catenary: state, time grid and held input.
pub struct Plant {
    pantograph: Pantograph,
    catenary: Box<dyn Catenary>,
    motion: SpeedProfile,
    contact: Contact,
    t0: f64,
    h: f64,
    substeps: u32,
    step: u64,
    state: Vector4<f64>,
    actuation: f64,
    lifecycle: Lifecycle,
    /// The finite-element catenary and pantograph (model = "finite-element"); `catenary` is
    /// then its static stiffness map and `state` is unused. None: the lumped RK4 plant.
    fe: Option<Box<FePlant>>,
    /// A failed restart of the FE plant at a new start time, for the next `do_step`.
    fe_error: Option<StepError>,
    /// The actuator u goes through (ideal without `[actuator]`).
    actuator: Actuator,
    has_actuator: bool,
    sensors: Sensors,
    /// Beyond these the loop has diverged (see [`DivergenceBound`]).
    divergence: DivergenceBound,
}

/// Where a run is stopped as diverged: a contact force beyond 100 × the target force (no
/// pantograph or contact wire survives that; EN 50367 caps the mean force at a few hundred N),
/// or a head or frame displacement at which the wire at the start would push that hard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DivergenceBound {
    pub force: f64,
    pub displacement: f64,
}

impl DivergenceBound {
    pub const WHY_FORCE: &'static str = "100 x the target force";
    pub const WHY_DISPLACEMENT: &'static str =
        "the deflection of the wire at the start under 100 x the target force";

    fn of(scenario: &Scenario, start_stiffness: f64) -> DivergenceBound {
        let force = 100.0 * scenario.controller.target_force.abs().max(1.0);
        let displacement = if start_stiffness > 0.0 {
            force / start_stiffness
        } else {
            f64::INFINITY
        };
        DivergenceBound {
            force,
            displacement,
        }
    }

    /// The first quantity beyond its bound.
    fn check(&self, force: f64, z: &[f64; 4]) -> Option<Beyond> {
        if !(force.abs() <= self.force) {
            return Some(Beyond {
                quantity: "contact force",
                value: force,
                bound: self.force,
                unit: "N",
                why: Self::WHY_FORCE,
            });
        }
        for (i, quantity) in [(0, "head displacement x1"), (2, "frame displacement x2")] {
            if !(z[i].abs() <= self.displacement) {
                return Some(Beyond {
                    quantity,
                    value: z[i],
                    bound: self.displacement,
                    unit: "m",
                    why: Self::WHY_DISPLACEMENT,
                });
            }
        }
        None
    }
}

/// A quantity found beyond its divergence bound.
struct Beyond {
    quantity: &'static str,
    value: f64,
    bound: f64,
    unit: &'static str,
    why: &'static str,
}

impl Beyond {
    fn error(self, step: u64) -> StepError {
        StepError::Diverged {
            participant: NAME,
            quantity: self.quantity,
            step,
            value: self.value,
            bound: self.bound,
            unit: self.unit,
            why: self.why,
        }
    }
}

impl Plant {
    /// Instantiates the plant of a scenario at its initial state (communication point 0): its
    /// catenary model, train motion and contact.
    pub fn new(scenario: &Scenario) -> Result<Plant, StepError> {
        let setup = |e: crate::BuildError| StepError::Setup {
            participant: NAME,
            message: e.to_string(),
        };
        let motion = crate::build::motion(scenario).map_err(setup)?;
        if scenario.catenary.model == CatenaryModel::FiniteElement {
            let line = crate::fe::line(scenario).map_err(setup)?;
            let fe = FePlant::new(scenario, line.clone(), &motion, 0.0)?;
            let mut plant = Plant::with_parts(
                scenario,
                Box::new(LineStiffness(line)),
                motion,
                Contact::Unilateral,
            );
            plant.fe = Some(Box::new(fe));
            return Ok(plant);
        }
        let catenary = crate::build::catenary(scenario).map_err(setup)?;
        Ok(Plant::with_parts(
            scenario,
            catenary,
            motion,
            crate::build::contact(scenario),
        ))
    }

    /// The scenario's plant with another catenary (bilateral contact, the scenario's motion).
    pub fn with_catenary(
        scenario: &Scenario,
        catenary: Box<dyn Catenary>,
    ) -> Result<Plant, StepError> {
        let motion = crate::build::motion(scenario).map_err(|e| StepError::Setup {
            participant: NAME,
            message: e.to_string(),
        })?;
        Ok(Plant::with_parts(
            scenario,
            catenary,
            motion,
            Contact::Bilateral,
        ))
    }

    pub fn with_parts(
        scenario: &Scenario,
        catenary: Box<dyn Catenary>,
        motion: SpeedProfile,
        contact: Contact,
    ) -> Plant {
        let start_stiffness = catenary.stiffness(motion.position(0.0));
        Plant {
            divergence: DivergenceBound::of(scenario, start_stiffness),
            pantograph: Pantograph::from_config(&scenario.pantograph),
            catenary,
            motion,
            contact,
            t0: 0.0,
            h: scenario.simulation.step,
            substeps: scenario.simulation.plant_substeps.max(1),
            step: 0,
            state: Vector4::from(scenario.pantograph.initial_state),
            actuation: 0.0,
            lifecycle: Lifecycle::new(NAME),
            fe: None,
            fe_error: None,
            actuator: Actuator::of(scenario, scenario.initial_actuator_force()),
            has_actuator: scenario.actuator.is_some(),
            sensors: Sensors::of(scenario),
        }
    }

    /// Time of communication point k: t0 + k·h, never accumulated.
    #[inline]
    pub fn time_of(&self, step: u64) -> f64 {
        protocol::signals::time_of_step(self.t0, self.h, step)
    }

    pub fn step(&self) -> u64 {
        self.step
    }

    /// Moves communication point 0 to `t0` (an FMI start time; 0 unless set). A finite-element
    /// plant that has not stepped yet is put in static contact at s(t0) again.
    /// If s(t0) is off the line, the next `do_step` reports it.
    pub fn set_start_time(&mut self, t0: f64) {
        if let Some(fe) = self.fe.as_mut() {
            if t0.to_bits() != self.t0.to_bits() && self.step == 0 {
                if let Err(e) = fe.restart(&self.motion, t0) {
                    self.fe_error = Some(e);
                }
            }
        }
        self.t0 = t0;
    }

    /// Whether this is the finite-element plant.
    pub fn is_finite_element(&self) -> bool {
        self.fe.is_some()
    }

    /// The communication step h, s.
    pub fn step_size(&self) -> f64 {
        self.h
    }

    pub fn catenary(&self) -> &dyn Catenary {
        self.catenary.as_ref()
    }

    #[inline]
    fn stiffness_at(&self, t: f64) -> f64 {
        self.catenary.stiffness(self.motion.position(t))
    }
}

impl CoSimulation for Plant {
    type Input = f64;
    type Output = PlantOutput;

    fn lifecycle(&mut self) -> &mut Lifecycle {
        &mut self.lifecycle
    }

    /// The actuator force u_k, held on [t_k, t_k+1).
    #[inline]
    fn set_inputs(&mut self, actuation: &f64) {
        self.actuation = *actuation;
    }

    #[inline]
    fn outputs(&self) -> PlantOutput {
        let t = self.time_of(self.step);
        let position = self.motion.position(t);
        let stiffness = self.catenary.stiffness(position);
        let (force, state) = match &self.fe {
            Some(fe) => (fe.force(), fe.state(position, self.motion.speed(t))),
            None => (
                self.contact.force(stiffness, self.state[0]),
                self.state.into(),
            ),
        };
        PlantOutput {
            position,
            stiffness,
            force,
            state,
            readings: match &self.fe {
                Some(fe) if !self.sensors.is_empty() => {
                    self.sensors.read(self.step, &fe.absolute_state(), force)
                }
                _ => self.sensors.read(self.step, &state, force),
            },
            actuator_force: self.has_actuator.then(|| self.actuator.force()),
        }
    }

    fn do_step(&mut self, step: u64) -> Result<(), StepError> {
        self.lifecycle.require_step(step, self.step)?;
        if let Some(fe) = self.fe.as_mut() {
            if let Some(e) = self.fe_error.clone() {
                return Err(e);
            }
            // The actuator advances only once the step succeeds (a failed step changes nothing).
            let mut actuator = self.actuator;
            let u = actuator.step(self.actuation);
            fe.step(step, &self.motion, self.t0, u)?;
            let t = protocol::signals::time_of_step(self.t0, self.h, step + 1);
            let z = fe.state(self.motion.position(t), self.motion.speed(t));
            let beyond = self.divergence.check(fe.force(), &z);
            self.actuator = actuator;
            self.step += 1;
            return match beyond {
                Some(beyond) => Err(beyond.error(step)),
                None => Ok(()),
            };
        }
        let n = self.substeps;
        let dt = self.h / n as f64;
        let mut actuator = self.actuator;
        let u = actuator.step(self.actuation);
        let pantograph = self.pantograph;
        let contact = self.contact;
        let mut z = self.state;
        for j in 0..n {
            // Substep start time from the integer grid, not accumulated.
            let t = self.t0 + (step as f64 + j as f64 / n as f64) * self.h;
            z = rk4_step(
                |tau, z| {
                    // Out of contact (unilateral) the wire exerts nothing: the head is free.
                    let k = self.stiffness_at(tau);
                    let k = if contact.in_contact(k, z[0]) { k } else { 0.0 };
                    pantograph.derivative(z, k, u)
                },
                t,
                &z,
                dt,
            );
        }
        if !z.iter().all(|x| x.is_finite()) {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "state",
                step,
            });
        }
        let t = self.time_of(step + 1);
        let k = self.catenary.stiffness(self.motion.position(t));
        let beyond = self
            .divergence
            .check(self.contact.force(k, z[0]), &[z[0], z[1], z[2], z[3]]);
        self.state = z;
        self.actuator = actuator;
        self.step += 1;
        match beyond {
            Some(beyond) => Err(beyond.error(step)),
            None => Ok(()),
        }
    }
}

impl Snapshot for Plant {
    /// [step, x1, ẋ1, x2, ẋ2, u], then with `[actuator]` its [applied force, limiter memory];
    /// the finite-element plant appends its FE checkpoint (its x1..ẋ2 are the outputs' state,
    /// informative only: setting restores from the FE part).
    fn get_state(&self) -> Vec<f64> {
        let mut v = vec![self.step as f64];
        match &self.fe {
            Some(_) => v.extend(self.outputs().state),
            None => v.extend(self.state.iter()),
        }
        v.push(self.actuation);
        if self.has_actuator {
            v.extend(self.actuator.state());
        }
        if let Some(fe) = &self.fe {
            v.extend(fe.get_state());
        }
        v
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        let own = 6 + if self.has_actuator { 2 } else { 0 };
        let expected = own + self.fe.as_ref().map_or(0, |fe| fe.state_len());
        if state.len() != expected {
            return Err(StepError::BadSnapshot {
                participant: NAME,
                expected,
                got: state.len(),
            });
        }
        if let Some(fe) = self.fe.as_mut() {
            fe.set_state(&state[own..])?;
        }
        self.step = state[0] as u64;
        self.state = Vector4::new(state[1], state[2], state[3], state[4]);
        self.actuation = state[5];
        if self.has_actuator {
            self.actuator.set_state([state[6], state[7]]);
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "tests/participant.rs"]
mod tests;
