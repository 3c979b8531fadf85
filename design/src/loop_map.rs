//! The one-step map of the sampled loop in closed form, built from its parts as they execute:
//! the plant's exact zero-order-hold discretisation (the design model: the lumped pantograph on
//! a constant stiffness k, bilateral contact, the declared actuator's lag), the observer's
//! update over one step (its exponential step, or the RK4 of an older recording), and the
//! controller's law with its integrator, actuator replica and resonators.
//!
//! At a fixed k the loop is linear in its state (constant offsets such as y_d aside), and this
//! is the matrix of x_k ↦ x_k+1. The state at communication point k is what the participants
//! hold there once the inputs of k are exchanged (a checkpoint's point): the plant's z_k and
//! applied force, the observer's ẑ_k−1, y_k−1, u_k−1 (and, instrumented, its actuator replica
//! and readings of k−1), the controller's w_k−1, actuator replica and resonators. Saturation,
//! rate limits, contact loss and sensor noise are outside it.
//!
//! The orchestrator's tests check it against central differences of the engine's own step.

use nalgebra::{DMatrix, Matrix4, RowDVector, Vector4};
use plant_model::discrete::{zero_order_hold, AffineInputStep};
use plant_model::{Pantograph, Polytope};
use protocol::scenario::Sensor;
use protocol::{Actuator, ControllerGains, ObserverGains, ObserverIntegration, Scenario};

/// One coordinate of the loop state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopState {
    /// The plant's z_k, index 0..4.
    Plant(usize),
    /// The plant actuator's applied force f_k (with `[actuator]`).
    PlantActuator,
    /// The observer's committed estimate ẑ_k−1, index 0..4.
    Estimate(usize),
    /// The measured force of k−1 (observer and controller both hold it).
    PreviousForce,
    /// u_k−1, which the observer integrates the step with.
    PreviousCommand,
    /// The instrumented observer's actuator replica at t_k−1.
    ObserverActuator,
    /// The instrumented observer's reading of k−1 of the sensor at this index of
    /// `sensors.measure`.
    PreviousReading(usize),
    /// The controller's integrator w_k−1.
    Integral,
    /// The controller's actuator replica at t_k (catenary-aware design).
    ControllerActuator,
    /// Resonator i's [r, ṙ]_k−1, component j.
    Resonator(usize, usize),
}

/// What the map is built from: the scenario's pantograph, actuator, sensors and step, and the
/// design the participants run.
#[derive(Debug, Clone, Copy)]
pub struct LoopParts<'a> {
    pub scenario: &'a Scenario,
    pub polytope: Polytope,
    pub controller: &'a ControllerGains,
    pub observer: &'a ObserverGains,
    pub integration: ObserverIntegration,
}

/// The matrix of the one-step map and the meaning of each coordinate.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopMap {
    pub matrix: DMatrix<f64>,
    pub states: Vec<LoopState>,
}

impl LoopMap {
    /// The map without the coordinates nothing depends on: a state whose column is zero is
    /// overwritten every step (an ideal actuator's "lag", say), so the others evolve alone and
    /// it follows them. Repeated until every remaining column is used.
    pub fn reduced(&self) -> LoopMap {
        let mut keep: Vec<usize> = (0..self.states.len()).collect();
        loop {
            let used: Vec<usize> = keep
                .iter()
                .copied()
                .filter(|&j| keep.iter().any(|&i| self.matrix[(i, j)] != 0.0))
                .collect();
            if used.len() == keep.len() {
                break;
            }
            keep = used;
        }
        LoopMap {
            matrix: self.matrix.select_rows(&keep).select_columns(&keep),
            states: keep.iter().map(|&i| self.states[i]).collect(),
        }
    }
}

/// Linear forms over the loop state: each quantity of the step is a row of coefficients.
struct Forms {
    n: usize,
}

impl Forms {
    fn zero(&self) -> RowDVector<f64> {
        RowDVector::zeros(self.n)
    }

    fn unit(&self, i: usize) -> RowDVector<f64> {
        let mut r = self.zero();
        r[i] = 1.0;
        r
    }

    /// A 4-vector of forms (rows of a 4 × n matrix).
    fn stack(&self, rows: [RowDVector<f64>; 4]) -> DMatrix<f64> {
        DMatrix::from_rows(&rows)
    }
}

