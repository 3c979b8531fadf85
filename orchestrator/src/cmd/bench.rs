//! `orchestrator bench`: measure the socket ring, the raw Zenoh ring, the distributed run, the
//! in-process engine and the design.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    /// Only the in-process engine and the design.
    #[arg(long)]
    pub in_process: bool,
    /// Simulated seconds of each distributed repetition.
    #[arg(long, default_value_t = 10.0)]
    pub distributed_seconds: f64,
    #[arg(long, default_value = "scenarios/paper.toml")]
    pub scenario: PathBuf,
    /// The scenario whose whole in-process run (`run --in-process`, set-up included, as a
    /// process of its own) is timed against its simulated time.
    #[arg(
        long,
        value_name = "SCENARIO",
        default_value = "scenarios/fe-active-300kmh.toml"
    )]
    pub realtime_scenario: PathBuf,
    /// Also write the figures as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Repetitions of the timed engine runs and of the design.
    #[arg(long, default_value_t = 21)]
    pub repetitions: usize,
    /// The CPU the processes of the rings and of the distributed run share, as
    /// `orchestrator run --loop-cpu` (the same for all three, so that their ratios compare
    /// like with like).
    #[arg(long, value_name = "auto|off|N", default_value_t = runtime::affinity::LoopCpu::Auto)]
    pub loop_cpu: runtime::affinity::LoopCpu,
    /// The raw ring and the distributed runs on Zenoh's low-latency transport instead of the
    /// queued default (as `run --low-latency-transport`): what the default costs.
    #[arg(long = "low-latency-transport")]
    pub low_latency: bool,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        in_process,
        distributed_seconds,
        scenario,
        realtime_scenario,
        json,
        repetitions,
        loop_cpu,
        low_latency,
    } = args;
    let cpu = loop_cpu.resolve()?;
    let prepared = orchestrator::prepare(&scenario)?;
    let name = orchestrator::scenario_name(&scenario);
    let mut report = bench::in_process(&prepared, &name, repetitions, repetitions)?;
    println!(
        "bench {} ({} steps per run, medians of {} repetitions)",
        report.scenario, report.steps_per_run, report.run_repetitions
    );
    println!(
        "  in-process   {:>12.0} steps/s   (target >= 1,000,000: {:.2}x)",
        report.in_process_steps_per_s,
        report.in_process_steps_per_s / 1e6
    );
    println!(
        "  design       {:>12.3} ms        (target <= 5 ms: {:.2}x)",
        report.design_ms,
        5.0 / report.design_ms
    );
    println!(
        "  certificate  {:>12.3} ms        (design + certificate target <= 100 ms: {:.2}x)",
        report.certificate_ms,
        100.0 / (report.design_ms + report.certificate_ms)
    );
    let whole = bench::whole_run(&realtime_scenario, repetitions.min(5))?;
    println!(
        "  whole run    {:>12.3} s         ({}, in-process, set-up included, {} s simulated: \
         {:.2}x real time; target >= 5x; median of {})",
        whole.seconds,
        whole.scenario,
        whole.simulated_seconds,
        whole.real_time_factor,
        whole.repetitions
    );
    report.whole_run = Some(whole);
    if in_process {
        write_json(json.as_deref(), &report)?;
        return Ok(());
    }
    // Distributed figures: the ring and the run alternate so both see the same machine.
    let mut long = prepared.scenario.clone();
    long.simulation.duration = distributed_seconds.max(long.simulation.step);
    long.simulation.evaluate_from = 0.0;
    let long = orchestrator::Prepared {
        path: prepared.path.clone(),
        scenario: long,
        gains: prepared.gains,
        design_json: prepared.design_json.clone(),
        design: None,
    };
    let exe = std::env::current_exe().map_err(|source| OrchestratorError::Input {
        path: PathBuf::from("/proc/self/exe"),
        source,
    })?;
    let reps = repetitions.clamp(1, 5);
    let (mut sockets, mut rings, mut runs, mut recorded) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for rep in 0..reps {
        sockets.push(orchestrator::socket_ring::measure(
            &exe,
            orchestrator::socket_ring::ROUNDS,
            60.0,
            cpu,
        )?);
        rings.push(bench::raw_ring(
            &exe,
            long.scenario.steps(),
            60.0,
            cpu,
            low_latency,
        )?);
        // A pair, its order alternating so that a machine speeding up or slowing down within
        // the pair does not always favour the same side.
        if rep % 2 == 0 {
            runs.push(bench::distributed(&long, 60.0, false, cpu, low_latency)?);
            recorded.push(bench::distributed(&long, 60.0, true, cpu, low_latency)?);
        } else {
            recorded.push(bench::distributed(&long, 60.0, true, cpu, low_latency)?);
            runs.push(bench::distributed(&long, 60.0, false, cpu, low_latency)?);
        }
    }
    let overheads: Vec<f64> = runs
        .iter()
        .zip(&recorded)
        .map(|(plain, rec)| 1.0 - rec / plain)
        .collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (socket, ring) = (median(sockets), median(rings));
    let (dist, rec) = (median(runs), median(recorded));
    let full = bench::FullBenchReport {
        scenario: name,
        whole_run: report.whole_run.clone(),
        socket_ring_steps_per_s: socket,
        raw_ring_steps_per_s: ring,
        distributed_steps_per_s: dist,
        in_process_steps_per_s: report.in_process_steps_per_s,
        ratio: dist / ring,
        ratio_to_socket_ring: dist / socket,
        distributed_recorded_steps_per_s: rec,
        recording_overhead: median(overheads.clone()),
        recording_overhead_pairs: overheads,
        design_ms: report.design_ms,
        distributed_steps: long.scenario.steps(),
        repetitions: reps,
        zenoh_runtime: runtime::process::loop_zenoh_runtime(),
        loop_cpu: cpu,
        transport: if low_latency { "low-latency" } else { "queued" }.to_string(),
    };
    println!(
        "  transport    {:>12}           (raw ring and runs, --low-latency-transport)",
        full.transport
    );
    match cpu {
        Some(c) => println!("  loop CPU     {c:>12}           (rings and runs, --loop-cpu)"),
        None => println!(
            "  loop CPU     {:>12}           (rings and runs, --loop-cpu)",
            "none"
        ),
    }
    println!(
        "  socket ring  {:>12.0} steps/s   (3 processes forwarding {} bytes over Unix sockets, no Zenoh)",
        full.socket_ring_steps_per_s,
        orchestrator::socket_ring::PAYLOAD
    );
    println!(
        "  raw ring     {:>12.0} steps/s   (3 processes forwarding {} bytes, medians of {reps})",
        full.raw_ring_steps_per_s,
        runtime::ring::RING_PAYLOAD
    );
    println!(
        "  distributed  {:>12.0} steps/s   ({} steps)",
        full.distributed_steps_per_s, full.distributed_steps
    );
    println!(
        "  ratio        {:>12.3}           (distributed / raw ring; target >= 0.8)",
        full.ratio
    );
    println!(
        "  ratio        {:>12.3}           (distributed / socket ring; target >= 0.35)",
        full.ratio_to_socket_ring
    );
    println!(
        "  recorded     {:>12.0} steps/s   (overhead {:.3}, median of {reps} pairs; target <= 0.05)",
        full.distributed_recorded_steps_per_s, full.recording_overhead
    );
    write_json(json.as_deref(), &full)?;
    Ok(())
}
