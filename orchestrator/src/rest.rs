//! The closed loop on the finite-element catenary at rest: is the design stable on the line it
//! will run on, checked before it runs.
//!
//! # What is measured
//!
//! The plant is the scenario's own FE line with the train standing (1e-6 km/h) at two points of
//! the first evaluated span: its first support and its middle, where the wire is stiffest and
//! softest. The loop is the scenario's observer and controller with the design's gains, stepped
//! by the same [`Engine`] as every run. It starts at the static equilibrium: the estimate of a
//! paper-form observer is the plant's true state, the integrator is set so that u_0 is the
//! static uplift (the catenary-aware controller starts so by itself), and the sensors are noise-
//! free. Two runs go from the same point-1 snapshots: one as is, one with the integrator moved
//! so that u jumps by [`KICK`]. Their difference is the loop's linear response to that kick
//! (the droppers stay taut and contact is kept at these amplitudes, which is checked).
//!
//! The response's peaks per [`WINDOW`] decay or grow like e^(σ·t), σ the real part of the
//! least-damped closed-loop mode of the coupled FE system: σ is the least-squares slope of the
//! log-peaks from [`SETTLE`] on. This is the eigenvalue of the coupled linear system measured
//! by the power of the loop's own step map, not on a reduced model.
//!
//! # Verdict
//!
//! Stable when σ < −[`RATE_RESOLUTION`] at both points. Unstable when σ > +RATE_RESOLUTION or
//! contact is lost in either run. In between the run is too short to tell: the verdict is "on
//! the boundary", which refuses too (no design is accepted on a rate it cannot resolve).

use std::path::Path;

use protocol::scenario::{ObserverForm, ProfileAxis};
use protocol::Scenario;
use serde::Serialize;

use crate::engine::{Engine, Gains, Sample};
use crate::OrchestratorError;

/// The jump of u the integrator is moved by, N: small against the static uplift, so the loop
/// stays linear, and far above the rounding of the FE solve.
pub const KICK: f64 = 1.0;
/// Simulated time at rest per point, s.
pub const DURATION: f64 = 3.0;
/// Peak windows, s (longer than the period of the slowest closed-loop mode that matters, 0.1 s
/// at 10 Hz, short enough for ~25 points in the fit).
pub const WINDOW: f64 = 0.1;
/// The first window in the fit starts here, s: the kick's fast transients are gone.
pub const SETTLE: f64 = 0.5;
/// |σ| below this (1/s) is not resolved by a 2.5 s fit: "on the boundary".
pub const RATE_RESOLUTION: f64 = 0.2;
/// Peaks below this fraction of the largest are rounding, and leave the fit.
const FLOOR: f64 = 1e-9;

/// Verdict at one point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    Stable,
    Unstable,
    OnTheBoundary,
}

impl Verdict {
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Stable => "stable",
            Verdict::Unstable => "UNSTABLE",
            Verdict::OnTheBoundary => "on the boundary (not resolved)",
        }
    }
}

/// The loop at rest at one point of the line.
#[derive(Debug, Clone, Serialize)]
pub struct RestPoint {
    /// "support" or "mid-span".
    pub place: &'static str,
    /// Position along the line, m.
    pub position: f64,
    /// Static stiffness of the line there, N/m.
    pub stiffness: f64,
    /// σ: growth rate of the kick response, 1/s (negative: decays).
    pub growth_rate: f64,
    /// Frequency of the response in the fit windows (mean spacing of its zero crossings), Hz.
    pub frequency: f64,
    /// Largest |Δy| of the response in the first and in the last fit window, N.
    pub first_peak: f64,
    pub last_peak: f64,
    /// Smallest contact force of the two runs, N (≤ 0: contact lost, the loop left the linear
    /// regime).
    pub min_force: f64,
    pub verdict: Verdict,
}

/// The check at a support and at mid-span.
#[derive(Debug, Clone, Serialize)]
pub struct RestCheck {
    pub points: Vec<RestPoint>,
}

impl RestCheck {
    pub fn stable(&self) -> bool {
        self.points.iter().all(|p| p.verdict == Verdict::Stable)
    }

    /// The first point that is not stable.
    pub fn failing(&self) -> Option<&RestPoint> {
        self.points.iter().find(|p| p.verdict != Verdict::Stable)
    }

    pub fn to_text(&self) -> String {
        let mut s = format!(
            "closed loop at rest on the finite-element line (kick {KICK} N on u, {DURATION} s, \
             growth rate from {SETTLE} s, resolution ±{RATE_RESOLUTION}/s):\n"
        );
        for p in &self.points {
            s.push_str(&format!(
                "  {:<9} s = {:6.1} m  k = {:6.0} N/m  growth {:+8.3}/s at {:5.2} Hz  peak {:.3e} -> {:.3e} N  min force {:6.1} N  {}\n",
                p.place,
                p.position,
                p.stiffness,
                p.growth_rate,
                p.frequency,
                p.first_peak,
                p.last_peak,
                p.min_force,
                p.verdict.word()
            ));
        }
        s
    }
}

