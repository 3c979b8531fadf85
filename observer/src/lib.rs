//! The LMI state observer of the pantograph (eq. 11, Remark 2), in three forms:
//!
//! - paper:        ẑ' = A(k)·ẑ + B·u + (μ1(k)·L1 + μ2(k)·L2)·(y − k·ẑ1)
//! - normalized:   ẑ' = A(k)·ẑ + B·u + L·K0·(y/k − ẑ1)
//! - instrumented: ẑ' = A(0)·ẑ + B·f̄_a + E·λ + L·(m − C·ẑ − D·λ): the pantograph alone, driven
//!   by the measured contact force λ (E = −e2/m1) and the actuator's force f̄_a (replayed from
//!   u with the declared actuator), corrected by the kinematic readings m of `[sensors]`. No
//!   catenary model enters, so the wire's inertia and waves cannot bias the estimate. It starts
//!   from its first measurement in static balance: x1 (and ẋ1, ẋ2 if measured) read,
//!   x2 = x1 + λ/k1 (`observer.initial_estimate` is not used).
//!
//! # Sampled-data form
//!
//! The observer is a continuous-time filter fed with samples. At t_k it receives y_k, k_k and
//! the force u_k−1 that was held over [t_k−1, t_k), and completes that interval from ẑ_k−1
//! with u_k−1 held and the measurements (y, the readings) interpolated linearly between the
//! samples k−1 and k (first-order hold). The result ẑ_k is its output at t_k, so ẑ_k already
//! uses y_k; `do_step(k)` commits it. Reconstructing the measurement between samples, rather
//! than holding the innovation, keeps the estimate close to the continuous observer; the only
//! sampling effect left in the loop is the zero-order hold of u that the actuator imposes.
//!
//! The interval is integrated exactly ([`ObserverIntegration::Exact`]): with the stiffness
//! frozen at the step's mean (k_k−1 + k_k)/2 the observer is linear and time-invariant over the
//! step and its input affine in time, so one matrix exponential gives ẑ_k
//! ([`plant_model::discrete::AffineInputStep`]). Its cost does not grow with L: a small γ makes
//! the observer fast, which explicit RK4 could only follow with thousands of substeps. The
//! instrumented form has no stiffness in it, and its exponential is computed once.
//! Recordings of protocol version 3 and earlier ran `substeps` RK4 steps with the stiffness
//! interpolated too ([`ObserverIntegration::Rk4`]); they replay with it.

use nalgebra::{Matrix4, Vector4};
use plant_model::discrete::AffineInputStep;
use plant_model::integrator::rk4_step;
use plant_model::{Pantograph, Polytope};
use protocol::lifecycle::Lifecycle;
use protocol::scenario::Sensor;
use protocol::signals::{ObserverInput, Readings};
use protocol::{
    Actuator, CoSimulation, ObserverGains, ObserverIntegration, Scenario, Snapshot, StepError,
};

pub mod host;

const NAME: &str = "observer";

pub struct Observer {
    pantograph: Pantograph,
    polytope: Polytope,
    gains: ObserverGains,
    k0: f64,
    h: f64,
    integration: ObserverIntegration,
    /// The instrumented form's exact step (its dynamics do not depend on the stiffness).
    constant_step: Option<AffineInputStep>,
    step: u64,
    /// ẑ at the last committed communication point (ẑ_k−1 while at step k).
    estimate: Vector4<f64>,
    /// Measurement (y, k) at the last committed communication point.
    last_force: f64,
    last_stiffness: f64,
    input: ObserverInput,
    lifecycle: Lifecycle,
    /// The instrumented form's sensors (kinematic channel of each reading) and actuator replica.
    sensors: Vec<Sensor>,
    last_readings: Readings,
    actuator: Actuator,
    /// The paper's snapshot layout (paper and normalized forms).
    instrumented: bool,
    /// ẑ_k (and the replica) for the current inputs, integrated once when they are set and
    /// used by both `outputs` and `do_step`; None when inputs were not set since the last step.
    pending: Option<(Vector4<f64>, Actuator)>,
}

