//! `orchestrator run`: design, then run a scenario and print the contact-force summary. By default
//! plant, observer and controller run as separate processes on loopback over Zenoh.

use super::prelude::*;
use orchestrator::launch;

#[derive(clap::Args)]
pub struct Args {
    pub scenario: PathBuf,
    /// Run plant, observer and controller in this process (the reference semantics).
    #[arg(long, conflicts_with = "remote")]
    pub in_process: bool,
    /// Attach to participants already running elsewhere (started with the same --run id)
    /// instead of starting them; use --listen/--connect to meet them.
    #[arg(long)]
    pub remote: bool,
    #[command(flatten)]
    pub zenoh: runtime::ZenohArgs,
    /// Write one CSV row per communication step.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Draw the figures (PNG) into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Print only errors.
    #[arg(long)]
    pub quiet: bool,
    /// Also write the run summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// Fault injection for tests: SIGKILL participant ROLE when it reaches STEP.
    #[arg(long, hide = true, value_name = "ROLE:STEP")]
    pub kill_participant: Option<String>,
    /// Fault injection for tests: participant ROLE stalls SECONDS before stepping from STEP.
    #[arg(
        long,
        hide = true,
        value_name = "ROLE:STEP:SECONDS",
        conflicts_with = "kill_participant"
    )]
    pub stall_participant: Option<String>,
    /// Record to this MCAP file (default recordings/<scenario>-<UTC time>.mcap).
    #[arg(long, value_name = "FILE", conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not record.
    #[arg(long)]
    pub no_record: bool,
    /// Record every participant's state every N steps (for `orchestrator resume`).
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<std::num::NonZeroU64>,
    /// Run even if the sampled loop is not certified at this step (the summary says so).
    #[arg(long)]
    pub uncertified: bool,
    /// The CPU the three local participants share: `auto` (of the CPUs this process may use,
    /// when two or more, the one the fewest processes are pinned to, the last on a tie), `off`
    /// (wherever the system puts them) or a CPU number. Pinned, they run under SCHED_BATCH.
    // A step hands over from thread to thread nine times: on one CPU each hand-over is a
    // context switch, across CPUs the wake-up of an idle one; SCHED_BATCH keeps a woken thread
    // from preempting the one that woke it (docs/BENCHMARKS.md).
    #[arg(long, value_name = "auto|off|N", default_value_t = runtime::affinity::LoopCpu::Auto)]
    pub loop_cpu: runtime::affinity::LoopCpu,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        scenario,
        in_process,
        remote,
        zenoh,
        csv,
        plot: plot_dir,
        quiet,
        summary_json,
        record,
        no_record,
        kill_participant,
        stall_participant,
        checkpoint_every,
        uncertified,
        loop_cpu,
    } = args;
    let cpu = loop_cpu.resolve()?;
    if plot_dir.is_some() && csv.is_none() {
        return Err(OrchestratorError::Csv {
            path: PathBuf::from("--plot"),
            line: 0,
            message: "--plot needs --csv FILE (the figures are drawn from the run table)".into(),
        });
    }
    let fault = fault_of(kill_participant.as_deref(), stall_participant.as_deref());
    let watch = orchestrator::progress::Watch::new(quiet);
    let loaded = protocol::Scenario::load(&scenario)?;
    let checked = launch::check(&scenario, loaded, uncertified, &watch)?;
    drop(watch);
    let launch::Checked {
        prepared,
        certificate,
        at_rest,
    } = checked;
    let placement = if in_process {
        launch::Placement::InProcess
    } else if remote {
        launch::Placement::Distributed(distributed::Participants::Remote(zenoh.clone()))
    } else {
        launch::Placement::Distributed(distributed::Participants::Local {
            bin_dir: distributed::default_bin_dir(),
            timeout: zenoh.timeout,
            step_timeout: zenoh.step_timeout,
            low_latency: zenoh.low_latency,
            fault,
            cpu,
        })
    };
    let mut recorder = if no_record {
        None
    } else {
        let path = record.unwrap_or_else(|| orchestrator::recording::default_path(&scenario));
        Some(launch::recorder(&path, &scenario, &prepared, &placement)?)
    };
    let bar = progress_bar(prepared.scenario.steps(), quiet);
    // --kill-self-at-step (hidden, shared with the participants): this process dies.
    let kill_self_at_step = zenoh.kill_self_at_step;
    let progress = |k: u64| {
        bar.set_position(k);
        if kill_self_at_step.is_some_and(|at| k >= at) {
            // SAFETY: raise(3) on this process; SIGKILL cannot be caught, so nothing
            // after this runs: exactly the crash the recording must survive.
            unsafe {
                libc::raise(libc::SIGKILL);
            }
        }
    };
    let plan = orchestrator::plan::Plan::every(checkpoint_every);
    let (summary, mode) = launch::run(
        &prepared,
        &placement,
        &plan,
        csv.as_deref(),
        recorder.as_mut(),
        progress,
    )?;
    bar.finish_and_clear();
    let recorded = recorder.map(|r| r.finish()).transpose()?;
    write_json(summary_json.as_deref(), &summary)?;
    if !quiet {
        println!(
            "{}: {} steps of {} s, {mode}, design solved in {:.2} ms",
            scenario.display(),
            prepared.scenario.steps(),
            prepared.scenario.simulation.step,
            prepared.solve_ms()
        );
        print!("{}", summary.to_text());
        if !certificate.certificate.certified {
            print!("WARNING: {}", certificate.to_text());
        }
        if let Some(check) = at_rest.as_ref().filter(|c| !c.stable()) {
            print!("WARNING: {}", check.to_text());
        }
        if let Some(path) = &recorded {
            println!("recording: {}", path.display());
        }
    }
    if let (Some(dir), Some(csv)) = (plot_dir.as_ref(), csv.as_ref()) {
        draw_figures(csv, prepared.scenario.controller.target_force, dir, quiet)?;
    }
    Ok(())
}

/// The hidden fault-injection options as the participant's extra arguments.
fn fault_of(kill: Option<&str>, stall: Option<&str>) -> Option<(Role, Vec<String>)> {
    let role_named = |name: &str| Role::PARTICIPANTS.into_iter().find(|r| r.name() == name);
    match (kill, stall) {
        (Some(f), _) => f.split_once(':').and_then(|(role, step)| {
            Some((
                role_named(role)?,
                vec!["--kill-self-at-step".into(), step.into()],
            ))
        }),
        (_, Some(f)) => f.split_once(':').and_then(|(role, at)| {
            Some((role_named(role)?, vec!["--stall-at-step".into(), at.into()]))
        }),
        _ => None,
    }
}

/// A progress bar on a terminal (indicatif draws nothing when stderr is not one).
fn progress_bar(steps: u64, quiet: bool) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(steps);
    if quiet {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps {per_sec} ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// The run's figures from its CSV.
fn draw_figures(csv: &Path, target: f64, dir: &Path, quiet: bool) -> Result<(), OrchestratorError> {
    let table = RunTable::read(csv)?;
    let files = plot::write_figures(&table, Some(target), dir)?;
    if !quiet {
        println!("figures: {}", dir.display());
        for f in files {
            println!("  {}", f.display());
        }
    }
    Ok(())
}
