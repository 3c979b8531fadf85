//! The distributed run: plant, observer and controller as separate processes over Zenoh.
//!
//! The orchestrator starts the participants (or, with `--remote`, attaches to running ones),
//! waits for their liveliness, instantiates them with the scenario and the design, starts the
//! run and then only listens: each participant waits for the data of step k it needs (the data
//! carries the step), so the orchestrator is off the critical path. It assembles the rows from
//! the three output streams, which gives the same samples, summary and CSV as the in-process
//! engine, bit for bit.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use protocol::wire::{pb, Instantiation, Role};
use protocol::Scenario;
use runtime::{Link, ZenohArgs};

use crate::engine::Gains;
use crate::plan::Plan;
use crate::recording::Recorder;
use crate::sink::RowSink;
use crate::summary::Summary;
use crate::{OrchestratorError, Prepared};

mod drive;

use drive::{during_step, RunSpec, UNKNOWN_STEP};

/// How to reach the participants.
#[derive(Debug, Clone)]
pub enum Participants {
    /// Start them as child processes on loopback; binaries are looked up in `bin_dir`.
    Local {
        bin_dir: PathBuf,
        timeout: f64,
        /// Per-step timeout once stepping, s.
        step_timeout: f64,
        /// Zenoh's low-latency transport instead of the queued one.
        low_latency: bool,
        /// Fault injection for tests: extra arguments for one participant
        /// (`--kill-self-at-step K`, `--stall-at-step K:S`).
        fault: Option<(Role, Vec<String>)>,
        /// The CPU all three run on (`runtime::affinity`), or None: wherever the system puts them.
        cpu: Option<usize>,
    },
    /// Attach to participants started elsewhere, through these Zenoh settings.
    Remote(ZenohArgs),
    /// Ask running participant services (`plant serve` …) for an instance each; the run id in
    /// the settings must be unique to this run. With sessions, the run goes over them (a
    /// sweep's runs share them: `runtime::Link::on_session`); without, over one of its own.
    Services(ZenohArgs, Option<SweepSessions>),
}

impl Participants {
    /// Local child processes with the participants' own defaults (`ZenohArgs::default()`'s
    /// timeouts, the queued transport, no fault), on `cpu`.
    pub fn local(cpu: Option<usize>) -> Participants {
        let defaults = ZenohArgs::default();
        Participants::Local {
            bin_dir: default_bin_dir(),
            timeout: defaults.timeout,
            step_timeout: defaults.step_timeout,
            low_latency: defaults.low_latency,
            fault: None,
            cpu,
        }
    }
}

/// The sessions a sweep's run goes over: the sweep's, which reaches the services, and its
/// job's rendezvous if it has one (a session that listens at the Instantiate's `rendezvous`
/// and that only the job's runs join: `sweep::job_rendezvous`).
#[derive(Debug, Clone)]
pub struct SweepSessions {
    pub services: runtime::Session,
    pub rendezvous: Option<runtime::Session>,
}

/// Outcome of a distributed run.
#[derive(Debug, Clone)]
pub struct DistributedRun {
    pub summary: Summary,
    /// Host of each participant, from its Ready message.
    pub hosts: Vec<(Role, String)>,
    pub run_id: String,
    /// Wall time from START to the last step, s.
    pub stepping_seconds: f64,
}