impl Observer {
    /// Instantiates the observer from its part of the scenario, the design's gains and the
    /// integration the run executes.
    pub fn new(
        scenario: &Scenario,
        polytope: Polytope,
        gains: ObserverGains,
        integration: ObserverIntegration,
    ) -> Observer {
        let integration = match integration {
            ObserverIntegration::Rk4 { substeps } => ObserverIntegration::Rk4 {
                substeps: substeps.max(1),
            },
            exact => exact,
        };
        let mut observer = Observer {
            pantograph: Pantograph::from_config(&scenario.pantograph),
            polytope,
            gains,
            k0: scenario.nominal_stiffness(polytope.k_min, polytope.k_max),
            h: scenario.simulation.step,
            integration,
            constant_step: None,
            step: 0,
            estimate: Vector4::from(scenario.observer.initial_estimate),
            last_force: 0.0,
            last_stiffness: scenario.nominal_stiffness(polytope.k_min, polytope.k_max),
            input: ObserverInput {
                force: 0.0,
                stiffness: scenario.nominal_stiffness(polytope.k_min, polytope.k_max),
                previous_actuation: 0.0,
                readings: Readings::none(),
            },
            lifecycle: Lifecycle::new(NAME),
            sensors: scenario.sensor_list().to_vec(),
            last_readings: Readings::none(),
            actuator: Actuator::of(scenario, scenario.initial_actuator_force()),
            instrumented: matches!(gains, ObserverGains::Instrumented(_)),
            pending: None,
        };
        if let (ObserverGains::Instrumented(cols), ObserverIntegration::Exact) =
            (&gains, integration)
        {
            let f = observer.instrumented_matrix(cols);
            observer.constant_step = Some(AffineInputStep::new(&f, observer.h));
        }
        observer
    }

    /// The matrix F of a right-hand side f(z) = F·z + g (f evaluated with every input at 0).
    fn matrix_of(f: impl Fn(&Vector4<f64>) -> Vector4<f64>) -> Matrix4<f64> {
        Matrix4::from_columns(&[0, 1, 2, 3].map(|i| f(&Vector4::ith(i, 1.0))))
    }

    /// The instrumented form's dynamics matrix A(0) − Σ L_j·C_j.
    fn instrumented_matrix(&self, cols: &[[f64; 4]; 5]) -> Matrix4<f64> {
        let zero = [0.0; protocol::scenario::MAX_SENSORS];
        let len = self.sensors.len();
        Self::matrix_of(|z| self.instrumented_derivative(z, cols, 0.0, &zero[..len], 0.0))
    }

    /// The kinematic readings' predicted values at ẑ with contact force λ, in
    /// `Sensor::KINEMATIC` order.
    #[inline]
    fn predicted(&self, z: &Vector4<f64>, force: f64) -> [f64; 5] {
        let p = &self.pantograph;
        let accel = (p.k1 * (z[2] - z[0]) + p.b1 * (z[3] - z[1]) - force) / p.m1;
        [z[0], z[1], accel, z[2], z[3]]
    }

    /// The instrumented form's estimate at its first measurement (static balance).
    fn initial_from_measurement(&self) -> Vector4<f64> {
        let mut z = Vector4::from([0.0; 4]);
        let mut read = [None; 5];
        for (s, &m) in self.sensors.iter().zip(self.input.readings.as_slice()) {
            if let Some(j) = s.kinematic_index() {
                read[j] = Some(m);
            }
        }
        z[0] = read[0].unwrap_or(0.0);
        z[2] = read[3].unwrap_or(z[0] + self.input.force / self.pantograph.k1);
        z[1] = read[1].unwrap_or(0.0);
        z[3] = read[4].unwrap_or(z[1]);
        z
    }

    /// The force u_k−1 of the inputs last set (after a resume: the one of the checkpoint).
    pub fn previous_actuation(&self) -> f64 {
        self.input.previous_actuation
    }

    /// Right-hand side of the observer ODE at measurement (y, k) and force u.
    #[inline]
    fn derivative(&self, z: &Vector4<f64>, y: f64, k: f64, u: f64) -> Vector4<f64> {
        let model = self.pantograph.derivative(z, k, u);
        match &self.gains {
            ObserverGains::Paper([l1, l2]) => {
                let (mu1, mu2) = self.polytope.weights(k);
                let innovation = y - k * z[0];
                model
                    + Vector4::new(
                        (mu1 * l1[0] + mu2 * l2[0]) * innovation,
                        (mu1 * l1[1] + mu2 * l2[1]) * innovation,
                        (mu1 * l1[2] + mu2 * l2[2]) * innovation,
                        (mu1 * l1[3] + mu2 * l2[3]) * innovation,
                    )
            }
            ObserverGains::Normalized(l) => model + Vector4::from(*l) * (self.k0 * (y / k - z[0])),
            ObserverGains::Instrumented(_) => model,
        }
    }

