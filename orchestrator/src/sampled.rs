//! The sampled loop's certificate for a scenario's step h: the one-step maps of the loop the
//! participants execute, on the design model, certified by [`design::sampled::certify`].
//!
//! The maps are built in closed form from the parts ([`design::loop_map`]): the plant's exact
//! zero-order hold, the observer's exponential step, the controller's law. The plant in the
//! loop is the design model whatever the scenario's fidelity: the lumped pantograph on a
//! constant stiffness k (bilateral contact, the scenario's actuator, no sensor noise). A
//! spatial map or a finite-element line is certified through its design bounds only;
//! saturation and contact loss are not covered. The unit tests check the maps against central
//! differences of the engine's own step.

use nalgebra::DMatrix;

use design::loop_map::{LoopMap, LoopParts};
use design::sampled::{Method, SdpBound, SDP_BOUND};
use protocol::Scenario;

use crate::engine::Gains;
use crate::progress::Watch;
use crate::OrchestratorError;

/// Stiffness nodes of the grid (P's nodes; the maps between consecutive nodes are checked too).
const GRID_POINTS: usize = 41;
/// Largest step the bisections look at, s (100 × the paper's).
const MAX_STEP: f64 = 0.1;
/// Most certificates one bisection computes: from the scenario's step it halves at most
/// 6 times or doubles up to [`MAX_STEP`], then narrows to 1 % (about 7 more).
const MAX_BISECTION_CHECKS: usize = 40;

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
        let how = match c.method {
            Some(Method::Lyapunov) => "Lyapunov equations",
            Some(Method::Sdp) => "SDP",
            None => "",
        };
        let verdict = match (c.certified, c.attempted) {
            (true, _) => format!(
                "certified, Lyapunov contraction {:.6} ({how})",
                c.contraction
            ),
            (false, true) if c.beyond_sdp => format!(
                "NOT certified (Lyapunov equations: contraction {:.6}; the SDP is tried for loops \
                 of at most {} states, this one has {})",
                c.contraction, SDP_BOUND.max_states, c.states
            ),
            (false, true) if c.sdp_stopped.is_some() => format!(
                "NOT decided: the certificate's SDP stopped at its work bound ({})",
                c.sdp_stopped.as_deref().unwrap_or_default()
            ),
            (false, true) if c.contraction.is_finite() => {
                format!("NOT certified, Lyapunov contraction {:.6}", c.contraction)
            }
            (false, true) => "NOT certified, no Lyapunov function found".to_string(),
            (false, false) => "NOT certified, a frozen-stiffness loop is unstable".to_string(),
        };
        let mut s = format!(
            "sampled loop (h = {} s, design model, {} states, {GRID_POINTS} stiffness points): \
             {verdict}; spectral radius {:.6} (worst at k = {:.0} N/m)\n",
            self.step, c.states, c.spectral_radius, c.worst_stiffness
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

/// The parts of the loop a run at step h executes.
fn parts<'a>(scenario: &'a Scenario, gains: &'a Gains) -> LoopParts<'a> {
    LoopParts {
        scenario,
        polytope: gains.polytope,
        controller: &gains.controller,
        observer: &gains.observer,
        integration: gains.observer_integration,
    }
}

/// The one-step map of the loop at stiffness k and step h (all its coordinates).
pub fn one_step_map(scenario: &Scenario, gains: &Gains, k: f64, h: f64) -> LoopMap {
    design::loop_map::one_step_map(&parts(scenario, gains), k, h)
}

/// A stiffness and the loop's one-step map there.
type StiffnessMap = (f64, DMatrix<f64>);

/// The maps on the stiffness grid K̲..K̄ at step h (nodes, then the midpoints between them),
/// without the coordinates nothing depends on.
fn grid_maps(scenario: &Scenario, gains: &Gains, h: f64) -> (Vec<StiffnessMap>, Vec<StiffnessMap>) {
    let (k_min, k_max) = (gains.polytope.k_min, gains.polytope.k_max);
    let k_at = |x: f64| k_min + (k_max - k_min) * x / (GRID_POINTS - 1) as f64;
    let map = |k: f64| (k, one_step_map(scenario, gains, k, h).reduced().matrix);
    let nodes = (0..GRID_POINTS).map(|i| map(k_at(i as f64))).collect();
    let between = if k_max > k_min {
        (0..GRID_POINTS - 1)
            .map(|i| map(k_at(i as f64 + 0.5)))
            .collect()
    } else {
        Vec::new()
    };
    (nodes, between)
}

/// Whether every frozen-stiffness loop of the grid is stable at step h.
fn frozen_stable(scenario: &Scenario, gains: &Gains, h: f64) -> bool {
    let (nodes, between) = grid_maps(scenario, gains, h);
    nodes
        .iter()
        .chain(&between)
        .all(|(_, m)| design::sampled::spectral_radius(m) < 1.0)
}

/// The largest h in the search's range with `holds(h)`, by doubling from the scenario's step
/// (or halving, at most 6 times, when it fails there) and bisection to 1 %; None if even
/// 1/64 of the step fails, or (`open_above`) if it still holds at [`MAX_STEP`]. It assumes
/// that the steps that hold form one interval from zero, which a bisection cannot prove.
fn largest_step(
    h0: f64,
    open_above: bool,
    watch: &Watch,
    mut holds: impl FnMut(f64) -> Result<bool, OrchestratorError>,
) -> Result<Option<f64>, OrchestratorError> {
    let mut checks = 0;
    let mut check = |h: f64| {
        checks += 1;
        watch.note(format!(
            "h = {h:.5} s, check {checks} of at most {MAX_BISECTION_CHECKS}"
        ));
        holds(h)
    };
    let mut lo = h0;
    let mut halvings = 0;
    while !check(lo)? {
        lo /= 2.0;
        halvings += 1;
        if halvings > 6 {
            return Ok(None);
        }
    }
    let mut hi = 2.0 * lo;
    loop {
        if hi > MAX_STEP {
            return Ok(if open_above { None } else { Some(lo) });
        }
        if !check(hi)? {
            break;
        }
        lo = hi;
        hi *= 2.0;
    }
    while hi - lo > 0.01 * lo {
        let mid = 0.5 * (lo + hi);
        if check(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Some(lo))
}

/// The step at which the largest spectral radius over the grid reaches 1 (None if no unstable
/// step up to the search limit): every frozen-stiffness loop is stable below it, some is
/// unstable above it.
pub fn spectral_limit(
    scenario: &Scenario,
    gains: &Gains,
    watch: &Watch,
) -> Result<Option<f64>, OrchestratorError> {
    watch.stage("the spectral limit of the sampled loop");
    largest_step(scenario.simulation.step, true, watch, |h| {
        Ok(frozen_stable(scenario, gains, h))
    })
}

/// Certifies the loop of `scenario` with `gains` at step h.
pub fn certify_at(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    h: f64,
    stiffness_rate: f64,
    bound: &SdpBound,
) -> Result<design::sampled::SampledCertificate, OrchestratorError> {
    let (nodes, between) = grid_maps(scenario, gains, h);
    let maps = design::sampled::LoopMaps {
        nodes: &nodes,
        between: &between,
        stiffness_step: stiffness_rate * h,
    };
    design::sampled::certify(&maps, bound).map_err(|source| OrchestratorError::Design {
        scenario: path.to_path_buf(),
        source: Box::new(source),
    })
}

/// The fastest change of the stiffness the run's head sees, N/m per s: the catenary sampled
/// at every communication point of the run (for any fidelity, its static stiffness).
pub fn stiffness_rate(scenario: &Scenario) -> Result<f64, plant::BuildError> {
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

/// The largest step the certificate holds for, by bisection to 1 % (see `largest_step`).
pub fn certified_limit(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    stiffness_rate: f64,
    watch: &Watch,
) -> Result<Option<f64>, OrchestratorError> {
    watch.stage("the largest certified step of the sampled loop");
    largest_step(scenario.simulation.step, false, watch, |h| {
        Ok(certify_at(path, scenario, gains, h, stiffness_rate, &SDP_BOUND)?.certified)
    })
}

fn rate_of(path: &std::path::Path, scenario: &Scenario) -> Result<f64, OrchestratorError> {
    stiffness_rate(scenario).map_err(|e| OrchestratorError::Recording {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// How much of the certificate `orchestrator design` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extent {
    /// The certificate at the scenario's step only.
    AtStep,
    /// Also the largest certified step and the spectral limit.
    Limits,
}

/// The certificate at the scenario's step, with its limits if asked.
pub fn certificate(
    path: &std::path::Path,
    scenario: &Scenario,
    gains: &Gains,
    extent: Extent,
    watch: &Watch,
) -> Result<LoopCertificate, OrchestratorError> {
    let h = scenario.simulation.step;
    let rate = rate_of(path, scenario)?;
    watch.stage("the sampled-loop certificate");
    let certificate = certify_at(path, scenario, gains, h, rate, &SDP_BOUND)?;
    let (certified_limit, spectral_limit) = match extent {
        Extent::AtStep => (None, None),
        Extent::Limits => (
            certified_limit(path, scenario, gains, rate, watch)?,
            spectral_limit(scenario, gains, watch)?,
        ),
    };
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
    watch: &Watch,
) -> Result<LoopCertificate, OrchestratorError> {
    let (path, scenario) = (&prepared.path, &prepared.scenario);
    let at_step = certificate(path, scenario, &prepared.gains, Extent::AtStep, watch)?;
    let c = &at_step.certificate;
    // Too large for the SDP but stable at every frozen stiffness: run, said not certified.
    if c.certified || (c.beyond_sdp && c.spectral_radius < 1.0) {
        return Ok(at_step);
    }
    let out = certificate(path, scenario, &prepared.gains, Extent::Limits, watch)?;
    if allow {
        return Ok(out);
    }
    Err(OrchestratorError::Uncertified {
        path: path.clone(),
        step: out.step,
        limit: out.certified_limit,
        spectral_limit: out.spectral_limit,
        spectral_radius: out.certificate.spectral_radius,
        contraction: out.certificate.contraction,
        sdp_stopped: at_step.certificate.sdp_stopped.clone(),
    })
}

#[cfg(test)]
#[path = "tests/sampled.rs"]
mod tests;
