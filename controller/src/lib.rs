//! The contact-force controller: LMI state feedback on the estimate with integral action
//! (eqs. 8-10), u_k = −K·[ẑ_k; w_k].
//!
//! The integrator w(t) = ∫ (y_d − y) dt is completed at each sample with the trapezoidal rule,
//! w_k = w_k−1 + h·(y_d − (y_k−1 + y_k)/2): the exact integral of the linearly interpolated
//! measurement, as the observer uses it. Over a period of a periodic force the trapezoid and
//! the sample mean coincide, so integral action still drives the mean of the samples y_k to y_d.
//!
//! The catenary-aware design adds a gain on the actuator's force, u_k = −K·[ẑ_k; w_k] − K_a·f̂_k:
//! the controller replays the declared actuator (`protocol::actuator`) on its own commands, so
//! f̂_k is the force the actuator applies at t_k whenever the actuator is as declared. It also
//! starts bumplessly: w_0 is chosen so that u_0 equals the actuator's initial force (the static
//! uplift on the finite-element plant), instead of w_0 = 0.
//!
//! With `controller.span_harmonics` it also runs one resonator per span-passing harmonic, the
//! oscillator r̈ = −ω²·r + (y_d − y) in [r, ṙ], and adds −K_r·[r, ṙ] to u. It is discretised
//! exactly for the step's mean error (y_d − (y_k−1 + y_k)/2), the input the trapezoidal
//! integrator takes too: [r, ṙ]_k = Φ·[r, ṙ]_k−1 + Γ·e, Φ = e^{A h}, Γ = ∫₀ʰ e^{A τ} dτ·[0, 1].

use nalgebra::Vector5;
use protocol::lifecycle::Lifecycle;
use protocol::signals::{ControllerInput, ControllerOutput};
use protocol::{Actuator, CoSimulation, ControllerGains, Scenario, Snapshot, StepError};

pub mod host;

const NAME: &str = "controller";

pub struct Controller {
    gain: Vector5<f64>,
    /// K_a and the actuator replica (catenary-aware design only).
    actuator_gain: Option<f64>,
    actuator: Actuator,
    target: f64,
    h: f64,
    step: u64,
    /// w at the last committed communication point.
    integral: f64,
    /// y at the last committed communication point.
    last_force: f64,
    input: ControllerInput,
    lifecycle: Lifecycle,
    resonators: Vec<Resonator>,
}

/// One span-harmonic resonator as the controller runs it.
struct Resonator {
    gain: [f64; 2],
    /// e^{A h} and its input column for the step's mean error.
    phi: [[f64; 2]; 2],
    gamma: [f64; 2],
    /// [r, ṙ] at the last committed communication point.
    state: [f64; 2],
}

impl Resonator {
    fn new(r: &protocol::Resonator, h: f64) -> Resonator {
        let (s, c) = (r.omega * h).sin_cos();
        let w = r.omega;
        Resonator {
            gain: r.k,
            phi: [[c, s / w], [-w * s, c]],
            gamma: [(1.0 - c) / (w * w), s / w],
            state: [0.0; 2],
        }
    }

    /// [r, ṙ] at the current point for the step's mean error `e`.
    #[inline]
    fn now(&self, e: f64) -> [f64; 2] {
        let [r, v] = self.state;
        [
            self.phi[0][0] * r + self.phi[0][1] * v + self.gamma[0] * e,
            self.phi[1][0] * r + self.phi[1][1] * v + self.gamma[1] * e,
        ]
    }
}

impl Controller {
    pub fn new(scenario: &Scenario, gains: ControllerGains) -> Controller {
        Controller {
            gain: Vector5::from(gains.k),
            actuator_gain: gains.k_actuator,
            actuator: Actuator::of(scenario, scenario.initial_actuator_force()),
            target: scenario.controller.target_force,
            h: scenario.simulation.step,
            step: 0,
            integral: 0.0,
            last_force: 0.0,
            input: ControllerInput {
                estimate: scenario.observer.initial_estimate,
                force: 0.0,
            },
            lifecycle: Lifecycle::new(NAME),
            resonators: gains
                .resonators
                .as_slice()
                .iter()
                .map(|r| Resonator::new(r, scenario.simulation.step))
                .collect(),
        }
    }
}

