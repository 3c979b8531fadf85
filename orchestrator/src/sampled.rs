//! The sampled loop's certificate for a scenario's step h: the one-step maps of the loop the
//! engine executes, on the design model, certified by [`design::sampled::certify`].
//!
//! The map of one communication step is taken from the engine itself ([`Engine::advance`]):
//! the loop is affine in its state at a fixed stiffness, so central differences of one step
//! give its matrix to rounding. The plant in the loop is the design model whatever the
//! scenario's fidelity: the lumped pantograph on a constant stiffness k (bilateral contact,
//! the scenario's actuator, no sensor noise). A spatial map or a finite-element line is
//! certified through its design bounds only; saturation and contact loss are not covered.

use nalgebra::DMatrix;

use protocol::scenario::{CatenaryConfig, CatenaryModel, ContactModel};
use protocol::{Scenario, StepError};

use crate::engine::{Engine, Gains, States};
use crate::OrchestratorError;

/// Stiffness points whose maps go into the LMI (vertices and interior points, evenly spaced).
const LMI_POINTS: usize = 5;
/// Stiffness points of the a-posteriori check and of the spectral radius (the LMI's points
/// are among them).
const GRID_POINTS: usize = 41;
/// The bisections stop growing h where the observer needs more RK4 substeps per step than
/// this (its fastest mode × h): each map then costs seconds (γ = 10 needs 4 282 per ms).
const MAX_SUBSTEPS: u32 = 20_000;
/// Largest step the bisections look at, s (100 × the paper's; beyond it the observer's RK4
/// substeps, which grow with h, make each map expensive).
const MAX_STEP: f64 = 0.1;
/// Largest loop state the LMI is solved for. The paper's loop has 14 states (0.8 s per solve
/// here); the instrumented catenary-aware loop has 26 and one solve took 70–86 s, so beyond
/// this only the spectral radius is computed and the loop is reported as not certified.
pub const MAX_LMI_STATES: usize = 16;

/// The loop's certificate at the scenario's step, and the largest certified step if asked.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopCertificate {
    pub step: f64,
    pub certificate: design::sampled::SampledCertificate,
    /// The largest step the certificate holds for (bisection to 1 %), when computed.
    pub certified_limit: Option<f64>,
    /// The step where a frozen-stiffness loop first turns unstable, when computed.
    pub spectral_limit: Option<f64>,
}

impl LoopCertificate {
    pub fn to_text(&self) -> String {
        let c = &self.certificate;
        let verdict = match (c.certified, c.attempted) {
            (true, _) => format!("certified, Lyapunov contraction {:.6}", c.contraction),
            (false, true) if c.contraction.is_finite() => {
                format!("NOT certified, Lyapunov contraction {:.6}", c.contraction)
            }
            (false, true) => "NOT certified, no Lyapunov function found".to_string(),
            (false, false) => format!(
                "NOT certified (the LMI is solved for loops of at most {MAX_LMI_STATES} states \
                 only; this one has {})",
                c.states
            ),
        };
        let mut s = format!(
            "sampled loop (h = {} s, design model, {GRID_POINTS} stiffness points): {verdict}; \
             spectral radius {:.6} (worst at k = {:.0} N/m)\n",
            self.step, c.spectral_radius, c.worst_stiffness
        );
        if let Some(limit) = self.certified_limit {
            s.push_str(&format!("  largest certified step  {limit:.4} s\n"));
        }
        if let Some(limit) = self.spectral_limit {
            s.push_str(&format!(
                "  spectral radius 1 at    {limit:.4} s (a frozen-stiffness loop is unstable beyond)\n"
            ));
        }
        s
    }
}

fn step_error(path: &std::path::Path, e: StepError) -> OrchestratorError {
    OrchestratorError::Recording {
        path: path.to_path_buf(),
        message: format!("building the sampled loop's one-step map: {e}"),
    }
}

/// The design model's plant: the scenario's pantograph and actuator on a constant stiffness k.
fn design_plant(scenario: &Scenario, k: f64, h: f64) -> Scenario {
    let mut s = scenario.clone();
    s.catenary = CatenaryConfig {
        model: CatenaryModel::TwoStiffness,
        k0: Some(k),
        v: Some(0.0),
        span: Some(scenario.catenary.span.unwrap_or(65.0)),
        map: None,
        map_data: None,
        fe: None,
        fe_data: None,
        bounds_margin: None,
        contact: ContactModel::Bilateral,
    };
    s.plant = None;
    // The map is the matrix of an affine map: any operating point gives it; the origin keeps
    // a scenario's extreme initial state out of it.
    s.pantograph.initial_state = [0.0; 4];
    if let Some(sensors) = s.sensors.as_mut() {
        sensors.noise = None;
    }
    s.simulation.step = h;
    s
}