/// The check, for a finite-element scenario (None for the lumped catenaries: their loop is the
/// design model's, which the design and the sampled-loop certificate cover).
pub fn check(
    path: &Path,
    scenario: &Scenario,
    gains: &Gains,
) -> Result<Option<RestCheck>, OrchestratorError> {
    let fidelity = plant::fidelity::of(scenario).map_err(|e| OrchestratorError::Certificate {
        subject: path.display().to_string(),
        message: e.to_string(),
    })?;
    let Some(params) = fidelity.line() else {
        return Ok(None);
    };
    let g = &params.geometry;
    let support = (g.evaluated_spans[0] as f64 - 1.0) * g.span_length;
    let places = [
        ("support", support),
        ("mid-span", support + 0.5 * g.span_length),
    ];
    // The two points are independent runs: one thread each (the result is the same as in turn).
    let points = std::thread::scope(|scope| {
        let runs: Vec<_> = places
            .into_iter()
            .map(|(place, position)| {
                scope.spawn(move || at_point(scenario, gains, place, position))
            })
            .collect();
        runs.into_iter()
            .map(|run| match run.join() {
                Ok(point) => point,
                Err(panic) => std::panic::resume_unwind(panic),
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    Ok(Some(RestCheck { points }))
}

/// The scenario standing at `position`, noise-free, from its static equilibrium.
fn standing(scenario: &Scenario, position: f64) -> Scenario {
    let mut s = scenario.clone();
    s.train.speed_kmh = None;
    s.train.speed_profile = Some(ProfileAxis::Position);
    s.train.speed_points = Some(vec![[position, 1e-6]]);
    s.simulation.duration = DURATION;
    s.simulation.evaluate_from = 0.0;
    if let Some(sensors) = s.sensors.as_mut() {
        sensors.noise = None;
    }
    s
}

fn at_point(
    scenario: &Scenario,
    gains: &Gains,
    place: &'static str,
    position: f64,
) -> Result<RestPoint, OrchestratorError> {
    let mut s = standing(scenario, position);
    // The plant's state at rest: the paper-form observers estimate it directly.
    let first = first_sample(&s, gains)?;
    if s.observer.form != ObserverForm::Instrumented {
        s.observer.initial_estimate = first.z;
    }
    let mut engine = Engine::new(&s, gains)?;
    let mut states = engine.states();
    let c = &gains.controller;
    let kz: f64 = (0..4)
        .map(|i| c.k[i] * s.observer.initial_estimate[i])
        .sum();
    if c.k_actuator.is_none() && c.k[4] != 0.0 {
        // u_0 = −K·[ẑ_0; w_0] = F_s.
        states[2][1] = -(s.controller.target_force + kz) / c.k[4];
        engine.resume_at(0, &states)?;
    }
    let at_one = engine.advance_from_start()?;
    let run = |kick: f64| -> Result<Vec<Sample>, OrchestratorError> {
        let mut states = at_one.clone();
        // u = −K_w·w: moving w by −kick/K_w moves u by +kick.
        if c.k[4] != 0.0 {
            states[2][1] -= kick / c.k[4];
        }
        let mut e = Engine::new(&s, gains)?;
        e.resume_at(1, &states)?;
        let mut samples = Vec::with_capacity(s.steps() as usize);
        e.run(|x| samples.push(*x))?;
        Ok(samples)
    };
    let (base, kicked) = (run(0.0)?, run(KICK)?);
    let h = s.simulation.step;
    let response: Vec<f64> = kicked.iter().zip(&base).map(|(a, b)| a.y - b.y).collect();
    let min_force = base
        .iter()
        .chain(&kicked)
        .map(|x| x.y)
        .fold(f64::INFINITY, f64::min);
    let per_window = ((WINDOW / h).round() as usize).max(1);
    // The fit ends where either run loses contact (beyond it the loop is not linear), and
    // starts after the kick's first window when that leaves too little after SETTLE.
    let end = base
        .iter()
        .zip(&kicked)
        .position(|(a, b)| a.y <= 0.0 || b.y <= 0.0)
        .unwrap_or(response.len());
    let settle = (SETTLE / h).round() as usize;
    let from = if end >= settle + 3 * per_window {
        settle
    } else {
        per_window.min(end)
    };
    let response = &response[..end];
    // At least six windows in the fit (shorter ones when contact is lost early).
    let window = per_window.min(((end - from) / 6).max(1));
    let peaks: Vec<f64> = response[from..]
        .chunks(window)
        .filter(|w| w.len() == window)
        .map(|w| w.iter().fold(0.0_f64, |m, x| m.max(x.abs())))
        .collect();
    let growth_rate = log_slope(&peaks, window as f64 * h);
    let frequency = crossing_frequency(&response[from..], h);
    let verdict = if min_force <= 0.0 || growth_rate > RATE_RESOLUTION {
        Verdict::Unstable
    } else if growth_rate < -RATE_RESOLUTION {
        Verdict::Stable
    } else {
        Verdict::OnTheBoundary
    };
    Ok(RestPoint {
        place,
        position,
        stiffness: first.k,
        growth_rate,
        frequency,
        first_peak: peaks.first().copied().unwrap_or(0.0),
        last_peak: peaks.last().copied().unwrap_or(0.0),
        min_force,
        verdict,
    })
}

/// Sample 0 of the standing scenario (the plant's state and stiffness at rest).
fn first_sample(s: &Scenario, gains: &Gains) -> Result<Sample, OrchestratorError> {
    let mut short = s.clone();
    short.simulation.duration = 0.0;
    let mut engine = Engine::new(&short, gains)?;
    let mut first = None;
    engine.run(|x| {
        first.get_or_insert(*x);
    })?;
    first.ok_or_else(|| OrchestratorError::Certificate {
        subject: "rest check".into(),
        message: "the run emitted no sample".into(),
    })
}

/// Least-squares slope of ln(peak) against time (1/s), over the peaks above the rounding floor.
fn log_slope(peaks: &[f64], spacing: f64) -> f64 {
    let top = peaks.iter().fold(0.0_f64, |m, &p| m.max(p));
    let points: Vec<(f64, f64)> = peaks
        .iter()
        .enumerate()
        .take_while(|(_, &p)| p > FLOOR * top)
        .map(|(i, &p)| (i as f64 * spacing, p.ln()))
        .collect();
    if points.len() < 3 {
        // Gone below rounding within three windows: decays faster than the fit can see.
        return f64::NEG_INFINITY;
    }
    let n = points.len() as f64;
    let (mt, ml) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, l)| (a + t / n, b + l / n));
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), (t, l)| {
        (a + (t - mt) * (l - ml), b + (t - mt) * (t - mt))
    });
    num / den
}

