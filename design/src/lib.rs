//! LMI synthesis of the PAC controller and observer (paper Section IV, ERRATA 6-13), with an
//! a-posteriori check of every LMI and of the eigenvalue regions on the vertices and a grid.

pub mod catenary_aware;
pub mod controller;
mod linalg;
pub mod loop_map;
pub mod observer;
pub mod reach;
pub mod receptance;
pub mod report;
pub mod sampled;
pub mod scaling;
mod wire;

use std::time::Instant;

use plant_model::{Pantograph, Polytope};
use protocol::scenario::{ControlMethod, ObserverForm};
use protocol::Scenario;

pub use controller::ControllerDesign;
pub use lmi::{blas_kernel, single_threaded_blas};
pub use observer::ObserverDesign;
pub use report::DesignReport;

/// Relative tightening of the decay rates that turns the solver's non-strict constraints into
/// the strict LMIs of the paper (see the controller and observer modules).
pub const RATE_MARGIN: f64 = 1e-4;

/// Grid points on [K̲, K̄] for the a-posteriori checks.
pub const GRID_POINTS: usize = 401;

/// Largest x in [lo, hi] with `feasible(x)`, by bisection to hi/4096 (None if lo fails).
/// Used only to explain an infeasible design.
fn largest_feasible(lo: f64, hi: f64, feasible: impl Fn(f64) -> bool) -> Option<f64> {
    if !feasible(lo) {
        return None;
    }
    let (mut ok, mut bad) = (lo, hi);
    while bad - ok > hi.abs().max(1.0) / 4096.0 {
        let mid = 0.5 * (ok + bad);
        if feasible(mid) {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    Some(ok)
}

/// How many times a design that fails a check, or whose solve stops numerically, is solved
/// again with its strictness margins raised.
const STRICTNESS_RETRIES: i32 = 2;

/// Whether a design error may go away with stricter margins: a check failed by a rounding
/// margin, or the interior-point solver stopped numerically (a slightly different problem takes
/// it along another path). A certified infeasibility cannot, nor can bad data.
fn worth_a_stricter_solve(e: &DesignError) -> bool {
    matches!(
        e,
        DesignError::Check(_)
            | DesignError::Solve {
                source: lmi::LmiError::NumericalFailure { .. },
                ..
            }
    )
}

/// Runs `attempt` at strictness 0, then again at 1, 2, … while it fails in a way stricter
/// margins may cure ([`worth_a_stricter_solve`]), at most [`STRICTNESS_RETRIES`] times.
fn with_rising_strictness<T>(
    mut attempt: impl FnMut(i32) -> Result<T, DesignError>,
) -> Result<T, DesignError> {
    let mut strictness = 0;
    loop {
        match attempt(strictness) {
            Err(e) if strictness < STRICTNESS_RETRIES && worth_a_stricter_solve(&e) => {
                strictness += 1
            }
            result => return result,
        }
    }
}

/// A failed a-posteriori check.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub design: &'static str,
    pub check: String,
    pub at: String,
    pub value: f64,
    pub allowed: String,
}

#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    #[error("{design} design: LMI {lmi}: {source}{hint}")]
    Solve {
        design: &'static str,
        lmi: String,
        source: lmi::LmiError,
        /// How far from feasible: the largest feasible value of the design parameter.
        hint: String,
    },
    #[error("{} design rejected by the a-posteriori check `{}` at {}: value {:e}, required {}",
        .0.design, .0.check, .0.at, .0.value, .0.allowed)]
    Check(Check),
    /// The scenario asks the design for what it cannot give (its message names the key).
    #[error("{message}")]
    Scenario { message: String },
    /// The scenario's plant cannot be built (a bad stiffness map, speed profile or line).
    #[error(transparent)]
    Build(#[from] plant_model::BuildError),
}

/// The smallest eigenvalue or largest eigenvalue of one LMI at the solution.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LmiMargin {
    pub name: String,
    /// Vertex stiffness, N/m, when the LMI belongs to a vertex.
    pub stiffness: Option<f64>,
    /// λ_max for "< 0" constraints, λ_min for "> 0" ones.
    pub value: f64,
    pub required: &'static str,
}

