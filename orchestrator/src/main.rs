//! `orchestrator`: design, run, plot and benchmark PAC co-simulations.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use orchestrator::recorded::DesignSource;
use orchestrator::recording::Recording;
use orchestrator::{bench, csv::RunTable, distributed, plot, replay, sweep, OrchestratorError};
use protocol::wire::Role;

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Active pantograph control in co-simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design, then run a scenario and print the contact-force summary. By default plant,
    /// observer and controller run as separate processes on loopback over Zenoh.
    Run {
        scenario: PathBuf,
        /// Run plant, observer and controller in this process (the reference semantics).
        #[arg(long, conflicts_with = "remote")]
        in_process: bool,
        /// Attach to participants already running elsewhere (started with the same --run id)
        /// instead of starting them; use --listen/--connect to meet them.
        #[arg(long)]
        remote: bool,
        #[command(flatten)]
        zenoh: runtime::ZenohArgs,
        /// Write one CSV row per communication step.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Draw the figures (PNG) into this directory.
        #[arg(long, value_name = "DIR")]
        plot: Option<PathBuf>,
        /// Print only errors.
        #[arg(long)]
        quiet: bool,
        /// Also write the run summary as JSON.
        #[arg(long, value_name = "FILE")]
        summary_json: Option<PathBuf>,
        /// Fault injection for tests: SIGKILL participant ROLE when it reaches STEP.
        #[arg(long, hide = true, value_name = "ROLE:STEP")]
        kill_participant: Option<String>,
        /// Fault injection for tests: participant ROLE stalls SECONDS before stepping from STEP.
        #[arg(
            long,
            hide = true,
            value_name = "ROLE:STEP:SECONDS",
            conflicts_with = "kill_participant"
        )]
        stall_participant: Option<String>,
        /// Record to this MCAP file (default recordings/<scenario>-<UTC time>.mcap).
        #[arg(long, value_name = "FILE", conflicts_with = "no_record")]
        record: Option<PathBuf>,
        /// Do not record.
        #[arg(long)]
        no_record: bool,
        /// Record every participant's state every N steps (for `orchestrator resume`).
        #[arg(long, value_name = "N")]
        checkpoint_every: Option<std::num::NonZeroU64>,
        /// Run even if the sampled loop is not certified at this step (the summary says so).
        #[arg(long)]
        uncertified: bool,
    },
    /// Print a recording's channels, message counts, time range and metadata.
    Inspect { recording: PathBuf },
    /// Replay a recording. By default the recorded scenario is run again and every step
    /// message compared with the recorded bytes (exit 1 with the first difference).
    Replay {
        recording: PathBuf,
        /// Run this participant live (its real binary over Zenoh) against the other two
        /// participants' recorded messages, and compare its outputs with the recorded ones.
        #[arg(long, value_name = "ROLE", value_parser = ["plant", "observer", "controller"])]
        replace: Option<String>,
        /// With --replace: the participant program to run (default: the workspace binary).
        #[arg(long, value_name = "FILE", requires = "replace")]
        program: Option<PathBuf>,
        /// With --replace: instantiate the live participant with the gains of this design
        /// report (`orchestrator design --json`) instead of the recorded ones.
        #[arg(long, value_name = "DESIGN.json", requires = "replace")]
        gains: Option<PathBuf>,
        /// Re-run in-process whatever the recorded mode.
        #[arg(long, conflicts_with_all = ["replace", "publish"])]
        in_process: bool,
        /// Keep the re-run's own recording here.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["replace", "publish"])]
        record: Option<PathBuf>,
        /// Step with the scenario's design solved again on this machine instead of the
        /// recorded gains (to see what a re-solve changes; differs in the last digits across
        /// BLAS kernels).
        #[arg(long, conflicts_with_all = ["replace", "publish"])]
        resolved_design: bool,
        /// Publish the recorded step messages on Zenoh (run id --run) for live tools.
        #[arg(long, conflicts_with = "replace")]
        publish: bool,
        /// With --publish: playback speed, × simulation time (0: as fast as possible).
        #[arg(long, default_value_t = 1.0, requires = "publish")]
        speed: f64,
        #[command(flatten)]
        zenoh: runtime::ZenohArgs,
    },
    /// Continue a recording from one of its checkpoints (`run --checkpoint-every N`), in the
    /// recorded mode: steps K..N, recorded as a run of their own.
    Resume {
        recording: PathBuf,
        /// The checkpoint step K to continue from.
        #[arg(long, value_name = "K")]
        from_step: u64,
        /// Run in-process whatever the recorded mode.
        #[arg(long)]
        in_process: bool,
        /// Record to this MCAP file (default recordings/<name>-<UTC time>.mcap).
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// Write one CSV row per communication step K..N.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Step with the design solved again here instead of the recorded gains.
        #[arg(long)]
        resolved_design: bool,
        /// Print only errors.
        #[arg(long)]
        quiet: bool,
    },
    /// What the controller buys on each plant fidelity: every scenario in-process with its
    /// controller and with a passive pantograph (u = target_force), as a Markdown table.
    Compare {
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Also write the rows as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Print the EN 50318 validation table(s) of the finite-element catenary model, each
    /// figure beside the standard's range (a report: exit 0 whatever the verdict).
    Validate {
        #[command(subcommand)]
        case: orchestrator::validate::Case,
    },
    /// Write the run CSV (one row per step) of a recording.
    Export {
        recording: PathBuf,
        #[arg(long, value_name = "FILE")]
        csv: PathBuf,
    },
    /// Solve the controller and observer LMIs and print the design report.
    Design {
        scenario: PathBuf,
        /// Also write the report as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Draw the figures of a run CSV or of a recording (.mcap).
    Plot {
        /// A run CSV or an MCAP recording.
        #[arg(value_name = "CSV|MCAP")]
        csv: PathBuf,
        /// Scenario of the run, for the target force line.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Target force line, N (overrides the scenario's).
        #[arg(long)]
        target: Option<f64>,
        /// Output directory.
        #[arg(long, value_name = "DIR", default_value = "figures")]
        out: PathBuf,
    },
    /// Measure the raw Zenoh ring, the distributed run, the in-process engine and the design.
    Bench {
        /// Only the in-process engine and the design.
        #[arg(long)]
        in_process: bool,
        /// Simulated seconds of each distributed repetition.
        #[arg(long, default_value_t = 10.0)]
        distributed_seconds: f64,
        #[arg(long, default_value = "scenarios/paper.toml")]
        scenario: PathBuf,
        /// Also write the figures as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Repetitions of the timed engine runs and of the design.
        #[arg(long, default_value_t = 21)]
        repetitions: usize,
    },
    /// Run a grid of train speeds × observer gammas concurrently against participant services
    /// (`plant serve`, `observer serve`, `controller serve`) and print a table.
    Sweep {
        scenario: PathBuf,
        /// Train speeds, km/h: `100:350:50` or `120,250`.
        #[arg(long, default_value = "100:350:50")]
        speeds: String,
        /// Observer decay rates: `20` or `10,20,40`.
        #[arg(long)]
        gammas: Option<String>,
        /// Runs at a time.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Also write the rows as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        #[command(flatten)]
        zenoh: runtime::ZenohArgs,
    },
    /// Write the wire schema (an encoded protobuf FileDescriptorSet of pac/v1/pac.proto), for
    /// tools in other languages.
    Schema {
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Generate test certificates (a CA, one key and certificate per role), a user/password
    /// dictionary and one Zenoh configuration per role (DIR/<role>.json5: TLS only, mutual TLS,
    /// user/password, access control) for distributed runs; see docs/SECURITY.md.
    Certs {
        dir: PathBuf,
        /// Roles to issue a certificate and configuration for.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "plant,observer,controller,orchestrator"
        )]
        roles: Vec<String>,
        /// Host names or addresses of the machines, added to every certificate (besides
        /// localhost and 127.0.0.1): each peer dials the others by the addresses they announce.
        #[arg(long, value_delimiter = ',', value_name = "HOST")]
        hosts: Vec<String>,
        /// The absolute directory the files will be in on the machines (default: DIR).
        #[arg(long, value_name = "DIR")]
        installed_at: Option<PathBuf>,
        /// Validity of the certificates, days from now.
        #[arg(long, default_value_t = 365)]
        days: u32,
        /// Overwrite existing files.
        #[arg(long)]
        force: bool,
    },
    /// One node of the raw ring (started by `bench`).
    #[command(hide = true)]
    RingNode {
        #[arg(long)]
        index: usize,
        #[arg(long)]
        nodes: usize,
        #[arg(long)]
        rounds: u64,
        #[arg(long)]
        warmup: u64,
        #[command(flatten)]
        zenoh: runtime::ZenohArgs,
    },
}

