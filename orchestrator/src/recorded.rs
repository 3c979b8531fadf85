//! The design a recording ran with, and solving it again as a separate check.
//!
//! A recording keeps the gains its participants were instantiated with (`/instantiate`, f64
//! bit for bit). Replay and resume step with those, so a recording replays byte for byte on
//! any machine. Solving the recorded scenario again is a different question: dense linear
//! algebra kernels differ by CPU (OpenBLAS picks one per CPU, `OPENBLAS_CORETYPE` forces one),
//! so a design solved elsewhere agrees only to the solver's accuracy. [`ResolveCheck`] says how
//! far it is and fails only beyond [`RESOLVE_TOLERANCE`].

use std::fmt::Write as _;

use protocol::wire::{self, pb, Instantiation};
use protocol::ObserverIntegration;

use crate::engine::Gains;
use crate::recording::Recording;
use crate::{OrchestratorError, Prepared};

/// Largest relative difference between a recorded design and the same scenario solved again
/// that counts as the same design: the interior-point solver stops at ~1e-8 relative gaps and
/// the gains amplify that by the problem's conditioning (measured: 2.4e-7 across OpenBLAS
/// kernels on the paper scenario).
pub const RESOLVE_TOLERANCE: f64 = 1e-6;

/// Which gains a replay or resume steps with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DesignSource {
    /// The recorded gains (the default: the recording's design is the run's design).
    #[default]
    Recorded,
    /// The scenario solved again on this machine (to see the effect of a re-solve).
    Resolved,
}

/// How the recorded scenario, solved again here, compares with the recorded design.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolveCheck {
    /// ‖ΔK‖∞ / ‖K‖∞ over K and K_actuator.
    pub controller: f64,
    /// ‖ΔL‖∞ / ‖L‖∞ over every observer gain.
    pub observer: f64,
    /// Whether the polytopes are the same.
    pub polytope_equal: bool,
    /// (recorded, this version's) observer integration, when they differ: a recording made
    /// before protocol 4 integrated with RK4. Not a design difference: the replay runs the
    /// recorded integration, which every participant still implements.
    pub integration: Option<(ObserverIntegration, ObserverIntegration)>,
    /// Why the re-solve failed, if it did (its a-posteriori checks included).
    pub failed: Option<String>,
    /// The OpenBLAS kernel of this machine and the one recorded (when the file says).
    pub kernel: String,
    pub recorded_kernel: Option<String>,
}

impl ResolveCheck {
    /// Within the solver's accuracy: re-solved, checks passed, same structure, gains close.
    pub fn within_tolerance(&self) -> bool {
        self.failed.is_none()
            && self.polytope_equal
            && self.controller <= RESOLVE_TOLERANCE
            && self.observer <= RESOLVE_TOLERANCE
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let kernels = match &self.recorded_kernel {
            Some(r) => format!("OpenBLAS kernel {} here, {r} when recorded", self.kernel),
            None => format!("OpenBLAS kernel {} here", self.kernel),
        };
        match &self.failed {
            Some(e) => {
                let _ = writeln!(s, "re-solve: FAILED on this machine ({kernels}): {e}");
            }
            None => {
                let verdict = if self.within_tolerance() {
                    "within"
                } else {
                    "BEYOND"
                };
                let _ = writeln!(
                    s,
                    "re-solve: largest relative difference K {:.2e}, L {:.2e}: {verdict} the \
                     tolerance {RESOLVE_TOLERANCE:.0e}; checks passed{} ({kernels})",
                    self.controller,
                    self.observer,
                    if self.polytope_equal {
                        ""
                    } else {
                        "; polytope DIFFERS"
                    },
                );
            }
        }
        if let Some((recorded, here)) = self.integration {
            let _ = writeln!(
                s,
                "observer integration: recorded {}, this version {}; the replay runs the \
                 recorded one",
                describe(recorded),
                describe(here)
            );
        }
        s
    }
}

fn describe(integration: ObserverIntegration) -> String {
    match integration {
        ObserverIntegration::Exact => "exact (matrix exponential per step)".to_string(),
        ObserverIntegration::Rk4 { substeps } => {
            format!("RK4 with {substeps} substeps per step (recordings before protocol 4)")
        }
    }
}

