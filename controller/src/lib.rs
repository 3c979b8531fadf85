//! The contact-force controller: LMI state feedback on the estimate with integral action
//! (eqs. 8-10), u_k = −K·[ẑ_k; w_k].
//!
//! The integrator w(t) = ∫ (y_d − y) dt is completed at each sample with the trapezoidal rule,
//! w_k = w_k−1 + h·(y_d − (y_k−1 + y_k)/2): the exact integral of the linearly interpolated
//! measurement, as the observer uses it. Over a period of a periodic force the trapezoid and
//! the sample mean coincide, so integral action still drives the mean of the samples y_k to y_d.

use nalgebra::Vector5;
use protocol::lifecycle::LifecycleState;
use protocol::signals::{ControllerInput, ControllerOutput};
use protocol::{CoSimulation, ControllerGains, Scenario, Snapshot, StepError};

pub mod wire;

const NAME: &str = "controller";

pub struct Controller {
    gain: Vector5<f64>,
    target: f64,
    h: f64,
    step: u64,
    /// w at the last committed communication point.
    integral: f64,
    /// y at the last committed communication point.
    last_force: f64,
    input: ControllerInput,
    lifecycle: LifecycleState,
}

impl Controller {
    pub fn new(scenario: &Scenario, gains: ControllerGains) -> Controller {
        Controller {
            gain: Vector5::from(gains.k),
            target: scenario.controller.target_force,
            h: scenario.simulation.step,
            step: 0,
            integral: 0.0,
            last_force: 0.0,
            input: ControllerInput {
                estimate: scenario.observer.initial_estimate,
                force: 0.0,
            },
            lifecycle: LifecycleState::Instantiated,
        }
    }
}

impl Controller {
    /// w_k from the committed w_k−1, y_k−1 and the current y_k.
    #[inline]
    fn integral_now(&self) -> f64 {
        if self.step == 0 {
            return self.integral;
        }
        let mean_force = 0.5 * (self.last_force + self.input.force);
        self.integral + self.h * (self.target - mean_force)
    }
}

impl CoSimulation for Controller {
    type Input = ControllerInput;
    type Output = ControllerOutput;

    fn name(&self) -> &'static str {
        NAME
    }

    fn lifecycle(&self) -> LifecycleState {
        self.lifecycle
    }

    fn set_lifecycle(&mut self, state: LifecycleState) {
        self.lifecycle = state;
    }

    #[inline]
    fn set_inputs(&mut self, input: &ControllerInput) {
        self.input = *input;
    }

    /// u_k from the estimate and force set for this communication point (direct feedthrough).
    #[inline]
    fn outputs(&self) -> ControllerOutput {
        let w = self.integral_now();
        let [z1, z2, z3, z4] = self.input.estimate;
        let augmented = Vector5::new(z1, z2, z3, z4, w);
        ControllerOutput {
            // 0 − x rather than −x: a zero command is +0, not −0, in every output.
            actuation: 0.0 - self.gain.dot(&augmented),
            integral: w,
        }
    }

    fn do_step(&mut self, step: u64) -> Result<(), StepError> {
        if self.lifecycle != LifecycleState::StepMode {
            return Err(StepError::WrongState {
                participant: NAME,
                call: "do_step",
                state: self.lifecycle.name(),
            });
        }
        if step != self.step {
            return Err(StepError::WrongStep {
                participant: NAME,
                expected: self.step,
                got: step,
            });
        }
        let next = self.integral_now();
        if !next.is_finite() {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "integrator",
                step,
            });
        }
        self.integral = next;
        self.last_force = self.input.force;
        self.step += 1;
        Ok(())
    }
}

impl Snapshot for Controller {
    /// [step, w, y] at the last committed communication point.
    fn get_state(&self) -> Vec<f64> {
        vec![self.step as f64, self.integral, self.last_force]
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        if state.len() != 3 {
            return Err(StepError::BadSnapshot {
                participant: NAME,
                expected: 3,
                got: state.len(),
            });
        }
        self.step = state[0] as u64;
        self.integral = state[1];
        self.last_force = state[2];
        Ok(())
    }
}

/// The control law with the gains of a design report file, for the `controller gains` command.
pub fn describe_design_file(path: &std::path::Path) -> Result<String, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let g = protocol::gains::DesignGains::from_json(&text)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let k = g.controller.k;
    Ok(format!(
    "u = -K [zhat1, zhat2, zhat3, zhat4, w],  dw/dt = y_d - y\n  K = [{:e}, {:e}, {:e}, {:e}, {:e}]\n",
    k[0], k[1], k[2], k[3], k[4]
))
}

#[cfg(test)]
mod tests;