impl Controller {
    /// w_k from the committed w_k−1, y_k−1 and the current y_k.
    #[inline]
    fn integral_now(&self) -> f64 {
        if self.step == 0 {
            return match self.actuator_gain {
                // Bumpless start: the w_0 that makes u_0 the actuator's initial force.
                Some(ka) if self.gain[4] != 0.0 => {
                    let f0 = self.actuator.force();
                    let [z1, z2, z3, z4] = self.input.estimate;
                    let kz = self.gain[0] * z1
                        + self.gain[1] * z2
                        + self.gain[2] * z3
                        + self.gain[3] * z4;
                    -(f0 + ka * f0 + kz) / self.gain[4]
                }
                _ => self.integral,
            };
        }
        self.integral + self.h * self.mean_error()
    }

    /// y_d − (y_k−1 + y_k)/2: the step's mean error under linear interpolation of y.
    #[inline]
    fn mean_error(&self) -> f64 {
        self.target - 0.5 * (self.last_force + self.input.force)
    }

    /// Each resonator's [r, ṙ] at the current point (zero at the first point).
    #[inline]
    fn resonators_now(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        let e = if self.step == 0 {
            None
        } else {
            Some(self.mean_error())
        };
        self.resonators
            .iter()
            .map(move |r| e.map_or(r.state, |e| r.now(e)))
    }
}

impl CoSimulation for Controller {
    type Input = ControllerInput;
    type Output = ControllerOutput;

    fn lifecycle(&mut self) -> &mut Lifecycle {
        &mut self.lifecycle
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
        let mut feedback = match self.actuator_gain {
            Some(ka) => self.gain.dot(&augmented) + ka * self.actuator.force(),
            None => self.gain.dot(&augmented),
        };
        for (r, [x, v]) in self.resonators.iter().zip(self.resonators_now()) {
            feedback += r.gain[0] * x + r.gain[1] * v;
        }
        ControllerOutput {
            // 0 − x rather than −x: a zero command is +0, not −0, in every output.
            actuation: 0.0 - feedback,
            integral: w,
        }
    }

    fn do_step(&mut self, step: u64) -> Result<(), StepError> {
        self.lifecycle.require_step(step, self.step)?;
        let next = self.integral_now();
        if !next.is_finite() {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "integrator",
                step,
            });
        }
        if self.actuator_gain.is_some() {
            let u = self.outputs().actuation;
            self.actuator.step(u);
        }
        let resonators: Vec<[f64; 2]> = self.resonators_now().collect();
        if !resonators.iter().flatten().all(|x| x.is_finite()) {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "resonator",
                step,
            });
        }
        for (r, now) in self.resonators.iter_mut().zip(resonators) {
            r.state = now;
        }
        self.integral = next;
        self.last_force = self.input.force;
        self.step += 1;
        Ok(())
    }
}

impl Snapshot for Controller {
    /// [step, w, y] at the last committed communication point.
    /// With K_a, then the actuator replica's state; then each resonator's [r, ṙ].
    fn get_state(&self) -> Vec<f64> {
        let mut v = vec![self.step as f64, self.integral, self.last_force];
        if self.actuator_gain.is_some() {
            v.extend(self.actuator.state());
        }
        for r in &self.resonators {
            v.extend(r.state);
        }
        v
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        let with_actuator = self.actuator_gain.is_some();
        let base = if with_actuator { 5 } else { 3 };
        let expected = base + 2 * self.resonators.len();
        if state.len() != expected {
            return Err(StepError::BadSnapshot {
                participant: NAME,
                expected,
                got: state.len(),
            });
        }
        if with_actuator {
            self.actuator.set_state([state[3], state[4]]);
        }
        for (r, pair) in self.resonators.iter_mut().zip(state[base..].chunks(2)) {
            r.state = [pair[0], pair[1]];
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
    let law = format!(
    "u = -K [zhat1, zhat2, zhat3, zhat4, w],  dw/dt = y_d - y\n  K = [{:e}, {:e}, {:e}, {:e}, {:e}]\n",
    k[0], k[1], k[2], k[3], k[4]
);
    let mut text = match g.controller.k_actuator {
        Some(ka) => format!("{law}  - K_a fa (the replayed actuator force),  K_a = {ka:e}\n"),
        None => law,
    };
    for r in g.controller.resonators.as_slice() {
        text.push_str(&format!(
            "  - K_r [r, dr/dt],  d2r/dt2 = -w^2 r + y_d - y,  w = {:.4} rad/s ({:.4} Hz),  K_r = [{:e}, {:e}]\n",
            r.omega,
            r.omega / (2.0 * std::f64::consts::PI),
            r.k[0],
            r.k[1]
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests;