/// Indices of a snapshot that are loop state: all but the step counters and the observer's
/// two stiffness values (parameters of its scheduled gain, fixed at the point's k).
fn state_indices(states: &States) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    for (role, snapshot) in states.iter().enumerate() {
        for i in 1..snapshot.len() {
            let stiffness = role == 1 && (i == 6 || i == 8);
            if !stiffness {
                v.push((role, i));
            }
        }
    }
    v
}

/// The one-step map of the loop at stiffness k and step h (the matrix of the affine map from
/// the loop state at point 1 to point 2).
pub fn one_step_map(
    scenario: &Scenario,
    gains: &Gains,
    k: f64,
    h: f64,
) -> Result<DMatrix<f64>, StepError> {
    let plant = design_plant(scenario, k, h);
    let mut loop_scenario = scenario.clone();
    loop_scenario.simulation.step = h;
    if let Some(sensors) = loop_scenario.sensors.as_mut() {
        sensors.noise = None;
    }
    let mut engine = Engine::with_plant_of(&plant, &loop_scenario, gains)?;
    // Point 1 (past the controller's start at 0) is the operating point.
    let base = engine.advance_from_start()?;
    let index = state_indices(&base);
    let n = index.len();
    let mut m = DMatrix::<f64>::zeros(n, n);
    for (col, &(role, i)) in index.iter().enumerate() {
        // Exact for an affine map up to rounding; small enough that the actuator stays linear.
        let delta = 1e-5 * base[role][i].abs().max(1.0);
        let mut plus = base.clone();
        plus[role][i] += delta;
        let mut minus = base.clone();
        minus[role][i] -= delta;
        let (p, q) = (engine.advance(1, &plus)?, engine.advance(1, &minus)?);
        for (row, &(r, j)) in index.iter().enumerate() {
            m[(row, col)] = (p[r][j] - q[r][j]) / (2.0 * delta);
        }
    }
    Ok(m)
}

/// Gains for step h: the observer's RK4 substeps follow h (as a run at that h would use).
fn gains_at(gains: &Gains, design: Option<&design::Design>, h: f64) -> Gains {
    let mut g = *gains;
    if let Some(d) = design {
        g.observer_substeps = d.observer.substeps(h);
    }
    g
}