/// The state layout of a loop: which coordinates exist, in order.
fn layout(
    scenario: &Scenario,
    controller: &ControllerGains,
    observer: &ObserverGains,
) -> Vec<LoopState> {
    let mut s: Vec<LoopState> = (0..4).map(LoopState::Plant).collect();
    if scenario.actuator.is_some() {
        s.push(LoopState::PlantActuator);
    }
    s.extend((0..4).map(LoopState::Estimate));
    s.extend([LoopState::PreviousForce, LoopState::PreviousCommand]);
    if matches!(observer, ObserverGains::Instrumented(_)) {
        s.push(LoopState::ObserverActuator);
        for (i, sensor) in scenario.sensor_list().iter().enumerate() {
            if sensor.kinematic_index().is_some() {
                s.push(LoopState::PreviousReading(i));
            }
        }
    }
    s.push(LoopState::Integral);
    if controller.k_actuator.is_some() {
        s.push(LoopState::ControllerActuator);
    }
    for i in 0..controller.resonators.len() {
        s.extend([LoopState::Resonator(i, 0), LoopState::Resonator(i, 1)]);
    }
    s
}

/// The observer's exact step, or the RK4 one of an older recording, for dynamics F.
fn observer_step(f: &Matrix4<f64>, h: f64, integration: ObserverIntegration) -> AffineInputStep {
    match integration {
        ObserverIntegration::Exact => AffineInputStep::new(f, h),
        ObserverIntegration::Rk4 { substeps } => AffineInputStep::rk4(f, h, substeps.max(1)),
    }
}