fn main() -> ExitCode {
    runtime::configure_process();
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every error's message already includes its cause.
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), OrchestratorError> {
    std::fs::write(path, text).map_err(|source| OrchestratorError::Output {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `value` as pretty JSON to `path`, when one was asked for.
fn write_json(path: Option<&Path>, value: &impl serde::Serialize) -> Result<(), OrchestratorError> {
    match path {
        Some(path) => write_file(
            path,
            &serde_json::to_string_pretty(value).unwrap_or_default(),
        ),
        None => Ok(()),
    }
}

fn execute(command: Command) -> Result<(), OrchestratorError> {
    match command {
        Command::Run {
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
        } => {
            // --kill-self-at-step (hidden, shared with the participants): this process dies.
            let kill_self_at_step = zenoh.kill_self_at_step;
            let role_named = |name: &str| Role::PARTICIPANTS.into_iter().find(|r| r.name() == name);
            let fault = match (&kill_participant, &stall_participant) {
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
            };
            let prepared = orchestrator::prepare(&scenario)?;
            let certificate = orchestrator::sampled::require(&prepared, uncertified)?;
            let at_rest = orchestrator::rest::require(&prepared, uncertified)?;
            let mode = if in_process {
                "in-process"
            } else {
                "distributed"
            };
            let mut recorder = if no_record {
                None
            } else {
                let path = record.unwrap_or_else(|| orchestrator::record::default_path(&scenario));
                Some(orchestrator::record::Recorder::create(
                    &path,
                    &orchestrator::record::RecordingInfo {
                        scenario_file: &scenario,
                        scenario: &prepared.scenario,
                        design_json: prepared.design_json.clone(),
                        mode,
                    },
                )?)
            };
            // A progress bar on a terminal (indicatif draws nothing when stderr is not one).
            let bar = indicatif::ProgressBar::new(prepared.scenario.steps());
            if quiet {
                bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
            }
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps {per_sec} ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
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
            let plan = orchestrator::resume::Plan::every(checkpoint_every);
            let (summary, mode) = if in_process {
                let summary = orchestrator::resume::run_in_process(
                    &prepared,
                    &plan,
                    csv.as_deref(),
                    recorder.as_mut(),
                    progress,
                )?;
                (summary, "in-process".to_string())
            } else {
                let participants = if remote {
                    distributed::Participants::Remote(zenoh)
                } else {
                    distributed::Participants::Local {
                        bin_dir: distributed::default_bin_dir(),
                        timeout: zenoh.timeout,
                        step_timeout: zenoh.step_timeout,
                        queued: zenoh.queued,
                        fault,
                    }
                };
                let run = distributed::run_planned(
                    &prepared,
                    &participants,
                    &plan,
                    csv.as_deref(),
                    recorder.as_mut(),
                    progress,
                )?;
                if let Some(r) = recorder.as_mut() {
                    let hosts: Vec<(String, String)> = run
                        .hosts
                        .iter()
                        .map(|(role, host)| (role.name().to_string(), host.clone()))
                        .collect();
                    r.hosts(&hosts)?;
                }
                let hosts: Vec<String> = run
                    .hosts
                    .iter()
                    .map(|(role, host)| format!("{} on {host}", role.name()))
                    .collect();
                (run.summary, format!("distributed ({})", hosts.join(", ")))
            };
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
                let table = RunTable::read(csv)?;
                let files = plot::write_figures(
                    &table,
                    Some(prepared.scenario.controller.target_force),
                    dir,
                )?;
                if !quiet {
                    println!("figures: {}", dir.display());
                    for f in files {
                        println!("  {}", f.display());
                    }
                }
            } else if plot_dir.is_some() {
                return Err(OrchestratorError::Csv {
                    path: PathBuf::from("--plot"),
                    line: 0,
                    message: "--plot needs --csv FILE (the figures are drawn from the run table)"
                        .into(),
                });
            }
            Ok(())
        }
        Command::Design { scenario, json } => {
            let loaded = protocol::Scenario::load(&scenario)?;
            let solved = design::design(&loaded).map_err(|source| OrchestratorError::Design {
                scenario: scenario.clone(),
                source: Box::new(source),
            })?;
            let report =
                design::DesignReport::new(&scenario.display().to_string(), &loaded, &solved);
            print!("{}", report.to_text());
            let prepared = orchestrator::Prepared::solved(&scenario, loaded, solved);
            let certificate = orchestrator::sampled::certificate(
                &prepared.path,
                &prepared.scenario,
                &prepared.gains,
                prepared.design.as_ref(),
            )?;
            print!("{}", certificate.to_text());
            let at_rest =
                orchestrator::rest::check(&prepared.path, &prepared.scenario, &prepared.gains)?;
            if let Some(check) = &at_rest {
                print!("{}", check.to_text());
            }
            if let Some(path) = json {
                write_file(&path, &report.to_json())?;
            }
            Ok(())
        }
        Command::Plot {
            csv,
            scenario,
            target,
            out,
        } => {
            let recording = if csv.extension().is_some_and(|e| e == "mcap") {
                Some(Recording::open(&csv)?)
            } else {
                None
            };
            let target = match (target, scenario, &recording) {
                (Some(t), _, _) => Some(t),
                (None, Some(s), _) => Some(protocol::Scenario::load(&s)?.controller.target_force),
                (None, None, Some(r)) => Some(r.scenario.controller.target_force),
                (None, None, None) => None,
            };
            let table = match &recording {
                Some(r) => RunTable::from_samples(&r.samples()?),
                None => RunTable::read(&csv)?,
            };
            for f in plot::write_figures(&table, target, &out)? {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Bench {
            in_process,
            distributed_seconds,
            scenario,
            json,
            repetitions,
        } => {
            let prepared = orchestrator::prepare(&scenario)?;
            let name = orchestrator::scenario_name(&scenario);
            let report = bench::in_process(&prepared, &name, repetitions, repetitions)?;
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
            let (mut rings, mut runs, mut recorded) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..reps {
                rings.push(bench::raw_ring(&exe, long.scenario.steps(), 60.0)?);
                runs.push(bench::distributed(&long, 60.0, false)?);
                recorded.push(bench::distributed(&long, 60.0, true)?);
            }
            let median = |mut v: Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let (ring, dist, rec) = (median(rings), median(runs), median(recorded));
            let full = bench::FullBenchReport {
                scenario: name,
                raw_ring_steps_per_s: ring,
                distributed_steps_per_s: dist,
                in_process_steps_per_s: report.in_process_steps_per_s,
                ratio: dist / ring,
                distributed_recorded_steps_per_s: rec,
                recording_overhead: 1.0 - rec / dist,
                design_ms: report.design_ms,
                distributed_steps: long.scenario.steps(),
                repetitions: reps,
                zenoh_runtime: std::env::var("ZENOH_RUNTIME").unwrap_or_default(),
            };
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
                "  recorded     {:>12.0} steps/s   (overhead {:.3}; target <= 0.05)",
                full.distributed_recorded_steps_per_s, full.recording_overhead
            );
            write_json(json.as_deref(), &full)?;
            Ok(())
        }
        Command::Sweep {
            scenario,
            speeds,
            gammas,
            jobs,
            json,
            zenoh,
        } => {
            let prepared = orchestrator::prepare(&scenario)?;
            let grid_error = |message: String| OrchestratorError::Csv {
                path: scenario.clone(),
                line: 0,
                message,
            };
            let speeds = sweep::parse_grid(&speeds, "speeds").map_err(grid_error)?;
            let gammas = match gammas {
                Some(g) => sweep::parse_grid(&g, "gammas").map_err(grid_error)?,
                None => vec![prepared.scenario.observer.gamma],
            };
            let rows = sweep::run(&prepared, &speeds, &gammas, jobs, &zenoh)?;
            print!("{}", sweep::table(&rows));
            write_json(json.as_deref(), &rows)?;
            Ok(())
        }
        Command::Replay {
            recording,
            replace,
            program,
            gains,
            in_process,
            record,
            resolved_design,
            publish,
            speed,
            zenoh,
        } => {
            let rec = Recording::open(&recording)?;
            if publish {
                if !(speed.is_finite() && speed >= 0.0) {
                    return Err(OrchestratorError::Recording {
                        path: PathBuf::from("--speed"),
                        message: format!("{speed} is out of range: need a finite speed >= 0"),
                    });
                }
                let n = replay::publish(&rec, &zenoh, speed)?;
                println!("published {n} step messages on pac/{}/*/out", zenoh.run);
                return Ok(());
            }
            let comparison = match replace {
                Some(role) => {
                    let role = match role.as_str() {
                        "plant" => Role::Plant,
                        "observer" => Role::Observer,
                        _ => Role::Controller,
                    };
                    let gains_json = gains
                        .map(|p| {
                            std::fs::read_to_string(&p)
                                .map_err(|source| OrchestratorError::Input { path: p, source })
                        })
                        .transpose()?;
                    let replacement = replay::Replacement {
                        role,
                        program: program
                            .unwrap_or_else(|| distributed::default_bin_dir().join(role.name())),
                        gains_json,
                        timeout: zenoh.timeout,
                    };
                    println!(
                        "{}: {} live against the recorded {}",
                        recording.display(),
                        role.name(),
                        Role::PARTICIPANTS
                            .iter()
                            .filter(|r| **r != role)
                            .map(|r| r.name())
                            .collect::<Vec<_>>()
                            .join(" and ")
                    );
                    replay::replace(&rec, &replacement)?
                }
                None => {
                    println!(
                        "{}: re-running the recorded scenario ({})",
                        recording.display(),
                        if in_process {
                            "in-process"
                        } else {
                            rec.mode.as_deref().unwrap_or("distributed")
                        }
                    );
                    let source = if resolved_design {
                        DesignSource::Resolved
                    } else {
                        DesignSource::Recorded
                    };
                    let (comparison, check) =
                        replay::rerun(&rec, in_process, None, record.as_deref(), source)?;
                    print!("{}", check.to_text());
                    if !check.within_tolerance() {
                        print!("{}", comparison.to_text());
                        return Err(OrchestratorError::Resolve {
                            path: recording,
                            summary: check.to_text().trim().to_string(),
                        });
                    }
                    comparison
                }
            };
            print!("{}", comparison.to_text());
            match comparison.first {
                None => Ok(()),
                Some(d) => Err(OrchestratorError::Differs {
                    path: recording,
                    topic: d.topic,
                    step: d.step,
                }),
            }
        }
        Command::Resume {
            recording,
            from_step,
            in_process,
            record,
            csv,
            resolved_design,
            quiet,
        } => {
            let rec = Recording::open(&recording)?;
            let options = orchestrator::resume::ResumeOptions {
                from_step,
                in_process,
                record,
                csv,
                design: if resolved_design {
                    DesignSource::Resolved
                } else {
                    DesignSource::Recorded
                },
            };
            let resumed = orchestrator::resume::resume(&rec, &options)?;
            if !quiet {
                print!("{}: {}", recording.display(), resumed.to_text());
            }
            Ok(())
        }
        Command::Compare { scenarios, json } => {
            let paths: Vec<&Path> = scenarios.iter().map(PathBuf::as_path).collect();
            let rows = orchestrator::compare::compare(&paths)?;
            print!("{}", orchestrator::compare::table(&rows));
            write_json(json.as_deref(), &rows)?;
            Ok(())
        }
        Command::Validate { case } => {
            print!("{}", orchestrator::validate::run(&case)?);
            Ok(())
        }
        Command::Export { recording, csv } => {
            let rec = Recording::open(&recording)?;
            let samples = rec.samples()?;
            let mut writer = orchestrator::csv::CsvWriter::create(&csv)?;
            for s in &samples {
                writer.write(s)?;
            }
            writer.finish()?;
            println!("{}: {} rows", csv.display(), samples.len());
            Ok(())
        }
        Command::Inspect { recording } => {
            print!("{}", orchestrator::record::inspect(&recording)?);
            Ok(())
        }
        Command::Schema { out } => std::fs::write(&out, protocol::wire::DESCRIPTOR_SET)
            .map_err(|source| OrchestratorError::Output { path: out, source }),
        Command::Certs {
            dir,
            roles,
            hosts,
            installed_at,
            days,
            force,
        } => {
            let options = orchestrator::certs::Options {
                dir,
                roles,
                hosts,
                installed_at,
                days,
                force,
            };
            for path in orchestrator::certs::generate(&options)? {
                println!("{}", path.display());
            }
            Ok(())
        }
        Command::RingNode {
            index,
            nodes,
            rounds,
            warmup,
            zenoh,
        } => runtime::ring::node(&zenoh, index, nodes, warmup, rounds)
            .map_err(OrchestratorError::Runtime),
    }
}
