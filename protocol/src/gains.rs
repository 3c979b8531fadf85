//! The design handed to the participants: they never re-solve the LMIs.

use serde::{Deserialize, Serialize};

use crate::scenario::ObserverForm;

/// State feedback with integral action: u = −K·[ẑ1, ẑ2, ẑ3, ẑ4, w].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerGains {
    #[serde(rename = "K")]
    pub k: [f64; 5],
}

/// Observer gains, in the structure of the chosen observer form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ObserverGains {
    /// [L1, L2], L1 designed at K̲ and L2 at K̄; applied as (μ1·L1 + μ2·L2)(y − k·ẑ1).
    Paper([[f64; 4]; 2]),
    /// One gain, applied as L·K0·(y/k − ẑ1).
    Normalized([f64; 4]),
}

impl ObserverGains {
    pub fn form(&self) -> ObserverForm {
        match self {
            ObserverGains::Paper(_) => ObserverForm::Paper,
            ObserverGains::Normalized(_) => ObserverForm::Normalized,
        }
    }
}
