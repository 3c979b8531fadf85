//! The contact-force controller: LMI state feedback on the estimate with integral action
//! (eqs. 8-10): u_k = −K·[ẑ_k; w_k], then w advances over [t_k, t_k+1) with the held sample,
//! w_k+1 = w_k + h·(y_d − y_k) (exact integral of the zero-order-held measurement).

use nalgebra::Vector5;
use protocol::lifecycle::LifecycleState;
use protocol::signals::{ControllerInput, ControllerOutput};
use protocol::{CoSimulation, ControllerGains, Scenario, Snapshot, StepError};

const NAME: &str = "controller";

pub struct Controller {
    gain: Vector5<f64>,
    target: f64,
    h: f64,
    step: u64,
    integral: f64,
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
            input: ControllerInput {
                estimate: scenario.observer.initial_estimate,
                force: 0.0,
            },
            lifecycle: LifecycleState::Instantiated,
        }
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

    /// u_k from the estimate set for this communication point (direct feedthrough).
    #[inline]
    fn outputs(&self) -> ControllerOutput {
        let [z1, z2, z3, z4] = self.input.estimate;
        let augmented = Vector5::new(z1, z2, z3, z4, self.integral);
        ControllerOutput {
            actuation: -self.gain.dot(&augmented),
            integral: self.integral,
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
        let next = self.integral + self.h * (self.target - self.input.force);
        if !next.is_finite() {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "integrator",
                step,
            });
        }
        self.integral = next;
        self.step += 1;
        Ok(())
    }
}

impl Snapshot for Controller {
    /// [step, w, ẑ1..ẑ4, y].
    fn get_state(&self) -> Vec<f64> {
        let mut v = vec![self.step as f64, self.integral];
        v.extend(self.input.estimate);
        v.push(self.input.force);
        v
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        if state.len() != 7 {
            return Err(StepError::BadSnapshot {
                participant: NAME,
                expected: 7,
                got: state.len(),
            });
        }
        self.step = state[0] as u64;
        self.integral = state[1];
        self.input = ControllerInput {
            estimate: [state[2], state[3], state[4], state[5]],
            force: state[6],
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Scenario {
        Scenario::from_toml_str(
            include_str!("../../scenarios/paper.toml"),
            std::path::Path::new("paper.toml"),
        )
        .unwrap()
    }

    #[test]
    fn control_law_and_integrator() {
        let gains = ControllerGains {
            k: [1.0, 2.0, 3.0, 4.0, -0.5],
        };
        let mut c = Controller::new(&paper(), gains);
        c.initialize().unwrap();
        c.set_inputs(&ControllerInput {
            estimate: [1.0, 1.0, 1.0, 1.0],
            force: 60.0,
        });
        assert_eq!(c.outputs().actuation, -10.0);
        c.do_step(0).unwrap();
        // w1 = 0 + 0.001·(100 − 60)
        assert!((c.outputs().integral - 0.04).abs() < 1e-15);
        assert!((c.outputs().actuation - (-10.0 + 0.5 * 0.04)).abs() < 1e-12);
    }
}