/// The one-step maps on the stiffness grid K̲..K̄ at step h.
fn grid_maps(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    design: Option<&design::Design>,
    h: f64,
) -> Result<Vec<(f64, DMatrix<f64>)>, OrchestratorError> {
    let g = gains_at(gains, design, h);
    let (k_min, k_max) = (g.polytope.k_min, g.polytope.k_max);
    (0..GRID_POINTS)
        .map(|i| {
            let k = k_min + (k_max - k_min) * i as f64 / (GRID_POINTS - 1) as f64;
            one_step_map(scenario, &g, k, h).map(|m| (k, m))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| step_error(path, e))
}

/// The step at which the largest spectral radius over the grid reaches 1 (bisection to 1 %
/// between a stable and an unstable step; None if no unstable step up to the search limit):
/// every frozen-stiffness loop is stable below it, some is unstable above it.
pub fn spectral_limit(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    design: Option<&design::Design>,
) -> Result<Option<f64>, OrchestratorError> {
    let stable = |h: f64| -> Result<bool, OrchestratorError> {
        let grid = grid_maps(path, scenario, gains, design, h)?;
        Ok(grid
            .iter()
            .all(|(_, m)| design::sampled::spectral_radius(m) < 1.0))
    };
    let mut lo = scenario.simulation.step;
    while !stable(lo)? {
        lo /= 2.0;
        if lo < scenario.simulation.step / 64.0 {
            return Ok(None);
        }
    }
    let mut hi = 2.0 * lo;
    while stable(hi)? {
        lo = hi;
        hi *= 2.0;
        if hi > MAX_STEP || gains_at(gains, design, hi).observer_substeps > MAX_SUBSTEPS {
            return Ok(None);
        }
    }
    while hi - lo > 0.01 * lo {
        let mid = 0.5 * (lo + hi);
        if stable(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Some(lo))
}

/// Certifies the loop of `scenario` with `gains` at step h.
pub fn certify_at(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    design: Option<&design::Design>,
    h: f64,
    stiffness_rate: f64,
) -> Result<design::sampled::SampledCertificate, OrchestratorError> {
    let grid = grid_maps(path, scenario, gains, design, h)?;
    if grid
        .first()
        .is_some_and(|(_, m)| m.nrows() > MAX_LMI_STATES)
    {
        return Ok(design::sampled::spectral_only(&grid));
    }
    // The LMI points are every tenth grid point.
    let step = (GRID_POINTS - 1) / (LMI_POINTS - 1);
    let lmi: Vec<_> = (0..LMI_POINTS).map(|i| grid[i * step].clone()).collect();
    let maps = design::sampled::LoopMaps {
        lmi: &lmi,
        grid: &grid,
        stiffness_step: stiffness_rate * h,
    };
    design::sampled::certify(&maps).map_err(|source| OrchestratorError::Design {
        scenario: path.to_path_buf(),
        source: Box::new(source),
    })
}

/// The fastest change of the stiffness the run's head sees, N/m per s: the catenary sampled
/// at every communication point of the run (for any fidelity, its static stiffness).
pub fn stiffness_rate(scenario: &Scenario) -> Result<f64, String> {
    let catenary = plant::build::catenary(scenario)?;
    let motion = plant::build::motion(scenario)?;
    let h = scenario.simulation.step;
    let k_at = |i: u64| catenary.stiffness(motion.position(i as f64 * h));
    let mut previous = k_at(0);
    let mut rate = 0.0_f64;
    for i in 1..=scenario.steps() {
        let k = k_at(i);
        rate = rate.max((k - previous).abs() / h);
        previous = k;
    }
    Ok(rate)
}

/// The largest step the certificate holds for, by bisection to 1 % (assuming the certified
/// steps form one interval from zero, which a bisection cannot prove); None if even 1/64 of the
/// scenario's step fails. The spectral radius (cheap) bounds the search from above first.
pub fn certified_limit(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    design: Option<&design::Design>,
    stiffness_rate: f64,
) -> Result<Option<f64>, OrchestratorError> {
    let check = |h: f64| certify_at(path, scenario, gains, design, h, stiffness_rate);
    let mut lo = scenario.simulation.step;
    let mut tries = 0;
    while !check(lo)?.certified {
        lo /= 2.0;
        tries += 1;
        if tries > 6 {
            return Ok(None);
        }
    }
    // Grow until the spectral radius alone fails (the certificate needs it below 1).
    let mut hi = lo * 2.0;
    loop {
        if hi > MAX_STEP || gains_at(gains, design, hi).observer_substeps > MAX_SUBSTEPS {
            return Ok(Some(lo));
        }
        let c = check(hi)?;
        if !c.certified {
            break;
        }
        lo = hi;
        hi *= 2.0;
    }
    while hi - lo > 0.01 * lo {
        let mid = 0.5 * (lo + hi);
        if check(mid)?.certified {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Some(lo))
}

fn rate_of(path: &std::path::Path, scenario: &Scenario) -> Result<f64, OrchestratorError> {
    stiffness_rate(scenario).map_err(|message| OrchestratorError::Recording {
        path: path.to_path_buf(),
        message,
    })
}

/// The certificate at the scenario's step, with the certified limit (always computed: it is
/// what a refused scenario is told, and what the design report prints).
pub fn certificate(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    design: Option<&design::Design>,
) -> Result<LoopCertificate, OrchestratorError> {
    let h = scenario.simulation.step;
    let rate = rate_of(path, scenario)?;
    let certificate = certify_at(path, scenario, gains, design, h, rate)?;
    let certified_limit = if certificate.states <= MAX_LMI_STATES {
        certified_limit(path, scenario, gains, design, rate)?
    } else {
        None
    };
    let spectral_limit = spectral_limit(path, scenario, gains, design)?;
    Ok(LoopCertificate {
        step: h,
        certificate,
        certified_limit,
        spectral_limit,
    })
}

/// A run's check: the loop certified at the scenario's step, or refused naming
/// `simulation.step`, the certified limit and the spectral radius (unless `allow`, the user's
/// --uncertified, when the certificate is returned for the summary to say so).
pub fn require(
    prepared: &crate::Prepared,
    allow: bool,
) -> Result<LoopCertificate, OrchestratorError> {
    let (path, scenario) = (&prepared.path, &prepared.scenario);
    let design = prepared.design.as_ref();
    let h = scenario.simulation.step;
    let rate = rate_of(path, scenario)?;
    let certificate = certify_at(path, scenario, &prepared.gains, design, h, rate)?;
    // Too large for the LMI but stable at every frozen stiffness: run, said not certified.
    let unattempted = !certificate.attempted && certificate.spectral_radius < 1.0;
    if certificate.certified || unattempted {
        return Ok(LoopCertificate {
            step: h,
            certificate,
            certified_limit: None,
            spectral_limit: None,
        });
    }
    let limit = if certificate.states <= MAX_LMI_STATES {
        certified_limit(path, scenario, &prepared.gains, design, rate)?
    } else {
        None
    };
    let spectral = spectral_limit(path, scenario, &prepared.gains, design)?;
    let out = LoopCertificate {
        step: h,
        certificate,
        certified_limit: limit,
        spectral_limit: spectral,
    };
    if allow {
        return Ok(out);
    }
    Err(OrchestratorError::Uncertified {
        path: path.clone(),
        step: h,
        limit,
        spectral_limit: spectral,
        spectral_radius: out.certificate.spectral_radius,
        contraction: out.certificate.contraction,
    })
}

#[cfg(test)]
#[path = "tests/sampled.rs"]
mod tests;
