//! `orchestrator sweep --bench`: what a study costs per run against the services, at 1, 2 and
//! 4 runs at a time, beside the same runs spawned one after the other as three fresh
//! processes each (what a script looping over `orchestrator run` gets, without the sampled-loop
//! certificate, which the sweep does not compute either). All measured in one invocation,
//! in rounds that alternate the variants, so that the ratios hold in the machine's present
//! state; each round also times the socket ring (`socket_ring`), which tells that state (fast
//! at 30 000 rounds/s and more, docs/BENCHMARKS.md).

use std::time::Instant;

use runtime::ZenohArgs;
use serde::Serialize;

use crate::distributed::{self, Participants};
use crate::{OrchestratorError, Prepared};

/// Runs at a time measured against the services.
pub const JOBS: [usize; 3] = [1, 2, 4];

#[derive(Debug, Clone, Serialize)]
pub struct SweepBench {
    pub runs: usize,
    pub steps_per_run: u64,
    pub rounds: usize,
    /// The three-process ring over Unix-domain sockets, no Zenoh (median of the rounds): the
    /// machine's state while the rates were measured.
    pub socket_ring_rounds_per_s: f64,
    /// Runs per second of sequential spawned runs (median of the rounds).
    pub spawned_runs_per_s: f64,
    pub services: Vec<JobsRate>,
}

#[derive(Debug, Clone, Serialize)]
pub struct JobsRate {
    pub jobs: usize,
    /// Runs per second against the services (median of the rounds).
    pub runs_per_s: f64,
    /// Against the spawned rate, median of the rounds' ratios (each round measures both).
    pub ratio_to_spawned: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Times the cases spawned one after the other: three fresh processes per run.
fn spawned(cases: &[Prepared], args: &ZenohArgs) -> Result<f64, OrchestratorError> {
    let participants = Participants::Local {
        bin_dir: distributed::default_bin_dir(),
        timeout: args.timeout,
        step_timeout: args.step_timeout,
        low_latency: false,
        fault: None,
        cpu: runtime::affinity::auto(),
    };
    let started = Instant::now();
    for case in cases {
        distributed::run(case, &participants, None, None, |_| {})?;
    }
    Ok(cases.len() as f64 / started.elapsed().as_secs_f64())
}

/// Times the cases against the services, `jobs` at a time; a failed run fails the bench.
fn against_services(
    cases: &[Prepared],
    jobs: usize,
    args: &ZenohArgs,
) -> Result<f64, OrchestratorError> {
    let started = Instant::now();
    for outcome in crate::sweep::run_cases(cases, jobs, args) {
        outcome?;
    }
    Ok(cases.len() as f64 / started.elapsed().as_secs_f64())
}

/// `rounds` rounds, each: the spawned runs, then the services at each of [`JOBS`].
pub fn bench(
    cases: &[Prepared],
    args: &ZenohArgs,
    rounds: usize,
) -> Result<SweepBench, OrchestratorError> {
    let rounds = rounds.max(1);
    let exe = std::env::current_exe().map_err(|source| OrchestratorError::Input {
        path: std::path::PathBuf::from("/proc/self/exe"),
        source,
    })?;
    let mut sockets = Vec::with_capacity(rounds);
    let mut spawned_rates = Vec::with_capacity(rounds);
    let mut rates: Vec<Vec<f64>> = vec![Vec::with_capacity(rounds); JOBS.len()];
    let mut ratios: Vec<Vec<f64>> = vec![Vec::with_capacity(rounds); JOBS.len()];
    for _ in 0..rounds {
        sockets.push(crate::socket_ring::measure(
            &exe,
            crate::socket_ring::ROUNDS,
            60.0,
            runtime::affinity::auto(),
        )?);
        let reference = spawned(cases, args)?;
        spawned_rates.push(reference);
        for (i, jobs) in JOBS.iter().enumerate() {
            let rate = against_services(cases, *jobs, args)?;
            rates[i].push(rate);
            ratios[i].push(rate / reference);
        }
    }
    Ok(SweepBench {
        runs: cases.len(),
        steps_per_run: cases.first().map_or(0, |c| c.scenario.steps()),
        rounds,
        socket_ring_rounds_per_s: median(sockets),
        spawned_runs_per_s: median(spawned_rates),
        services: JOBS
            .iter()
            .zip(rates.into_iter().zip(ratios))
            .map(|(jobs, (r, q))| JobsRate {
                jobs: *jobs,
                runs_per_s: median(r),
                ratio_to_spawned: median(q),
            })
            .collect(),
    })
}

/// The report as printed.
pub fn report(b: &SweepBench) -> String {
    let mut s = format!(
        "sweep bench: {} runs of {} steps, medians of {} rounds\n  socket ring {:>8.0} rounds/s (3 processes over Unix sockets, no Zenoh: the machine's state, fast >= 30000)\n  spawned     {:>8.2} runs/s   (three fresh processes per run, one run at a time)\n",
        b.runs, b.steps_per_run, b.rounds, b.socket_ring_rounds_per_s, b.spawned_runs_per_s
    );
    for j in &b.services {
        let target = match j.jobs {
            1 => "; target >= 1",
            2 => "; target >= 1.5",
            _ => "",
        };
        s.push_str(&format!(
            "  services j{} {:>8.2} runs/s   (ratio to spawned {:.2}{target})\n",
            j.jobs, j.runs_per_s, j.ratio_to_spawned
        ));
    }
    s
}