    /// The instrumented form's right-hand side: force λ and the readings `m` (interpolated),
    /// actuator force `fa`.
    #[inline]
    fn instrumented_derivative(
        &self,
        z: &Vector4<f64>,
        cols: &[[f64; 4]; 5],
        force: f64,
        m: &[f64],
        fa: f64,
    ) -> Vector4<f64> {
        let p = &self.pantograph;
        let mut d = p.derivative(z, 0.0, fa);
        d[1] -= force / p.m1;
        let predicted = self.predicted(z, force);
        for (s, &value) in self.sensors.iter().zip(m) {
            if let Some(j) = s.kinematic_index() {
                let innovation = value - predicted[j];
                for (r, l) in cols[j].iter().enumerate() {
                    d[r] += l * innovation;
                }
            }
        }
        d
    }

    /// ẑ_k and the actuator replica at t_k for the instrumented form.
    fn instrumented_now(&self, cols: &[[f64; 4]; 5]) -> (Vector4<f64>, Actuator) {
        if self.step == 0 {
            return (self.initial_from_measurement(), self.actuator);
        }
        let mut actuator = self.actuator;
        let fa = actuator.step(self.input.previous_actuation);
        let (y0, y1) = (self.last_force, self.input.force);
        let (m0, m1) = (
            self.last_readings.as_slice(),
            self.input.readings.as_slice(),
        );
        let len = m0.len().min(m1.len());
        if let Some(step) = &self.constant_step {
            let origin = Vector4::zeros();
            let g0 = self.instrumented_derivative(&origin, cols, y0, &m0[..len], fa);
            let g1 = self.instrumented_derivative(&origin, cols, y1, &m1[..len], fa);
            return (step.apply(&self.estimate, &g0, &g1), actuator);
        }
        let h = self.h;
        let z = self.integrate_rk4(|tau, z| {
            let a = tau / h;
            let mut m = [0.0; protocol::scenario::MAX_SENSORS];
            for (i, (x0, x1)) in m0.iter().zip(m1).enumerate() {
                m[i] = x0 + a * (x1 - x0);
            }
            self.instrumented_derivative(z, cols, y0 + a * (y1 - y0), &m[..len], fa)
        });
        (z, actuator)
    }

    /// ẑ at the current communication point from the committed state and the current inputs.
    #[inline]
    fn estimate_now(&self) -> Vector4<f64> {
        if self.step == 0 {
            return self.estimate;
        }
        let (y0, k0) = (self.last_force, self.last_stiffness);
        let (y1, k1) = (self.input.force, self.input.stiffness);
        let u = self.input.previous_actuation;
        let h = self.h;
        if self.integration == ObserverIntegration::Exact {
            let k = 0.5 * (k0 + k1);
            let f = Self::matrix_of(|z| self.derivative(z, 0.0, k, 0.0));
            let origin = Vector4::zeros();
            let (g0, g1) = (
                self.derivative(&origin, y0, k, u),
                self.derivative(&origin, y1, k, u),
            );
            return AffineInputStep::advance(&f, h, &self.estimate, &g0, &g1);
        }
        // First-order hold of the measurement between the samples (tau in [0, h]).
        self.integrate_rk4(|tau, z| {
            let a = tau / h;
            self.derivative(z, y0 + a * (y1 - y0), k0 + a * (k1 - k0), u)
        })
    }

    /// ẑ integrated over [t_k−1, t_k] from the committed estimate, `substeps` RK4 steps of ż = f
    /// (the integration of older recordings).
    #[inline]
    fn integrate_rk4(&self, f: impl Fn(f64, &Vector4<f64>) -> Vector4<f64>) -> Vector4<f64> {
        let (h, n) = (self.h, self.integration.substeps().max(1));
        let dt = h / n as f64;
        let mut z = self.estimate;
        for j in 0..n {
            z = rk4_step(&f, j as f64 * h / n as f64, &z, dt);
        }
        z
    }

    /// ẑ_k and the actuator replica at the current point, in either form.
    fn now(&self) -> (Vector4<f64>, Actuator) {
        match &self.gains {
            ObserverGains::Instrumented(cols) => self.instrumented_now(cols),
            _ => (self.estimate_now(), self.actuator),
        }
    }
}

