//! `orchestrator bench --in-process`: engine throughput and design time, measured in one run.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::engine::Engine;
use crate::{OrchestratorError, Prepared};

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub scenario: String,
    /// Communication steps per second of the in-process engine (median of the repetitions).
    pub in_process_steps_per_s: f64,
    /// Median wall time of a complete design (controller + observer, with checks), ms.
    pub design_ms: f64,
    /// Median wall time of the sampled-loop certificate at the scenario's step, ms: with the
    /// design, what `orchestrator run` does before it steps.
    pub certificate_ms: f64,
    pub design_repetitions: usize,
    pub run_repetitions: usize,
    pub steps_per_run: u64,
    /// A whole run of the real-time scenario (`bench --realtime-scenario`), if it was timed.
    pub whole_run: Option<WholeRun>,
}

/// A whole `orchestrator run SCENARIO --in-process --no-record --quiet`, timed from outside.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WholeRun {
    pub scenario: String,
    /// Median wall time of the process, s: what a user waits for, its set-up included.
    pub seconds: f64,
    pub simulated_seconds: f64,
    /// Simulated over wall seconds.
    pub real_time_factor: f64,
    pub repetitions: usize,
}

/// Times `repetitions` whole runs of `scenario` as child processes of this binary. Each is a
/// process of its own because one process caches what a run sets up (a finite-element line,
/// its stiffness samples), and a user's run pays for it every time.
pub fn whole_run(scenario: &Path, repetitions: usize) -> Result<WholeRun, OrchestratorError> {
    let failed = |message: String| OrchestratorError::TimedRun {
        scenario: scenario.to_path_buf(),
        message,
    };
    let loaded = protocol::Scenario::load(scenario)?;
    let exe = std::env::current_exe().map_err(|e| failed(format!("this executable: {e}")))?;
    let mut times = Vec::with_capacity(repetitions.max(1));
    for _ in 0..repetitions.max(1) {
        let start = Instant::now();
        let out = std::process::Command::new(&exe)
            .arg("run")
            .arg(scenario)
            .args(["--in-process", "--no-record", "--quiet"])
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .output()
            .map_err(|source| OrchestratorError::Spawn {
                program: exe.clone(),
                source,
            })?;
        times.push(start.elapsed().as_secs_f64());
        if !out.status.success() {
            return Err(failed(format!(
                "{}: {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
    }
    let seconds = median(times);
    let simulated_seconds = loaded.simulation.duration;
    Ok(WholeRun {
        scenario: crate::scenario_name(scenario),
        seconds,
        simulated_seconds,
        real_time_factor: simulated_seconds / seconds,
        repetitions: repetitions.max(1),
    })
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
    let gains = prepared.gains;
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
            source: Box::new(source),
        })?;
        designs.push(start.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(d);
    }
    let mut certificates = Vec::with_capacity(design_repetitions);
    let watch = crate::progress::Watch::silent();
    for _ in 0..design_repetitions.max(1) {
        let start = Instant::now();
        let c = crate::sampled::certificate(
            &prepared.path,
            &prepared.scenario,
            &gains,
            crate::sampled::Extent::AtStep,
            &watch,
        )?;
        certificates.push(start.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(c);
    }
    Ok(BenchReport {
        scenario: name.to_string(),
        in_process_steps_per_s: median(rates),
        design_ms: median(designs),
        certificate_ms: median(certificates),
        design_repetitions: design_repetitions.max(1),
        run_repetitions: run_repetitions.max(1),
        steps_per_run: steps,
        whole_run: None,
    })
}

/// Rounds of the raw ring per repetition (after a warm-up of a tenth of that).
pub const RING_ROUNDS: u64 = 10_000;

/// The raw Zenoh ring through three processes (`orchestrator ring-node`), rounds per second.
pub fn raw_ring(
    bin: &std::path::Path,
    rounds: u64,
    timeout: f64,
    cpu: Option<usize>,
    low_latency: bool,
) -> Result<f64, OrchestratorError> {
    use crate::distributed::{free_port, unique_suffix, Children};
    use protocol::wire::{pb, Role};
    let run = format!("ring-{}-{}", std::process::id(), unique_suffix());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let args = runtime::ZenohArgs {
        run: run.clone(),
        listen: vec![endpoint.clone()],
        timeout,
        low_latency,
        ..runtime::ZenohArgs::default()
    };
    let mut link =
        runtime::Link::open(&args, Role::Orchestrator).map_err(OrchestratorError::Runtime)?;
    let result = runtime::ring::result_key(&run);
    link.subscribe(&result)
        .map_err(OrchestratorError::Runtime)?;
    let specs = (0..3)
        .map(|i| {
            let a = [
                "ring-node",
                "--index",
                &i.to_string(),
                "--nodes",
                "3",
                "--rounds",
                &rounds.to_string(),
                "--warmup",
                &(rounds / 10).to_string(),
                "--run",
                &run,
                "--connect",
                &endpoint,
                "--listen",
                "tcp/127.0.0.1:0",
                "--timeout",
                &timeout.to_string(),
            ];
            let mut a: Vec<String> = a.iter().map(|s| s.to_string()).collect();
            if low_latency {
                a.push("--low-latency-transport".into());
            }
            (Role::Unspecified, bin.to_path_buf(), a)
        })
        .collect();
    let children = Children::spawn(specs, cpu, &link)?;
    let rate = link
        .next(&result, "the ring's result")
        .map_err(OrchestratorError::Runtime)
        .map(|b| {
            let mut x = [0u8; 8];
            x.copy_from_slice(&b[..8.min(b.len())]);
            f64::from_le_bytes(x)
        });
    let _ = link.control(pb::control::Command::Terminate, "");
    children.finish(std::time::Duration::from_secs(10));
    link.close();
    rate
}

/// Steps per second of a distributed run of the scenario, START to last step; with `record`,
/// every message also goes to an MCAP file (in the system's temporary directory, removed after).
pub fn distributed(
    prepared: &Prepared,
    timeout: f64,
    record: bool,
    cpu: Option<usize>,
    low_latency: bool,
) -> Result<f64, OrchestratorError> {
    let participants = crate::distributed::Participants::Local {
        bin_dir: crate::distributed::default_bin_dir(),
        timeout,
        step_timeout: runtime::ZenohArgs::default().step_timeout,
        low_latency,
        fault: None,
        cpu,
    };
    let path = std::env::temp_dir().join(format!(
        "pac-bench-{}-{}.mcap",
        std::process::id(),
        crate::distributed::unique_suffix()
    ));
    let mut recorder = if record {
        Some(crate::recording::Recorder::create(
            &path,
            &crate::recording::RecordingInfo {
                scenario_file: &prepared.path,
                scenario: &prepared.scenario,
                design_json: String::new(),
                mode: "bench",
            },
        )?)
    } else {
        None
    };
    let run = crate::distributed::run(prepared, &participants, None, recorder.as_mut(), |_| {});
    if let Some(r) = recorder {
        r.finish()?;
        let _ = std::fs::remove_file(&path);
    }
    Ok(prepared.scenario.steps() as f64 / run?.stepping_seconds)
}

/// All figures of `orchestrator bench`, measured in one invocation on the same settings.
#[derive(Debug, Clone, Serialize)]
pub struct FullBenchReport {
    pub scenario: String,
    /// A whole in-process run of the real-time scenario, set-up included.
    pub whole_run: Option<WholeRun>,
    /// The same ring over Unix-domain sockets, no Zenoh (`socket_ring`): the machine's floor.
    pub socket_ring_steps_per_s: f64,
    pub raw_ring_steps_per_s: f64,
    pub distributed_steps_per_s: f64,
    pub in_process_steps_per_s: f64,
    /// distributed / raw ring.
    pub ratio: f64,
    /// distributed / socket ring.
    pub ratio_to_socket_ring: f64,
    /// Distributed steps/s with every message recorded to MCAP.
    pub distributed_recorded_steps_per_s: f64,
    /// 1 − recorded / unrecorded distributed rate: the median over the pairs (each pair one
    /// run of each, back to back).
    pub recording_overhead: f64,
    /// That overhead in each pair, in order.
    pub recording_overhead_pairs: Vec<f64>,
    pub design_ms: f64,
    pub distributed_steps: u64,
    pub repetitions: usize,
    /// The Zenoh runtime threads of the raw ring's nodes and the runs' participants
    /// (`runtime::process::loop_zenoh_runtime`).
    pub zenoh_runtime: String,
    /// The CPU the rings' and the runs' processes shared (`--loop-cpu`), under `SCHED_BATCH`
    /// (`runtime::affinity::pin_command`); None: unpinned, the normal policy.
    pub loop_cpu: Option<usize>,
    /// Zenoh's unicast transport of the raw ring and the runs: `queued` or `low-latency`.
    pub transport: String,
}