/// The one-step map at stiffness k and step h.
pub fn one_step_map(parts: &LoopParts, k: f64, h: f64) -> LoopMap {
    let LoopParts {
        scenario,
        polytope,
        controller,
        observer,
        integration,
    } = *parts;
    let p = Pantograph::from_config(&scenario.pantograph);
    let states = layout(scenario, controller, observer);
    let at = |s: LoopState| states.iter().position(|&x| x == s);
    let n = states.len();
    let forms = Forms { n };
    let var = |s: LoopState| at(s).map_or_else(|| forms.zero(), |i| forms.unit(i));
    let mut next = DMatrix::<f64>::zeros(n, n);
    let mut set = |s: LoopState, row: &RowDVector<f64>| {
        if let Some(i) = at(s) {
            next.set_row(i, row);
        }
    };

    let mut scenario_h = scenario.clone();
    scenario_h.simulation.step = h;
    let (decay, mean_weight) =
        Actuator::of(&scenario_h, scenario.initial_actuator_force()).lag_coefficients();
    // One step of the declared actuator in its linear region: (mean force, next state).
    let lag = |force: &RowDVector<f64>, command: &RowDVector<f64>| {
        (
            command + (force - command) * mean_weight,
            command + (force - command) * decay,
        )
    };

    // 1. The plant's outputs at k: y_k = k·x1 and the readings.
    let z: [RowDVector<f64>; 4] = [0, 1, 2, 3].map(|i| var(LoopState::Plant(i)));
    let y = &z[0] * k;
    let reading = |sensor: Sensor| -> RowDVector<f64> {
        match sensor {
            Sensor::Force => y.clone(),
            Sensor::HeadDisplacement => z[0].clone(),
            Sensor::HeadVelocity => z[1].clone(),
            Sensor::HeadAcceleration => {
                ((&z[2] - &z[0]) * p.k1 + (&z[3] - &z[1]) * p.b1 - &y) / p.m1
            }
            Sensor::FrameDisplacement => z[2].clone(),
            Sensor::FrameVelocity => z[3].clone(),
        }
    };

    // 2. The observer completes [t_k−1, t_k]: ż = F·z + g(τ), g affine in τ.
    let (y_prev, u_prev) = (
        var(LoopState::PreviousForce),
        var(LoopState::PreviousCommand),
    );
    let b = p.b();
    let column =
        |v: Vector4<f64>, form: &RowDVector<f64>| DMatrix::from_fn(4, n, |r, c| v[r] * form[c]);
    let (f, g0, g1) = match observer {
        ObserverGains::Paper([l1, l2]) => {
            let (mu1, mu2) = polytope.weights(k);
            let l = Vector4::from(*l1) * mu1 + Vector4::from(*l2) * mu2;
            let f = p.a(k) - l * Pantograph::c(k);
            let g = |y: &RowDVector<f64>| column(b, &u_prev) + column(l, y);
            (f, g(&y_prev), g(&y))
        }
        ObserverGains::Normalized(l) => {
            let l = Vector4::from(*l);
            let k0 = scenario.nominal_stiffness(polytope.k_min, polytope.k_max);
            let f = p.a(k) - l * Pantograph::c(k0);
            let g = |y: &RowDVector<f64>| column(b, &u_prev) + column(l * (k0 / k), y);
            (f, g(&y_prev), g(&y))
        }
        ObserverGains::Instrumented(cols) => {
            let (fa, fo_next) = lag(&var(LoopState::ObserverActuator), &u_prev);
            set(LoopState::ObserverActuator, &fo_next);
            let mut f = p.a(0.0);
            let e = Vector4::new(0.0, -1.0 / p.m1, 0.0, 0.0);
            let mut g0 = column(b, &fa) + column(e, &y_prev);
            let mut g1 = column(b, &fa) + column(e, &y);
            for (i, &sensor) in scenario.sensor_list().iter().enumerate() {
                let Some(j) = sensor.kinematic_index() else {
                    continue;
                };
                let l = Vector4::from(cols[j]);
                // The reading's prediction C_j·z + D_j·λ (D only for the acceleration).
                let (c_row, d) = match sensor {
                    Sensor::HeadDisplacement => {
                        (nalgebra::RowVector4::new(1.0, 0.0, 0.0, 0.0), 0.0)
                    }
                    Sensor::HeadVelocity => (nalgebra::RowVector4::new(0.0, 1.0, 0.0, 0.0), 0.0),
                    Sensor::HeadAcceleration => (
                        nalgebra::RowVector4::new(-p.k1, -p.b1, p.k1, p.b1) / p.m1,
                        -1.0 / p.m1,
                    ),
                    Sensor::FrameDisplacement => {
                        (nalgebra::RowVector4::new(0.0, 0.0, 1.0, 0.0), 0.0)
                    }
                    _ => (nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0), 0.0),
                };
                f -= l * c_row;
                let m_prev = var(LoopState::PreviousReading(i));
                g0 += column(l, &(&m_prev - &y_prev * d));
                g1 += column(l, &(reading(sensor) - &y * d));
                set(LoopState::PreviousReading(i), &reading(sensor));
            }
            (f, g0, g1)
        }
    };
    let step = observer_step(&f, h, integration);
    let zhat_prev = forms.stack([0, 1, 2, 3].map(|i| var(LoopState::Estimate(i))));
    let to_dyn = |m: &Matrix4<f64>| DMatrix::from_fn(4, 4, |r, c| m[(r, c)]);
    let zhat = to_dyn(&step.phi) * zhat_prev
        + to_dyn(&step.gamma0) * &g0
        + to_dyn(&step.gamma1) * (&g1 - &g0);

    // 3. The controller: w_k, the resonators, u_k (the target's offset aside).
    let error = -(&y_prev + &y) * 0.5;
    let w = var(LoopState::Integral) + &error * h;
    let mut feedback = &w * controller.k[4];
    for i in 0..4 {
        feedback += zhat.row(i) * controller.k[i];
    }
    if let Some(ka) = controller.k_actuator {
        feedback += var(LoopState::ControllerActuator) * ka;
    }
    for (i, r) in controller.resonators.as_slice().iter().enumerate() {
        let (s, c) = (r.omega * h).sin_cos();
        let om = r.omega;
        let (x, v) = (
            var(LoopState::Resonator(i, 0)),
            var(LoopState::Resonator(i, 1)),
        );
        let x_next = &x * c + &v * (s / om) + &error * ((1.0 - c) / (om * om));
        let v_next = &x * (-om * s) + &v * c + &error * (s / om);
        feedback += &x_next * r.k[0] + &v_next * r.k[1];
        set(LoopState::Resonator(i, 0), &x_next);
        set(LoopState::Resonator(i, 1), &v_next);
    }
    let u = -feedback;
    if controller.k_actuator.is_some() {
        let (_, fc_next) = lag(&var(LoopState::ControllerActuator), &u);
        set(LoopState::ControllerActuator, &fc_next);
    }

    // 4. The plant holds u_k (through the actuator) over [t_k, t_k+1]: exact ZOH.
    let applied = if scenario.actuator.is_some() {
        let (mean, f_next) = lag(&var(LoopState::PlantActuator), &u);
        set(LoopState::PlantActuator, &f_next);
        mean
    } else {
        u.clone()
    };
    let (phi, gamma) = zero_order_hold(
        &to_dyn(&p.a(k)),
        &DMatrix::from_column_slice(4, 1, b.as_slice()),
        h,
    );
    let z_now = forms.stack(z.clone());
    let z_next = &phi * z_now + &gamma * &applied;

    for i in 0..4 {
        set(LoopState::Plant(i), &z_next.row(i).into_owned());
        set(LoopState::Estimate(i), &zhat.row(i).into_owned());
    }
    set(LoopState::PreviousForce, &y);
    set(LoopState::PreviousCommand, &u);
    set(LoopState::Integral, &w);
    LoopMap {
        matrix: next,
        states,
    }
}

#[cfg(test)]
#[path = "tests/loop_map.rs"]
mod tests;
