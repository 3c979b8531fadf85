//! The plant's sensors (`[sensors]`): what an instrumented pantograph measures, with seeded
//! white Gaussian noise.
//!
//! The noise of communication point k comes from its own ChaCha8 stream (seed `sensors.seed`,
//! stream k), drawn in the order of `sensors.measure`: any step's readings can be produced
//! again from the seed alone, so a resumed or distributed run measures exactly what the
//! in-process run measured, without carrying a generator state.

use protocol::scenario::{Scenario, Sensor};
use protocol::signals::Readings;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The declared sensors with their noise levels.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    measure: Vec<Sensor>,
    noise: Vec<f64>,
    seed: u64,
    /// Head mass, suspension stiffness and damping: the head's acceleration from its forces.
    m1: f64,
    k1: f64,
    b1: f64,
}

impl Sensors {
    pub fn of(scenario: &Scenario) -> Sensors {
        let p = &scenario.pantograph;
        let (measure, noise, seed) = match &scenario.sensors {
            Some(s) => (
                s.measure.clone(),
                s.noise
                    .clone()
                    .unwrap_or_else(|| vec![0.0; s.measure.len()]),
                s.seed,
            ),
            None => (Vec::new(), Vec::new(), 0),
        };
        Sensors {
            measure,
            noise,
            seed,
            m1: p.m1,
            k1: p.k1,
            b1: p.b1,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.measure.is_empty()
    }

    /// The head's absolute acceleration from the forces on it: suspension minus contact force
    /// (the model has no gravity: the static uplift balances it).
    #[inline]
    pub fn head_acceleration(&self, state: &[f64; 4], force: f64) -> f64 {
        let [x1, v1, x2, v2] = *state;
        (self.k1 * (x2 - x1) + self.b1 * (v2 - v1) - force) / self.m1
    }

    /// The readings at communication point `step` of a plant in `state` with contact force
    /// `force`.
    pub fn read(&self, step: u64, state: &[f64; 4], force: f64) -> Readings {
        if self.measure.is_empty() {
            return Readings::none();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(step);
        let mut values = [0.0; protocol::scenario::MAX_SENSORS];
        for (i, (sensor, &sigma)) in self.measure.iter().zip(&self.noise).enumerate() {
            let exact = match sensor {
                Sensor::Force => force,
                Sensor::HeadDisplacement => state[0],
                Sensor::HeadVelocity => state[1],
                Sensor::HeadAcceleration => self.head_acceleration(state, force),
                Sensor::FrameDisplacement => state[2],
                Sensor::FrameVelocity => state[3],
            };
            // Draw for every sensor, noisy or not, so one sensor's noise does not depend on
            // whether another's is zero.
            let n: f64 = StandardNormal.sample(&mut rng);
            values[i] = if sigma > 0.0 {
                exact + sigma * n
            } else {
                exact
            };
        }
        Readings::from_slice(&values[..self.measure.len()]).unwrap_or_default()
    }
}

#[cfg(test)]
#[path = "tests/sensors.rs"]
mod tests;
