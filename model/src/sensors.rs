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
mod tests {
    use super::*;

    fn scenario(noise: &str, seed: u64) -> Scenario {
        let text = include_str!("../../scenarios/paper.toml").to_string()
            + &format!(
                "\n[sensors]\nmeasure = [\"force\", \"head_displacement\", \"head_acceleration\"]\nnoise = {noise}\nseed = {seed}\n"
            );
        Scenario::from_toml_str(&text, std::path::Path::new("paper.toml")).unwrap()
    }

    #[test]
    fn noise_is_seeded_reproducible_and_of_the_declared_size() {
        let state = [0.02, 0.1, 0.035, 0.0];
        let a = Sensors::of(&scenario("[2.0, 1e-4, 0.0]", 7));
        let b = Sensors::of(&scenario("[2.0, 1e-4, 0.0]", 7));
        let c = Sensors::of(&scenario("[2.0, 1e-4, 0.0]", 8));
        let n = 20_000u64;
        let (mut sum, mut sq) = (0.0, 0.0);
        let mut differs = 0;
        for k in 0..n {
            let (ra, rb, rc) = (
                a.read(k, &state, 100.0),
                b.read(k, &state, 100.0),
                c.read(k, &state, 100.0),
            );
            assert_eq!(ra, rb, "same seed, same step: same readings");
            differs += usize::from(ra.as_slice()[0] != rc.as_slice()[0]);
            let e = ra.as_slice()[0] - 100.0;
            sum += e;
            sq += e * e;
            // The noise-free channel is exact.
            assert_eq!(ra.as_slice()[2], a.head_acceleration(&state, 100.0));
        }
        assert_eq!(
            differs as u64, n,
            "another seed gives other noise at every step"
        );
        let (mean, sd) = (
            sum / n as f64,
            (sq / n as f64 - (sum / n as f64).powi(2)).sqrt(),
        );
        // 20 000 samples: the mean within 4 standard errors, sigma within 3 %.
        assert!(mean.abs() < 4.0 * 2.0 / (n as f64).sqrt(), "mean {mean}");
        assert!((sd - 2.0).abs() < 0.06, "sd {sd}");
    }

    #[test]
    fn head_acceleration_is_the_lumped_models_second_row() {
        let s = scenario("[0.0, 0.0, 0.0]", 0);
        let p = crate::Pantograph::from_config(&s.pantograph);
        let z = nalgebra::Vector4::new(0.02, -0.1, 0.035, 0.3);
        let k = 3000.0;
        let dz = p.derivative(&z, k, 50.0);
        let sensors = Sensors::of(&s);
        let a = sensors.head_acceleration(&[z[0], z[1], z[2], z[3]], k * z[0]);
        assert!(
            (a - dz[1]).abs() < 1e-9 * dz[1].abs().max(1.0),
            "{a} vs {}",
            dz[1]
        );
    }
}
