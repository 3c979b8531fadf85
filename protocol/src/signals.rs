//! Values exchanged at one communication point k (time t_k = t0 + k·h).

/// What the plant publishes at t_k. `state` is the true plant state, for logging and analysis;
/// the observer and controller only use `force` and the scheduling variables `stiffness`,
/// `position`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOutput {
    /// Position along the line s(t_k), m.
    pub position: f64,
    /// Catenary stiffness k(t_k), N/m.
    pub stiffness: f64,
    /// Contact force y_k = k(t_k)·x1(t_k), N.
    pub force: f64,
    /// True state [x1, x1dot, x2, x2dot] at t_k.
    pub state: [f64; 4],
}

/// Inputs of the observer at t_k: the new measurement and the actuator force that was applied
/// over the interval that just ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverInput {
    /// y_k, N.
    pub force: f64,
    /// k_k, N/m.
    pub stiffness: f64,
    /// u_k−1, applied on [t_k−1, t_k) (ignored at k = 0).
    pub previous_actuation: f64,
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