/// The directory of the running executable (where cargo puts the sibling binaries).
pub fn default_bin_dir() -> PathBuf {
    std::env::var_os("PAC_BIN_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::current_exe()
                .ok()
                .and_then(|p| p.parent().map(Path::to_path_buf))
        })
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Child participants. A watcher thread per child reports an early exit into the link (so a
/// participant that dies is noticed at once, not at a timeout); children still running when the
/// run ends early are killed.
pub(crate) struct Children {
    pids: Vec<(Role, u32)>,
    exits: mpsc::Receiver<(Role, Option<i32>)>,
    finished: Arc<AtomicBool>,
    watchers: Vec<std::thread::JoinHandle<()>>,
}

impl Children {
    /// Starts the three participants of a local run.
    fn participants(
        bin_dir: &Path,
        run: &str,
        connect: &str,
        zenoh: &ZenohArgs,
        fault: Option<&(Role, Vec<String>)>,
        cpu: Option<usize>,
        link: &Link,
    ) -> Result<Children, OrchestratorError> {
        let specs = Role::PARTICIPANTS
            .iter()
            .map(|role| {
                let mut args: Vec<String> = [
                    "--run",
                    run,
                    "--connect",
                    connect,
                    // Port 0: the system picks a free port, announced to the peers by gossip.
                    "--listen",
                    "tcp/127.0.0.1:0",
                    "--timeout",
                    &zenoh.timeout.to_string(),
                    "--step-timeout",
                    &zenoh.step_timeout.to_string(),
                ]
                .iter()
                .map(|s| s.to_string())
                .collect();
                if zenoh.low_latency {
                    args.push("--low-latency-transport".into());
                }
                if let Some((_, extra)) = fault.filter(|(r, _)| r == role) {
                    args.extend(extra.iter().cloned());
                }
                (*role, bin_dir.join(role.name()), args)
            })
            .collect();
        Children::spawn(specs, cpu, link)
    }

    /// Starts processes `(role, program, args)`, each watched for an early exit; with `cpu`,
    /// all of them on that CPU.
    pub(crate) fn spawn(
        specs: Vec<(Role, PathBuf, Vec<String>)>,
        cpu: Option<usize>,
        link: &Link,
    ) -> Result<Children, OrchestratorError> {
        let (tx, exits) = mpsc::channel();
        let finished = Arc::new(AtomicBool::new(false));
        let mut children = Children {
            pids: Vec::new(),
            exits,
            finished: finished.clone(),
            watchers: Vec::new(),
        };
        for (role, program, args) in specs {
            let mut command = Command::new(&program);
            command.args(&args).stdin(Stdio::null());
            if let Some(cpu) = cpu {
                runtime::affinity::pin_command(&mut command, cpu, true);
            }
            let mut child = command
                .spawn()
                .map_err(|source| OrchestratorError::Spawn { program, source })?;
            children.pids.push((role, child.id()));
            let (tx, finished) = (tx.clone(), finished.clone());
            let reporter = link.failure_reporter(role);
            children.watchers.push(std::thread::spawn(move || {
                let code = child.wait().ok().and_then(|s| s.code());
                if !finished.load(Ordering::SeqCst) {
                    let how = code.map_or("was killed".to_string(), |c| format!("exited with {c}"));
                    // The step is not known here; the orchestrator's step loop fills it in.
                    reporter.report(UNKNOWN_STEP, &format!("the process {how} during the run"));
                }
                let _ = tx.send((role, code));
            }));
        }
        Ok(children)
    }

    /// After a normal end: waits (bounded) for every child to exit; stragglers are killed.
    pub(crate) fn finish(mut self, timeout: Duration) -> Vec<(Role, Option<i32>)> {
        self.finished.store(true, Ordering::SeqCst);
        let deadline = std::time::Instant::now() + timeout;
        let mut codes = Vec::new();
        while codes.len() < self.pids.len() {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.exits.recv_timeout(left) {
                Ok(exit) => codes.push(exit),
                Err(_) => break,
            }
        }
        self.kill_all();
        codes
    }

    /// After a failed run: gives the participant that failed up to `grace` to exit on its own,
    /// then kills every child. A participant that fails closes its session first and prints
    /// its error after, so without the wait its last words would die with it.
    pub(crate) fn abort(mut self, failed: Option<Role>, grace: Duration) {
        self.finished.store(true, Ordering::SeqCst);
        if let Some(failed) = failed {
            let deadline = std::time::Instant::now() + grace;
            loop {
                let left = deadline.saturating_duration_since(std::time::Instant::now());
                match self.exits.recv_timeout(left) {
                    Ok((role, _)) if role == failed => break,
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
        }
        self.kill_all();
    }

    fn kill_all(&mut self) {
        self.finished.store(true, Ordering::SeqCst);
        for (_, pid) in &self.pids {
            // SAFETY: kill(2) on a pid we spawned. If it already exited and was reaped the
            // signal finds nobody (ESRCH); pids are not reused while our watcher holds the child.
            unsafe {
                libc::kill(*pid as libc::pid_t, libc::SIGKILL);
            }
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.kill_all();
        for w in self.watchers.drain(..) {
            let _ = w.join();
        }
    }
}

pub(crate) fn free_port() -> Result<u16, OrchestratorError> {
    let error = |source| OrchestratorError::Output {
        path: PathBuf::from("tcp/127.0.0.1:0"),
        source,
    };
    let listener = TcpListener::bind("127.0.0.1:0").map_err(error)?;
    listener.local_addr().map(|a| a.port()).map_err(error)
}

/// Runs a prepared scenario distributed over Zenoh.
pub fn run(
    prepared: &Prepared,
    participants: &Participants,
    csv: Option<&Path>,
    recorder: Option<&mut Recorder>,
    progress: impl FnMut(u64),
) -> Result<DistributedRun, OrchestratorError> {
    run_planned(
        prepared,
        participants,
        &Plan::default(),
        csv,
        recorder,
        progress,
    )
}

/// Runs a prepared scenario distributed over Zenoh, checkpointing or resumed as `plan` says.
pub fn run_planned(
    prepared: &Prepared,
    participants: &Participants,
    plan: &Plan,
    csv: Option<&Path>,
    recorder: Option<&mut Recorder>,
    progress: impl FnMut(u64),
) -> Result<DistributedRun, OrchestratorError> {
    let scenario = &prepared.scenario;
    let gains = prepared.gains;
    let mut sink =
        RowSink::new(scenario, &gains, csv, recorder, progress)?.keeping(plan.keep_rows.clone());

    // The orchestrator's session is up (and its port bound) before any child starts.
    let services = matches!(participants, Participants::Services(..));
    let (args, local) = match participants {
        Participants::Remote(args) | Participants::Services(args, _) => (args.clone(), None),
        Participants::Local {
            bin_dir,
            timeout,
            step_timeout,
            low_latency,
            fault,
            cpu,
        } => {
            let run = format!("local-{}-{}", std::process::id(), unique_suffix());
            let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
            let args = ZenohArgs {
                run,
                listen: vec![endpoint.clone()],
                timeout: *timeout,
                step_timeout: *step_timeout,
                low_latency: *low_latency && !crate::plan::needs_fragmentation(plan, scenario),
                ..ZenohArgs::default()
            };
            (args, Some((bin_dir.clone(), endpoint, fault.clone(), *cpu)))
        }
    };
    let opening = std::time::Instant::now();
    let mut link = match participants {
        Participants::Services(_, Some(sessions)) => match &sessions.rendezvous {
            Some(job) => Link::on_session(job, &args, Role::Orchestrator).map(|mut link| {
                link.reach_services_on(&sessions.services);
                link
            }),
            None => Link::on_session(&sessions.services, &args, Role::Orchestrator),
        },
        _ => Link::open(&args, Role::Orchestrator),
    }
    .map_err(OrchestratorError::Runtime)?;
    tracing::debug!("run {}: session open in {:?}", args.run, opening.elapsed());
    let children = match &local {
        Some((bin_dir, endpoint, fault, cpu)) => Some(Children::participants(
            bin_dir,
            &args.run,
            endpoint,
            &args,
            fault.as_ref(),
            *cpu,
            &link,
        )?),
        None => None,
    };
    let run_id = link.run_id().to_string();
    let spec = RunSpec {
        run: &run_id,
        prepared,
        gains: &gains,
        plan,
    };
    let result = drive::drive(&mut link, &spec, &args, !services, &mut sink);
    match result {
        Ok(driven) => {
            // Normal end: participants leave on TERMINATE.
            let _ = link.control(pb::control::Command::Terminate, "");
            if let Some(children) = children {
                for (role, code) in children.finish(Duration::from_secs(10)) {
                    if code != Some(0) {
                        tracing::warn!("{} exited with {code:?} after the run", role.name());
                    }
                }
            }
            let closing = std::time::Instant::now();
            link.close();
            tracing::debug!("run {}: session closed in {:?}", run_id, closing.elapsed());
            let mut summary = sink.finish()?;
            summary.ignored_messages = driven.ignored;
            summary.refused_participants = driven.refused;
            Ok(DistributedRun {
                summary,
                hosts: driven.hosts,
                run_id,
                stepping_seconds: driven.stepping_seconds,
            })
        }
        Err(e) => {
            // A failure seen before the step loop (during the handshake) is one at step 0.
            let e = during_step(e, 0);
            let _ = link.control(pb::control::Command::Terminate, &e.to_string());
            if let Some(children) = children {
                children.abort(failed_role(&e), LAST_WORDS);
            }
            link.close_within(Duration::from_millis(250));
            Err(match e {
                runtime::RuntimeError::Interrupted { step } => {
                    OrchestratorError::Interrupted { step }
                }
                e => OrchestratorError::Runtime(e),
            })
        }
    }
}

/// How long a failed local participant may take to exit on its own: closing its session
/// takes 6–12 ms here, printing its error less.
const LAST_WORDS: Duration = Duration::from_millis(500);

/// The participant a run's error names as the one that failed or refused.
fn failed_role(e: &runtime::RuntimeError) -> Option<Role> {
    match e {
        runtime::RuntimeError::Failure { role, .. }
        | runtime::RuntimeError::Refused { role, .. } => Some(*role),
        _ => None,
    }
}

pub(crate) fn unique_suffix() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0)
}

/// What every participant of run `run` is instantiated with.
pub(crate) fn instantiation(run: &str, scenario: &Scenario, gains: &Gains) -> Instantiation {
    Instantiation {
        run_id: run.to_string(),
        scenario: scenario.clone(),
        k_min: gains.polytope.k_min,
        k_max: gains.polytope.k_max,
        controller: gains.controller,
        observer: gains.observer,
        observer_integration: gains.observer_integration,
        checkpoint_every: 0,
        resume: None,
        loop_slot: 0,
        rendezvous: Vec::new(),
    }
}
