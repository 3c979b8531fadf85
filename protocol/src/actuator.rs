//! The declared actuator (`[actuator]`) as a discrete-time law at the communication step: the
//! plant applies it, and the observer and controller of the catenary-aware design replay it
//! from the commands they know, so all three agree on the applied force bit for bit.
//!
//! Over step k, [t_k, t_k+1), with the command u_k:
//! 1. saturation: c = clamp(u_k, force_min, force_max);
//! 2. rate limit (if declared): c = clamp(c, c_k−1 − R·h, c_k−1 + R·h);
//! 3. first-order lag f' = (c − f)/τ, solved exactly with c held:
//!    f(t_k + θ) = c + (f_k − c)·e^(−θ/τ), so f_k+1 = c + (f_k − c)·e^(−h/τ);
//! 4. the mechanics receive the mean over the step, f̄_k = c + (f_k − c)·(τ/h)·(1 − e^(−h/τ)),
//!    which is the exact impulse of the lagged force over the step (τ = 0: f̄_k = c).

use crate::scenario::{ActuatorConfig, Scenario};

/// The actuator's state and parameters. `Actuator::ideal()` applies u unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    force_min: f64,
    force_max: f64,
    rate_step: f64,
    /// e^(−h/τ) and (τ/h)(1 − e^(−h/τ)); 0 and 0 without lag.
    decay: f64,
    mean_weight: f64,
    /// Applied force f_k at the current communication point, N.
    force: f64,
    /// The limited command of the previous step (the rate limiter's memory), N.
    command: f64,
}

impl Actuator {
    /// u passes unchanged (no section `[actuator]`).
    pub fn ideal() -> Actuator {
        Actuator {
            force_min: f64::NEG_INFINITY,
            force_max: f64::INFINITY,
            rate_step: f64::INFINITY,
            decay: 0.0,
            mean_weight: 0.0,
            force: 0.0,
            command: 0.0,
        }
    }

    /// The actuator of `config` at communication step `h`, applying `initial_force` at t_0.
    pub fn new(config: &ActuatorConfig, h: f64, initial_force: f64) -> Actuator {
        let tau = config.time_constant;
        let (decay, mean_weight) = if tau > 0.0 {
            let d = (-h / tau).exp();
            // (τ/h)(1 − e^(−h/τ)) via exp_m1 for accuracy at h ≪ τ.
            (d, -(tau / h) * (-h / tau).exp_m1())
        } else {
            (0.0, 0.0)
        };
        let f0 = initial_force.clamp(config.force_min, config.force_max);
        Actuator {
            force_min: config.force_min,
            force_max: config.force_max,
            rate_step: config.rate_limit.map_or(f64::INFINITY, |r| r * h),
            decay,
            mean_weight,
            force: f0,
            command: f0,
        }
    }

    /// The scenario's actuator (ideal without `[actuator]`), starting at `initial_force`.
    pub fn of(scenario: &Scenario, initial_force: f64) -> Actuator {
        match &scenario.actuator {
            Some(a) => Actuator::new(a, scenario.simulation.step, initial_force),
            None => Actuator::ideal(),
        }
    }

    /// The force applied at the current communication point, N.
    pub fn force(&self) -> f64 {
        self.force
    }

    /// The limited command step k's u_k gives: saturation, then the rate limit.
    pub fn limited(&self, u: f64) -> f64 {
        let c = u.clamp(self.force_min, self.force_max);
        if self.rate_step.is_finite() {
            c.clamp(self.command - self.rate_step, self.command + self.rate_step)
        } else {
            c
        }
    }

    /// Whether u_k lies outside the force range (the actuator saturates on it).
    pub fn saturates(&self, u: f64) -> bool {
        u < self.force_min || u > self.force_max
    }

    /// Applies u_k over one step: returns the mean force over the step (what the mechanics
    /// receive) and advances the state to t_k+1.
    pub fn step(&mut self, u: f64) -> f64 {
        if self.force_min == f64::NEG_INFINITY && self.rate_step == f64::INFINITY {
            // Ideal: exactly u, with no arithmetic that could change its bits.
            self.force = u;
            self.command = u;
            return u;
        }
        let c = self.limited(u);
        let mean = c + (self.force - c) * self.mean_weight;
        self.force = c + (self.force - c) * self.decay;
        self.command = c;
        mean
    }

    /// (e^(−h/τ), (τ/h)(1 − e^(−h/τ))): in the linear region (no saturation, no rate limit)
    /// a step is f̄_k = c + (f_k − c)·mean_weight and f_k+1 = c + (f_k − c)·decay; both 0
    /// without lag. The sampled-loop certificate builds its map from these.
    pub fn lag_coefficients(&self) -> (f64, f64) {
        (self.decay, self.mean_weight)
    }

    /// [applied force, limiter memory], for snapshots.
    pub fn state(&self) -> [f64; 2] {
        [self.force, self.command]
    }

    pub fn set_state(&mut self, state: [f64; 2]) {
        self.force = state[0];
        self.command = state[1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(tau: f64, rate: Option<f64>) -> ActuatorConfig {
        ActuatorConfig {
            force_min: 0.0,
            force_max: 300.0,
            time_constant: tau,
            rate_limit: rate,
        }
    }

    #[test]
    fn the_lag_follows_the_closed_form_step_response_at_every_sample() {
        let (h, tau) = (0.001, 0.02);
        let mut a = Actuator::new(&config(tau, None), h, 100.0);
        for k in 1..=200u32 {
            let mean = a.step(250.0);
            let t = k as f64 * h;
            let exact = 250.0 - 150.0 * (-t / tau).exp();
            assert!(
                (a.force() - exact).abs() < 1e-9,
                "k {k}: {} vs {exact}",
                a.force()
            );
            // The mean over the step is the integral of the closed form over it, divided by h.
            let t0 = t - h;
            let integral = 250.0 * h + 150.0 * tau * ((-t / tau).exp() - (-t0 / tau).exp());
            assert!((mean - integral / h).abs() < 1e-9);
            assert!(
                mean < a.force() || k == 0,
                "a rising lag's mean lies below its end value"
            );
        }
    }

    #[test]
    fn saturation_clamps_to_the_declared_range_and_the_rate_limit_to_r_h() {
        let h = 0.001;
        let mut a = Actuator::new(&config(0.0, None), h, 100.0);
        assert_eq!(a.step(1000.0), 300.0);
        assert_eq!(a.step(-50.0), 0.0);
        assert!(a.saturates(-0.1) && a.saturates(300.1) && !a.saturates(150.0));
        let mut r = Actuator::new(&config(0.0, Some(10_000.0)), h, 100.0);
        // 10 000 N/s over 1 ms: at most 10 N per step, so 200 N is reached after 10 steps.
        for k in 1..=12 {
            let f = r.step(200.0);
            let expected = (100.0 + 10.0 * k as f64).min(200.0);
            assert!((f - expected).abs() < 1e-9, "k {k}: {f} vs {expected}");
        }
    }

    #[test]
    fn the_ideal_actuator_passes_u_bit_for_bit() {
        let mut a = Actuator::ideal();
        for u in [0.1, -3.0e5, 1.0 / 3.0, -0.0] {
            assert_eq!(a.step(u).to_bits(), u.to_bits());
        }
    }
}