impl CoSimulation for Observer {
    type Input = ObserverInput;
    type Output = [f64; 4];

    fn lifecycle(&mut self) -> &mut Lifecycle {
        &mut self.lifecycle
    }

    #[inline]
    fn set_inputs(&mut self, input: &ObserverInput) {
        self.input = *input;
        self.pending = Some(self.now());
    }

    /// The estimate ẑ_k at the current communication point (uses y_k: direct feedthrough).
    #[inline]
    fn outputs(&self) -> [f64; 4] {
        self.pending.map_or_else(|| self.now().0, |(z, _)| z).into()
    }

    fn do_step(&mut self, step: u64) -> Result<(), StepError> {
        self.lifecycle.require_step(step, self.step)?;
        let (now, actuator) = self.pending.take().unwrap_or_else(|| self.now());
        if !now.iter().all(|x| x.is_finite()) {
            return Err(StepError::NonFinite {
                participant: NAME,
                quantity: "estimate",
                step,
            });
        }
        self.estimate = now;
        self.actuator = actuator;
        self.last_readings = self.input.readings;
        self.last_force = self.input.force;
        self.last_stiffness = self.input.stiffness;
        self.step += 1;
        Ok(())
    }
}

impl Snapshot for Observer {
    /// [step, ẑ1, ẑ2, ẑ3, ẑ4, y, k] at the last committed communication point, then the inputs
    /// set for the current one [y, k, u_k−1]: a checkpoint is taken after the inputs of step k
    /// arrived, and u_k−1 is one the controller will not send again when the run resumes.
    fn get_state(&self) -> Vec<f64> {
        let mut v = vec![self.step as f64];
        v.extend(self.estimate.iter());
        v.extend([self.last_force, self.last_stiffness]);
        let i = &self.input;
        v.extend([i.force, i.stiffness, i.previous_actuation]);
        if self.instrumented {
            // Then the actuator replica and the readings of k−1 and of k.
            v.extend(self.actuator.state());
            v.extend(self.last_readings.as_slice());
            v.extend(i.readings.as_slice());
        }
        v
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        let n = self.sensors.len();
        let expected = if self.instrumented { 12 + 2 * n } else { 10 };
        if state.len() != expected {
            return Err(StepError::BadSnapshot {
                participant: NAME,
                expected,
                got: state.len(),
            });
        }
        let mut readings = Readings::none();
        if self.instrumented {
            self.actuator.set_state([state[10], state[11]]);
            self.last_readings = Readings::from_slice(&state[12..12 + n]).unwrap_or_default();
            readings = Readings::from_slice(&state[12 + n..]).unwrap_or_default();
        }
        self.step = state[0] as u64;
        self.estimate = Vector4::new(state[1], state[2], state[3], state[4]);
        self.last_force = state[5];
        self.last_stiffness = state[6];
        self.input = ObserverInput {
            force: state[7],
            stiffness: state[8],
            previous_actuation: state[9],
            readings,
        };
        self.pending = None;
        Ok(())
    }
}

/// The observer law with the gains of a design report file, for the `observer gains` command.
pub fn describe_design_file(path: &std::path::Path) -> Result<String, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let g = protocol::gains::DesignGains::from_json(&text)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let v = |l: &[f64; 4]| format!("[{:e}, {:e}, {:e}, {:e}]", l[0], l[1], l[2], l[3]);
    Ok(match g.observer.l {
    ObserverGains::Paper([l1, l2]) => format!(
        "dzhat/dt = A(k) zhat + B u + (mu1(k) L1 + mu2(k) L2) (y - k zhat1)\n  L1 = {}\n  L2 = {}\n",
        v(&l1),
        v(&l2)
    ),
    ObserverGains::Normalized(l) => format!(
        "dzhat/dt = A(k) zhat + B u + L K0 (y/k - zhat1)\n  L = {}\n",
        v(&l)
    ),
    ObserverGains::Instrumented(cols) => {
        let mut s = "dzhat/dt = A(0) zhat + B fa + E y + sum_j L_j (m_j - C_j zhat - D_j y)\n".to_string();
        for (sensor, l) in Sensor::KINEMATIC.iter().zip(&cols) {
            s.push_str(&format!("  L_{} = {}\n", sensor.as_str(), v(l)));
        }
        s
    }
})
}

#[cfg(test)]
mod tests;
