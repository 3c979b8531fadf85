//! Values exchanged at one communication point k (time t_k = t0 + k·h).

use crate::scenario::MAX_SENSORS;

/// Time of communication point k, t0 + k·h: from the integer step, never accumulated. Every
/// participant, the engine and the recording use this one function, so their times agree to
/// the bit.
#[inline]
pub fn time_of_step(t0: f64, h: f64, k: u64) -> f64 {
    t0 + k as f64 * h
}

/// The sensor readings of one communication point, in the order of `sensors.measure`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readings {
    values: [f64; MAX_SENSORS],
    len: usize,
}

impl Default for Readings {
    fn default() -> Self {
        Readings::none()
    }
}

impl Readings {
    /// No sensors declared.
    pub const fn none() -> Readings {
        Readings {
            values: [0.0; MAX_SENSORS],
            len: 0,
        }
    }

    /// At most [`MAX_SENSORS`] values (None if more).
    pub fn from_slice(v: &[f64]) -> Option<Readings> {
        if v.len() > MAX_SENSORS {
            return None;
        }
        let mut r = Readings::none();
        r.values[..v.len()].copy_from_slice(v);
        r.len = v.len();
        Some(r)
    }

    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// What the plant publishes at t_k. `state` is the true plant state, for logging and analysis;
/// the observer and controller only use `force` (or, with `[sensors]`, the readings) and the
/// scheduling variables `stiffness`, `position`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOutput {
    /// Position along the line s(t_k), m.
    pub position: f64,
    /// Catenary stiffness k(t_k), N/m.
    pub stiffness: f64,
    /// Contact force y_k = k(t_k)·x1(t_k), N (the true force).
    pub force: f64,
    /// True state [x1, x1dot, x2, x2dot] at t_k.
    pub state: [f64; 4],
    /// What the sensors of `[sensors]` measure at t_k (empty without the section).
    pub readings: Readings,
    /// The force the actuator of `[actuator]` applies at t_k (None: ideal actuator).
    pub actuator_force: Option<f64>,
}

/// Inputs of the observer at t_k: the new measurement and the actuator force that was applied
/// over the interval that just ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverInput {
    /// y_k, N (the measured force when `[sensors]` measures it).
    pub force: f64,
    /// k_k, N/m.
    pub stiffness: f64,
    /// u_k−1, applied on [t_k−1, t_k) (ignored at k = 0).
    pub previous_actuation: f64,
    /// The sensor readings of t_k.
    pub readings: Readings,
}

/// Inputs of the controller at t_k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerInput {
    /// Estimate ẑ_k.
    pub estimate: [f64; 4],
    /// Measured contact force y_k (drives the integrator).
    pub force: f64,
}

/// Outputs of the controller at t_k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerOutput {
    /// u_k = −K·[ẑ_k; w_k], held on [t_k, t_k+1).
    pub actuation: f64,
    /// Integrator state w_k.
    pub integral: f64,
}

impl PlantOutput {
    /// The force the observer and controller receive: the force sensor's reading when one is
    /// declared (`force_index`: its place in `sensors.measure`), else the true force.
    #[inline]
    pub fn measured_force(&self, force_index: Option<usize>) -> f64 {
        match force_index {
            Some(i) if i < self.readings.len() => self.readings.as_slice()[i],
            _ => self.force,
        }
    }
}
