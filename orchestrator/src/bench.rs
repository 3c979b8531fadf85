//! `orchestrator bench --in-process`: engine throughput and design time, measured in one run.

use std::time::Instant;

use serde::Serialize;

use crate::engine::{Engine, Gains};
use crate::{OrchestratorError, Prepared};

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub scenario: String,
    /// Communication steps per second of the in-process engine (median of the repetitions).
    pub in_process_steps_per_s: f64,
    /// Median wall time of a complete design (controller + observer, with checks), ms.
    pub design_ms: f64,
    pub design_repetitions: usize,
    pub run_repetitions: usize,
    pub steps_per_run: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs the engine repeatedly (each repetition at least ~0.2 s of work) and the design
/// `design_repetitions` times.
pub fn in_process(
    prepared: &Prepared,
    name: &str,
    run_repetitions: usize,
    design_repetitions: usize,
) -> Result<BenchReport, OrchestratorError> {
    let gains = Gains::of(&prepared.design, &prepared.scenario);
    let steps = prepared.scenario.steps();
    // Enough whole runs per repetition that timer resolution and setup do not matter.
    let runs_per_rep = (200_000 / steps.max(1)).max(1);
    let mut rates = Vec::with_capacity(run_repetitions);
    let mut checksum = 0.0;
    for _ in 0..run_repetitions.max(1) {
        let start = Instant::now();
        for _ in 0..runs_per_rep {
            let mut engine = Engine::new(&prepared.scenario, &gains)?;
            engine.run(|s| checksum += s.y)?;
        }
        let seconds = start.elapsed().as_secs_f64();
        rates.push((runs_per_rep * steps) as f64 / seconds);
    }
    std::hint::black_box(checksum);
    let mut designs = Vec::with_capacity(design_repetitions);
    for _ in 0..design_repetitions.max(1) {
        let start = Instant::now();
        let d = design::design(&prepared.scenario).map_err(|source| OrchestratorError::Design {
            scenario: prepared.path.clone(),
            source,
        })?;
        designs.push(start.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(d);
    }
    Ok(BenchReport {
        scenario: name.to_string(),
        in_process_steps_per_s: median(rates),
        design_ms: median(designs),
        design_repetitions: design_repetitions.max(1),
        run_repetitions: run_repetitions.max(1),
        steps_per_run: steps,
    })
}