/// Mean frequency of the upward zero crossings of v (Hz; 0 with fewer than two).
fn crossing_frequency(v: &[f64], h: f64) -> f64 {
    let ups: Vec<usize> = (1..v.len())
        .filter(|&i| v[i - 1] < 0.0 && v[i] >= 0.0)
        .collect();
    match (ups.first(), ups.last()) {
        (Some(&a), Some(&b)) if b > a => (ups.len() - 1) as f64 / ((b - a) as f64 * h),
        _ => 0.0,
    }
}

/// The check for `orchestrator run`: refused (exit 2) when not stable at rest, unless `allow`.
pub fn require(
    prepared: &crate::Prepared,
    allow: bool,
) -> Result<Option<RestCheck>, OrchestratorError> {
    let checked = check(&prepared.path, &prepared.scenario, &prepared.gains)?;
    if let Some(failing) = checked.as_ref().and_then(|c| c.failing()) {
        if !allow {
            return Err(OrchestratorError::UnstableAtRest {
                path: prepared.path.clone(),
                place: failing.place,
                position: failing.position,
                growth_rate: failing.growth_rate,
                frequency: failing.frequency,
                min_force: failing.min_force,
                verdict: failing.verdict.word(),
            });
        }
    }
    Ok(checked)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_slope_of_an_exponential_is_its_rate() {
        let peaks: Vec<f64> = (0..20)
            .map(|i| 3.0 * (-1.5 * i as f64 * 0.1).exp())
            .collect();
        assert!((log_slope(&peaks, 0.1) + 1.5).abs() < 1e-12);
        let grow: Vec<f64> = (0..20).map(|i| (0.7 * i as f64 * 0.1).exp()).collect();
        assert!((log_slope(&grow, 0.1) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn peaks_at_rounding_leave_the_fit() {
        let mut peaks: Vec<f64> = (0..10).map(|i| (-2.0 * i as f64 * 0.1).exp()).collect();
        peaks.extend([1e-13, 1e-12, 1e-13]);
        assert!((log_slope(&peaks, 0.1) + 2.0).abs() < 1e-12);
        assert_eq!(log_slope(&[1.0, 1e-12, 1e-12], 0.1), f64::NEG_INFINITY);
    }

    #[test]
    fn crossing_frequency_of_a_sine() {
        let v: Vec<f64> = (0..3000)
            .map(|i| (2.0 * std::f64::consts::PI * 7.0 * i as f64 * 1e-3 + 0.3).sin())
            .collect();
        assert!((crossing_frequency(&v, 1e-3) - 7.0).abs() < 0.01);
    }
}
