//! The design handed to the participants: they never re-solve the LMIs.

use serde::{Deserialize, Serialize};

use crate::scenario::ObserverForm;

/// State feedback with integral action: u = −K·[ẑ1, ẑ2, ẑ3, ẑ4, w] − K_a·f̂_a, where f̂_a is
/// the actuator force the controller replays from its own commands (`K_a` only in the
/// catenary-aware design, which models the actuator's lag).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerGains {
    #[serde(rename = "K")]
    pub k: [f64; 5],
    #[serde(
        rename = "K_actuator",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub k_actuator: Option<f64>,
    /// Resonators tuned to the span-passing harmonics (catenary-aware design with
    /// `controller.span_harmonics`): each adds −K_r·r to u, r its oscillator's state.
    #[serde(default, skip_serializing_if = "Resonators::is_empty")]
    pub resonators: Resonators,
}

pub use crate::scenario::MAX_RESONATORS;

/// One resonator: the oscillator r̈ = −ω²·r + (y_d − y) in the state [r, ṙ], and its gain.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Resonator {
    /// Its frequency ω, rad/s.
    pub omega: f64,
    /// Gains on [r, ṙ]: u gets −K·[r, ṙ].
    #[serde(rename = "K")]
    pub k: [f64; 2],
}

/// Up to [`MAX_RESONATORS`] resonators, in order; serialised as a list.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(into = "Vec<Resonator>", try_from = "Vec<Resonator>")]
pub struct Resonators {
    items: [Resonator; MAX_RESONATORS],
    len: usize,
}

impl Resonators {
    /// None if there are more than [`MAX_RESONATORS`].
    pub fn new(list: &[Resonator]) -> Option<Resonators> {
        if list.len() > MAX_RESONATORS {
            return None;
        }
        let mut items = [Resonator::default(); MAX_RESONATORS];
        items[..list.len()].copy_from_slice(list);
        Some(Resonators {
            items,
            len: list.len(),
        })
    }

    pub fn as_slice(&self) -> &[Resonator] {
        &self.items[..self.len]
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn len(&self) -> usize {
        self.len
    }
}

impl From<Resonators> for Vec<Resonator> {
    fn from(r: Resonators) -> Vec<Resonator> {
        r.as_slice().to_vec()
    }
}

impl TryFrom<Vec<Resonator>> for Resonators {
    type Error = String;
    fn try_from(list: Vec<Resonator>) -> Result<Resonators, String> {
        Resonators::new(&list).ok_or_else(|| {
            format!(
                "{} resonators, at most {MAX_RESONATORS} are supported",
                list.len()
            )
        })
    }
}

/// Observer gains, in the structure of the chosen observer form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ObserverGains {
    /// [L1, L2], L1 designed at K̲ and L2 at K̄; applied as (μ1·L1 + μ2·L2)(y − k·ẑ1).
    Paper([[f64; 4]; 2]),
    /// One gain, applied as L·K0·(y/k − ẑ1).
    Normalized([f64; 4]),
    /// L (4 × 5): column j multiplies the innovation of kinematic channel
    /// `Sensor::KINEMATIC[j]` (zero for a channel the scenario does not measure). Stored as
    /// five columns of four.
    Instrumented([[f64; 4]; 5]),
}

impl ObserverGains {
    pub fn form(&self) -> ObserverForm {
        match self {
            ObserverGains::Paper(_) => ObserverForm::Paper,
            ObserverGains::Normalized(_) => ObserverForm::Normalized,
            ObserverGains::Instrumented(_) => ObserverForm::Instrumented,
        }
    }

    /// The gains as the flat list the wire carries.
    pub fn flat(&self) -> Vec<f64> {
        match self {
            ObserverGains::Paper([l1, l2]) => l1.iter().chain(l2).copied().collect(),
            ObserverGains::Normalized(l) => l.to_vec(),
            ObserverGains::Instrumented(cols) => cols.iter().flatten().copied().collect(),
        }
    }

    /// From the flat list of [`ObserverGains::flat`] for `form` (None if the length is wrong).
    pub fn from_flat(form: ObserverForm, g: &[f64]) -> Option<ObserverGains> {
        let four = |i: usize| [g[i], g[i + 1], g[i + 2], g[i + 3]];
        match (form, g.len()) {
            (ObserverForm::Paper, 8) => Some(ObserverGains::Paper([four(0), four(4)])),
            (ObserverForm::Normalized, 4) => Some(ObserverGains::Normalized(four(0))),
            (ObserverForm::Instrumented, 20) => Some(ObserverGains::Instrumented([
                four(0),
                four(4),
                four(8),
                four(12),
                four(16),
            ])),
            _ => None,
        }
    }
}

/// How the observer integrates its ODE over a communication step (part of what a run
/// executes, so it travels with the gains and is recorded in the Instantiate).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObserverIntegration {
    /// Exactly, for the observer with the stiffness frozen at the step's mean and the
    /// measurements interpolated linearly: a matrix exponential per step, whatever L.
    Exact,
    /// `substeps` classical RK4 steps with the stiffness interpolated too: what runs recorded
    /// with protocol version 3 or earlier executed, kept so that they replay.
    Rk4 { substeps: u32 },
}

impl ObserverIntegration {
    /// The name the wire carries (`Instantiate.observer_integration`).
    pub fn as_str(self) -> &'static str {
        match self {
            ObserverIntegration::Exact => "exact",
            ObserverIntegration::Rk4 { .. } => "rk4",
        }
    }

    /// RK4 substeps per step (0 for the exact integration).
    pub fn substeps(self) -> u32 {
        match self {
            ObserverIntegration::Exact => 0,
            ObserverIntegration::Rk4 { substeps } => substeps,
        }
    }
}

/// The gains part of the orchestrator's design report (`orchestrator design --json`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct DesignGains {
    pub controller: ControllerGains,
    pub observer: ObserverPart,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct ObserverPart {
    pub form: ObserverForm,
    #[serde(rename = "L")]
    pub l: ObserverGains,
}

impl DesignGains {
    /// Parses a design report; the gains' structure must match the declared observer form.
    pub fn from_json(text: &str) -> Result<DesignGains, String> {
        let g: DesignGains = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if g.observer.l.form() != g.observer.form {
            return Err(format!(
                "observer.L has the structure of form `{}` but observer.form is `{}`",
                g.observer.l.form().as_str(),
                g.observer.form.as_str()
            ));
        }
        Ok(g)
    }
}

#[cfg(test)]
#[path = "tests/gains.rs"]
mod tests;
