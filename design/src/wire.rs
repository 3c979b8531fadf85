//! What the pantograph head feels of the wire beyond its static stiffness, and the robust part
//! of a catenary-aware design's report. Apart from the synthesis, so that the controller's
//! design type can carry it without depending on the synthesis that fills it.

use crate::DesignError;

/// What the pantograph head feels at the contact point, beyond the static stiffness k.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WireModel {
    /// Equivalent wire mass moving with the head, kg.
    pub mass: f64,
    /// Wave damping at the contact point, N s/m.
    pub damping: f64,
    /// Where the values come from (the contact wire's wave impedance, or "massless spring").
    pub source: String,
}

impl WireModel {
    /// The lumped plants' catenary: a massless spring, exactly.
    pub fn spring() -> WireModel {
        WireModel {
            mass: 0.0,
            damping: 0.0,
            source: "massless spring (the lumped plant's catenary)".into(),
        }
    }

    /// The wire model of a scenario: on the finite-element line, the contact wire's wave
    /// impedance 2·√(T·ρ) as a damper at the contact point (a point force on a tensioned string
    /// sends waves both ways: its driving-point impedance is exactly that, real and frequency-
    /// independent); the lumped catenaries are springs. The value comes from the line's own
    /// parameters in closed form, not from a fit to the runs.
    pub fn of(scenario: &protocol::Scenario) -> Result<WireModel, DesignError> {
        let fidelity = plant_model::fidelity::of(scenario)?;
        let Some(p) = fidelity.line() else {
            return Ok(WireModel::spring());
        };
        let (t, rho) = (p.contact_wire.tension, p.contact_wire.mass_per_length);
        Ok(WireModel::wave_impedance(t, rho))
    }

    /// A string of tension `tension` (N) and line density `mass_per_length` (kg/m) loaded at a
    /// point: no added mass, damping 2·√(T·ρ).
    pub fn wave_impedance(tension: f64, mass_per_length: f64) -> WireModel {
        let damping = 2.0 * (tension * mass_per_length).sqrt();
        WireModel {
            mass: 0.0,
            damping,
            source: format!(
                "contact wire's wave impedance 2*sqrt(T*rho) = {damping:.1} N s/m (T = {tension} N, rho = {mass_per_length} kg/m)"
            ),
        }
    }
}

/// The robust part of a catenary-aware controller design, for the report.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobustInfo {
    pub wire: WireModel,
    /// Actuator time constant the model used, s (0: ideal).
    pub actuator_time_constant: f64,
    /// Bound γ on the H∞ norm from r/(F/k̄) to z/F (dimensionless), at the solution.
    pub hinf_bound: f64,
    pub effort_weight: f64,
    /// The pole region: −beta ≤ Re s ≤ −alpha.
    pub alpha: f64,
    pub beta: f64,
}