impl LmiMargin {
    fn holds(&self) -> bool {
        match self.required {
            "< 0" => self.value < 0.0,
            _ => self.value > 0.0,
        }
    }

    fn require(&self, design: &'static str) -> Result<(), DesignError> {
        if self.holds() {
            return Ok(());
        }
        Err(DesignError::Check(Check {
            design,
            check: self.name.clone(),
            at: self
                .stiffness
                .map_or("the solution".to_string(), |k| format!("k = {k} N/m")),
            value: self.value,
            allowed: self.required.to_string(),
        }))
    }
}

/// What the solver said about the final solve.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SolveInfo {
    pub status: lmi::SolveStatus,
    pub iterations: u32,
    pub solver_ms: f64,
}

impl From<&lmi::Solution> for SolveInfo {
    fn from(s: &lmi::Solution) -> Self {
        SolveInfo {
            status: s.status,
            iterations: s.iterations,
            solver_ms: s.solve_seconds * 1e3,
        }
    }
}

/// Controller and observer of one scenario.
#[derive(Debug, Clone)]
pub struct Design {
    pub polytope: Polytope,
    pub controller: ControllerDesign,
    pub observer: ObserverDesign,
    /// Wall time of the whole design (both syntheses and their checks), ms.
    pub solve_ms: f64,
}

/// Designs controller and observer for a scenario's pantograph and catenary bounds.
pub fn design(scenario: &Scenario) -> Result<Design, DesignError> {
    let (k_min, k_max) = plant_model::build::design_bounds(scenario)?;
    design_for(scenario, Polytope::new(k_min, k_max))
}

/// Designs for explicitly given stiffness bounds (e.g. derived from a stiffness map); the
/// catenary-aware method with the scenario's contact-point wire model
/// ([`catenary_aware::WireModel::of`]: the FE line's wave damping, or a massless spring).
pub fn design_for(scenario: &Scenario, polytope: Polytope) -> Result<Design, DesignError> {
    let wire = catenary_aware::WireModel::of(scenario)?;
    design_with_wire(scenario, polytope, &wire)
}

/// Designs with the contact-point wire model `wire` (used by the catenary-aware method only).
pub fn design_with_wire(
    scenario: &Scenario,
    polytope: Polytope,
    wire: &catenary_aware::WireModel,
) -> Result<Design, DesignError> {
    let start = Instant::now();
    let pantograph = Pantograph::from_config(&scenario.pantograph);
    let (c, o) = (&scenario.controller, &scenario.observer);
    let tau = scenario.actuator.as_ref().map_or(0.0, |a| a.time_constant);
    let omegas = catenary_aware::span_harmonic_omegas(scenario)?;
    // The two syntheses are independent: run them side by side.
    let (controller, observer) = std::thread::scope(|scope| {
        let observer = scope.spawn(|| match o.form {
            ObserverForm::Instrumented => catenary_aware::synthesize_observer(
                &pantograph,
                &polytope,
                scenario.sensor_list(),
                o.gamma,
                c.target_force,
            ),
            form => observer::synthesize(
                &pantograph,
                &polytope,
                scenario.nominal_stiffness(polytope.k_min, polytope.k_max),
                o.gamma,
                form,
                GRID_POINTS,
            ),
        });
        let controller = match c.method {
            ControlMethod::Paper => {
                controller::synthesize(&pantograph, &polytope, c.alpha, c.beta, GRID_POINTS)
            }
            ControlMethod::CatenaryAware => catenary_aware::synthesize_controller(
                &pantograph,
                &polytope,
                &catenary_aware::LoopSpec {
                    wire,
                    tau,
                    omegas: &omegas,
                    effort: c.effort_weight.unwrap_or(catenary_aware::EFFORT_WEIGHT),
                    alpha: c.alpha,
                    beta: c.beta,
                    force: c.target_force,
                },
                GRID_POINTS,
            ),
        };
        let observer = observer
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (controller, observer)
    });
    let (controller, observer) = (controller?, observer?);
    Ok(Design {
        polytope,
        controller,
        observer,
        solve_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

#[cfg(test)]
mod tests;