/// ‖a − b‖∞ / ‖a‖∞ (0 when both are zero).
fn relative_difference(recorded: &[f64], resolved: &[f64]) -> f64 {
    let scale = recorded.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let diff = recorded
        .iter()
        .zip(resolved)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    if recorded.len() != resolved.len() {
        return f64::INFINITY;
    }
    if scale == 0.0 {
        if diff == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        diff / scale
    }
}

fn controller_values(g: &Gains) -> Vec<f64> {
    let mut v = g.controller.k.to_vec();
    v.extend(g.controller.k_actuator);
    for r in g.controller.resonators.as_slice() {
        v.extend([r.omega, r.k[0], r.k[1]]);
    }
    v
}

/// Compares a re-solved design with the recorded gains: K's and L's relative differences, and
/// whether the polytopes are equal.
pub fn compare(recorded: &Gains, resolved: &Gains) -> (f64, f64, bool) {
    let controller =
        relative_difference(&controller_values(recorded), &controller_values(resolved));
    let observer = if recorded.observer.form() == resolved.observer.form() {
        relative_difference(&recorded.observer.flat(), &resolved.observer.flat())
    } else {
        f64::INFINITY
    };
    (controller, observer, recorded.polytope == resolved.polytope)
}

/// The recorded Instantiate, decoded (None for a file without one).
pub fn instantiation(recording: &Recording) -> Result<Option<Instantiation>, OrchestratorError> {
    let bad = |message: String| OrchestratorError::Recording {
        path: recording.path.clone(),
        message,
    };
    let Some(bytes) = &recording.instantiate else {
        return Ok(None);
    };
    let m: pb::Instantiate = wire::decode(bytes).map_err(|e| bad(format!("/instantiate: {e}")))?;
    Instantiation::from_message(&m)
        .map(Some)
        .map_err(|e| bad(format!("/instantiate: {e}")))
}

/// The gains of a recorded Instantiate.
pub fn gains_of(i: &Instantiation) -> Gains {
    Gains {
        polytope: plant::Polytope::new(i.k_min, i.k_max),
        controller: i.controller,
        observer: i.observer,
        observer_integration: i.observer_integration,
    }
}

/// The run of a recording: its scenario with the recorded gains (or the re-solved ones, as
/// `source` says), the recorded design report for the new recording, and the re-solve check.
pub fn prepare(
    recording: &Recording,
    source: DesignSource,
) -> Result<(Prepared, ResolveCheck), OrchestratorError> {
    let scenario = &recording.scenario;
    let recorded = instantiation(recording)?.map(|i| gains_of(&i));
    let resolved = design::design(scenario);
    let mut check = ResolveCheck {
        controller: 0.0,
        observer: 0.0,
        polytope_equal: true,
        integration: None,
        failed: None,
        kernel: design::blas_kernel(),
        recorded_kernel: recording.blas_kernel.clone(),
    };
    match (&resolved, &recorded) {
        (Err(e), _) => check.failed = Some(e.to_string()),
        (Ok(d), Some(r)) => {
            let here = Gains::of(d);
            let (c, o, s) = compare(r, &here);
            check.controller = c;
            check.observer = o;
            check.polytope_equal = s;
            if r.observer_integration != here.observer_integration {
                check.integration = Some((r.observer_integration, here.observer_integration));
            }
        }
        (Ok(_), None) => {}
    }
    let use_resolved = source == DesignSource::Resolved || recorded.is_none();
    let prepared = match (use_resolved, resolved, recorded) {
        (false, resolved, Some(gains)) => Prepared {
            path: recording.path.clone(),
            scenario: scenario.clone(),
            gains,
            design_json: recording.design_json.clone().unwrap_or_default(),
            design: resolved.ok(),
        },
        (_, Ok(d), _) => Prepared::solved(&recording.path, scenario.clone(), d),
        (_, Err(source), _) => {
            return Err(OrchestratorError::Design {
                scenario: recording.path.clone(),
                source: Box::new(source),
            })
        }
    };
    Ok((prepared, check))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_difference_is_normwise_and_refuses_a_length_mismatch() {
        assert_eq!(relative_difference(&[2.0, -4.0], &[2.0, -4.0]), 0.0);
        assert!((relative_difference(&[2.0, -4.0], &[2.0, -4.0004]) - 1e-4).abs() < 1e-12);
        assert_eq!(relative_difference(&[0.0], &[0.0]), 0.0);
        assert!(relative_difference(&[0.0], &[1e-300]).is_infinite());
        assert!(relative_difference(&[1.0], &[1.0, 2.0]).is_infinite());
    }
}
