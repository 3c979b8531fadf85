//! `orchestrator sweep`: a parameter grid (train speed × observer γ) run concurrently against
//! one set of participant services. Each row is a complete distributed run with its own run id
//! and its own design, so it equals the single run of that scenario at that speed. A lumped
//! scenario keeps its times (duration, window) and gets the grid point's constant speed in
//! place of any profile; a finite-element scenario of constant speed keeps its stretch of line
//! instead (its start, EN 50318's evaluated spans and its end, [`crate::compare::at_speed`]).

use std::path::Path;
use std::sync::{Arc, Mutex};

use protocol::scenario::CatenaryModel;
use protocol::Scenario;
use runtime::ZenohArgs;
use serde::Serialize;

use crate::distributed::{self, unique_suffix, Participants};
use crate::summary::Summary;
use crate::{OrchestratorError, Prepared};

#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub speed_kmh: f64,
    pub gamma: f64,
    pub summary: Summary,
    pub steps_per_s: f64,
}

/// One result slot per grid point, filled by the worker that ran it.
type Slots = Arc<Mutex<Vec<Option<Result<SweepRow, OrchestratorError>>>>>;

pub fn parse_grid(text: &str, what: &str) -> Result<Vec<f64>, String> {
    let bad = |m: &str| format!("--{what} `{text}`: {m}");
    if let Some((range, step)) = text
        .rsplit_once(':')
        .filter(|_| text.matches(':').count() == 2)
    {
        let (a, b) = range
            .split_once(':')
            .ok_or_else(|| bad("expected a:b:step"))?;
        let (a, b, step): (f64, f64, f64) = (
            a.trim().parse().map_err(|_| bad("start is not a number"))?,
            b.trim().parse().map_err(|_| bad("end is not a number"))?,
            step.trim()
                .parse()
                .map_err(|_| bad("step is not a number"))?,
        );
        if !(step > 0.0 && b >= a) || (b - a) / step > 10_000.0 {
            return Err(bad("need step > 0, end >= start, at most 10 000 values"));
        }
        let n = ((b - a) / step + 1e-9).floor() as usize;
        return Ok((0..=n).map(|i| a + i as f64 * step).collect());
    }
    text.split(',')
        .map(|v| v.trim().parse().map_err(|_| bad("not a number")))
        .collect()
}

/// The scenario of one grid point: `base` (read from `path`) at `speed` km/h with observer
/// `gamma`.
pub fn grid_scenario(
    base: &Scenario,
    path: &Path,
    speed: f64,
    gamma: f64,
) -> Result<Scenario, OrchestratorError> {
    let fe = base.catenary.model == CatenaryModel::FiniteElement;
    let mut s = if fe && base.constant_speed_mps().is_some() {
        // Over the same stretch of line: the FE line's start and evaluated spans.
        crate::compare::at_speed(base, path, speed)?
    } else {
        // A speed profile is replaced by the grid point's constant speed.
        let mut s = base.clone();
        s.train.speed_kmh = Some(speed);
        s.train.speed_profile = None;
        s.train.speed_points = None;
        s
    };
    s.observer.gamma = gamma;
    s.validate(path)?;
    Ok(s)
}

/// Runs every combination, at most `jobs` at a time, against services reachable through `args`.
pub fn run(
    base: &Prepared,
    speeds: &[f64],
    gammas: &[f64],
    jobs: usize,
    args: &ZenohArgs,
) -> Result<Vec<SweepRow>, OrchestratorError> {
    let cases = cases(base, speeds, gammas)?;
    run_cases(&cases, jobs, args).into_iter().collect()
}

/// The grid's scenarios, in speed-major order, each with its own design.
pub fn cases(
    base: &Prepared,
    speeds: &[f64],
    gammas: &[f64],
) -> Result<Vec<Prepared>, OrchestratorError> {
    let mut cases = Vec::new();
    for &speed in speeds {
        for &gamma in gammas {
            let s = grid_scenario(&base.scenario, &base.path, speed, gamma)?;
            let design = design::design(&s).map_err(|source| OrchestratorError::Design {
                scenario: base.path.clone(),
                source: Box::new(source),
            })?;
            cases.push(Prepared::solved(&base.path, s, design));
        }
    }
    Ok(cases)
}

