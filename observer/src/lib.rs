//! The LMI state observer of the pantograph (eq. 11, Remark 2), in two forms.
//!
//! Sampled-data form used by the engine: at t_k the innovation is computed from the sampled
//! force y_k, stiffness k_k and the estimate ẑ_k, then held with u_k over [t_k, t_k+1) while
//! ẑ follows the model A(k_k) (one RK4 step):
//!
//! - paper:      ẑ' = A(k_k)·ẑ + B·u_k + (μ1·L1 + μ2·L2)·(y_k − k_k·ẑ1_k)
//! - normalized: ẑ' = A(k_k)·ẑ + B·u_k + L·K0·(y_k/k_k − ẑ1_k)
//!
//! Holding the innovation, not the measurement, keeps the correction equal to the estimation
//! error at the sample: a held y_k against a moving ẑ1(t) would inject k·ẋ1·(t − t_k) of
//! spurious innovation.

use nalgebra::Vector4;
use plant::integrator::rk4_step;
use plant::{Pantograph, Polytope};
use protocol::lifecycle::LifecycleState;
use protocol::signals::ObserverInput;
use protocol::{CoSimulation, ObserverGains, Scenario, Snapshot, StepError};

const NAME: &str = "observer";

pub struct Observer {
    pantograph: Pantograph,
    polytope: Polytope,
    gains: ObserverGains,
    k0: f64,
    h: f64,
    step: u64,
    estimate: Vector4<f64>,
    input: ObserverInput,
    lifecycle: LifecycleState,
}

impl Observer {
    /// Instantiates the observer from its part of the scenario and the design's gains.
    pub fn new(scenario: &Scenario, polytope: Polytope, gains: ObserverGains) -> Observer {
        Observer {
            pantograph: Pantograph::from_config(&scenario.pantograph),
            polytope,
            gains,
            k0: scenario.catenary.k0,
            h: scenario.simulation.step,
            step: 0,
            estimate: Vector4::from(scenario.observer.initial_estimate),
            input: ObserverInput {
                force: 0.0,
                stiffness: scenario.catenary.k0,
                actuation: 0.0,
            },
            lifecycle: LifecycleState::Instantiated,
        }
    }

    /// Correction term gain·innovation at the current sample.
    #[inline]
    fn correction(&self) -> Vector4<f64> {
        let ObserverInput {
            force: y,
            stiffness: k,
            ..
        } = self.input;
        let zhat1 = self.estimate[0];
        match &self.gains {
            ObserverGains::Paper([l1, l2]) => {
                let (mu1, mu2) = self.polytope.weights(k);
                let l = Vector4::from(*l1) * mu1 + Vector4::from(*l2) * mu2;
                l * (y - k * zhat1)
            }
            ObserverGains::Normalized(l) => Vector4::from(*l) * (self.k0 * (y / k - zhat1)),
        }
    }
}

impl CoSimulation for Observer {
    type Input = ObserverInput;
    type Output = [f64; 4];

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
    fn set_inputs(&mut self, input: &ObserverInput) {
        self.input = *input;
    }

    /// The estimate ẑ_k at the current communication point.
    #[inline]
    fn outputs(&self) -> [f64; 4] {
        self.estimate.into()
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
        let k = self.input.stiffness;
        let forcing = self.correction();
        let u = self.input.actuation;
        let pantograph = self.pantograph;
        let next = rk4_step(
            |_t, z| pantograph.derivative(z, k, u) + forcing,
            0.0,
            &self.estimate,
            self.h,
        );
        if !next.iter().all(|x| x.is_finite()) {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "estimate",
                step,
            });
        }
        self.estimate = next;
        self.step += 1;
        Ok(())
    }
}

impl Snapshot for Observer {
    /// [step, ẑ1, ẑ2, ẑ3, ẑ4, y, k, u].
    fn get_state(&self) -> Vec<f64> {
        let mut v = vec![self.step as f64];
        v.extend(self.estimate.iter());
        v.extend([self.input.force, self.input.stiffness, self.input.actuation]);
        v
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        if state.len() != 8 {
            return Err(StepError::BadSnapshot {
                participant: NAME,
                expected: 8,
                got: state.len(),
            });
        }
        self.step = state[0] as u64;
        self.estimate = Vector4::new(state[1], state[2], state[3], state[4]);
        self.input = ObserverInput {
            force: state[5],
            stiffness: state[6],
            actuation: state[7],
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
    fn zero_innovation_follows_the_model() {
        // With y = k·ẑ1 the correction vanishes and the estimate is the open-loop model.
        let s = paper();
        let poly = Polytope::new(1800.0, 5400.0);
        let gains = ObserverGains::Paper([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]]);
        let mut obs = Observer::new(&s, poly, gains);
        obs.initialize().unwrap();
        let k = 3000.0;
        obs.set_inputs(&ObserverInput {
            force: 0.0,
            stiffness: k,
            actuation: 12.0,
        });
        obs.do_step(0).unwrap();
        let p = Pantograph::from_config(&s.pantograph);
        let expected = rk4_step(|_t, z| p.derivative(z, k, 12.0), 0.0, &Vector4::zeros(), 1e-3);
        assert_eq!(Vector4::from(obs.outputs()), expected);
    }

    #[test]
    fn scheduled_gain_blends_the_vertex_gains() {
        let s = paper();
        let poly = Polytope::new(1800.0, 5400.0);
        let gains = ObserverGains::Paper([[1.0, 0.0, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0]]);
        let mut obs = Observer::new(&s, poly, gains);
        obs.set_inputs(&ObserverInput {
            force: 10.0,
            stiffness: 3600.0, // midway: μ1 = μ2 = 1/2, L = 2
            actuation: 0.0,
        });
        assert!((obs.correction()[0] - 20.0).abs() < 1e-12);
        // Normalized: L·K0·(y/k − ẑ1)
        let mut obs = Observer::new(&s, poly, ObserverGains::Normalized([1.0, 0.0, 0.0, 0.0]));
        obs.set_inputs(&ObserverInput {
            force: 18.0,
            stiffness: 1800.0,
            actuation: 0.0,
        });
        assert!((obs.correction()[0] - 3600.0 * 0.01).abs() < 1e-12);
    }
}