/// Runs `cases`, at most `jobs` at a time, against the services (each with a run id of its
/// own); one outcome per case, in order.
pub fn run_cases(
    cases: &[Prepared],
    jobs: usize,
    args: &ZenohArgs,
) -> Vec<Result<SweepRow, OrchestratorError>> {
    // One session for every run of the sweep: a run of its own session paid for opening it,
    // for the services' gossip to find it before its Instantiate got through (5-20 ms), and
    // for closing it (6-12 ms), next to runs of 150-250 ms (2026-12-20).
    let shared = ZenohArgs {
        open_before_scouted: true,
        ..runtime::run_args(args, "sweep")
    };
    let session = match runtime::open_session(&shared) {
        Ok(session) => session,
        Err(e) => {
            let message = e.to_string();
            return cases
                .iter()
                .map(|_| {
                    Err(OrchestratorError::Runtime(runtime::RuntimeError::Zenoh(
                        message.clone(),
                    )))
                })
                .collect();
        }
    };
    let queue = Arc::new(Mutex::new((0..cases.len()).collect::<Vec<_>>()));
    let results: Slots = Arc::new(Mutex::new((0..cases.len()).map(|_| None).collect()));
    let stamp = unique_suffix();
    std::thread::scope(|scope| {
        for slot in 0..jobs.clamp(1, cases.len().max(1)) {
            let (queue, results, cases, session) =
                (queue.clone(), results.clone(), &cases, &session);
            scope.spawn(move || loop {
                let Some(i) = queue.lock().ok().and_then(|mut q| q.pop()) else {
                    return;
                };
                let case = &cases[i];
                let run = format!("sweep-{stamp}-{i}");
                // The run's link is on the sweep's session, so nothing here opens one.
                let a = ZenohArgs {
                    // This job's runs share a CPU on each service host (`runtime::affinity`).
                    loop_slot: u32::try_from(slot).ok(),
                    ..runtime::run_args(args, &run)
                };
                let (speed_kmh, gamma) = (
                    case.scenario.constant_speed_mps().map_or(0.0, |v| v * 3.6),
                    case.scenario.observer.gamma,
                );
                let participants = Participants::Services(a, Some(session.clone()));
                let outcome = distributed::run(case, &participants, None, None, |_| {})
                    .map(|r| SweepRow {
                        speed_kmh,
                        gamma,
                        summary: r.summary,
                        steps_per_s: case.scenario.steps() as f64 / r.stepping_seconds,
                    })
                    .map_err(|source| OrchestratorError::SweepPoint {
                        speed_kmh,
                        gamma,
                        run,
                        source: Box::new(source),
                    });
                if let Ok(mut r) = results.lock() {
                    r[i] = Some(outcome);
                }
            });
        }
    });
    runtime::close_session(session);
    let results = Arc::try_unwrap(results)
        .ok()
        .and_then(|m| m.into_inner().ok())
        .unwrap_or_default();
    results
        .into_iter()
        .zip(cases)
        .map(|(r, case)| {
            r.unwrap_or_else(|| {
                Err(OrchestratorError::Csv {
                    path: case.path.clone(),
                    line: 0,
                    message: "a sweep case did not run".into(),
                })
            })
        })
        .collect()
}

/// The sweep as a table.
pub fn table(rows: &[SweepRow]) -> String {
    let mut s = format!(
        "{:>9} {:>7} {:>10} {:>9} {:>10} {:>10} {:>7} {:>9}\n",
        "speed", "gamma", "Fm (N)", "sigma", "max (N)", "min (N)", "loss %", "steps/s"
    );
    for r in rows {
        let m = &r.summary;
        s.push_str(&format!(
            "{:>9.1} {:>7.2} {:>10.4} {:>9.4} {:>10.4} {:>10.4} {:>7.2} {:>9.0}\n",
            r.speed_kmh,
            r.gamma,
            m.mean,
            m.std,
            m.max,
            m.min,
            m.contact_loss_percent,
            r.steps_per_s
        ));
    }
    s
}
