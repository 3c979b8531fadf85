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

use protocol::signals::Readings;
use protocol::wire::{self, keys, pb, Instantiation, Rejection, Role, PROTOCOL_VERSION};
use protocol::Scenario;
use runtime::{Link, RuntimeError, ZenohArgs};

use crate::csv::CsvWriter;
use crate::engine::{Gains, Sample};
use crate::record::Recorder;
use crate::resume::Plan;
use crate::summary::{Summary, SummaryBuilder};
use crate::{OrchestratorError, Prepared};

/// How to reach the participants.
#[derive(Debug, Clone)]
pub enum Participants {
    /// Start them as child processes on loopback; binaries are looked up in `bin_dir`.
    Local {
        bin_dir: PathBuf,
        timeout: f64,
        /// Per-step timeout once stepping, s.
        step_timeout: f64,
        /// Zenoh's queued transport instead of the low-latency one.
        queued: bool,
        /// Fault injection for tests: extra arguments for one participant
        /// (`--kill-self-at-step K`, `--stall-at-step K:S`).
        fault: Option<(Role, Vec<String>)>,
    },
    /// Attach to participants started elsewhere, through these Zenoh settings.
    Remote(ZenohArgs),
    /// Ask running participant services (`plant serve` …) for an instance each; the run id in
    /// the settings must be unique to this run.
    Services(ZenohArgs),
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
                if zenoh.queued {
                    args.push("--queued-transport".into());
                }
                if let Some((_, extra)) = fault.filter(|(r, _)| r == role) {
                    args.extend(extra.iter().cloned());
                }
                (*role, bin_dir.join(role.name()), args)
            })
            .collect();
        Children::spawn(specs, link)
    }

    /// Starts processes `(role, program, args)`, each watched for an early exit.
    pub(crate) fn spawn(
        specs: Vec<(Role, PathBuf, Vec<String>)>,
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
            let mut child = Command::new(&program)
                .args(&args)
                .stdin(Stdio::null())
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
    mut recorder: Option<&mut Recorder>,
    mut progress: impl FnMut(u64),
) -> Result<DistributedRun, OrchestratorError> {
    let scenario = &prepared.scenario;
    let gains = prepared.gains;
    let mut writer = csv.map(CsvWriter::create).transpose()?;

    // The orchestrator's session is up (and its port bound) before any child starts.
    let services = matches!(participants, Participants::Services(_));
    let (args, local) = match participants {
        Participants::Remote(args) | Participants::Services(args) => (args.clone(), None),
        Participants::Local {
            bin_dir,
            timeout,
            step_timeout,
            queued,
            fault,
        } => {
            let run = format!("local-{}-{}", std::process::id(), unique_suffix());
            let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
            let args = ZenohArgs {
                run,
                listen: vec![endpoint.clone()],
                timeout: *timeout,
                step_timeout: *step_timeout,
                queued: *queued || crate::resume::needs_fragmentation(plan, scenario),
                ..ZenohArgs::default()
            };
            (args, Some((bin_dir.clone(), endpoint, fault.clone())))
        }
    };
    let mut link = Link::open(&args, Role::Orchestrator).map_err(OrchestratorError::Runtime)?;
    let children = match &local {
        Some((bin_dir, endpoint, fault)) => Some(Children::participants(
            bin_dir,
            &args.run,
            endpoint,
            &args,
            fault.as_ref(),
            &link,
        )?),
        None => None,
    };
    let run_id = link.run_id().to_string();
    let result = drive(
        &mut link,
        &run_id,
        prepared,
        &gains,
        plan,
        &args,
        !services,
        &mut writer,
        &mut recorder,
        &mut progress,
    );
    match result {
        Ok((summary, hosts, stepping_seconds)) => {
            // Normal end: participants leave on TERMINATE.
            let _ = link.control(pb::control::Command::Terminate, "");
            if let Some(children) = children {
                for (role, code) in children.finish(Duration::from_secs(10)) {
                    if code != Some(0) {
                        tracing::warn!("{} exited with {code:?} after the run", role.name());
                    }
                }
            }
            link.close();
            if let Some(w) = writer {
                w.finish()?;
            }
            Ok(DistributedRun {
                summary,
                hosts,
                run_id,
                stepping_seconds,
            })
        }
        Err(e) => {
            // A failure seen before the step loop (during the handshake) is one at step 0.
            let e = during_step(e, 0);
            let _ = link.control(pb::control::Command::Terminate, &e.to_string());
            drop(children);
            link.close_within(Duration::from_millis(250));
            Err(OrchestratorError::Runtime(e))
        }
    }
}

pub(crate) fn unique_suffix() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0)
}

/// Steps of outputs the orchestrator takes per wake-up.
const BULK_STEPS: usize = 64;

/// How long to wait for an answer before repeating a handshake message.
const RETRY: Duration = Duration::from_millis(500);

type Rows<'a> = &'a mut Option<CsvWriter>;

/// What a driven run returns: its summary, the participants' hosts, and the seconds spent stepping.
type Driven = (Summary, Vec<(Role, String)>, f64);

// Ten parameters: the run's context is not one type yet (issue 14 folds the output sinks).
#[allow(clippy::too_many_arguments)]
fn drive(
    link: &mut Link,
    run: &str,
    prepared: &Prepared,
    gains: &Gains,
    plan: &Plan,
    args: &ZenohArgs,
    wait_alive: bool,
    writer: Rows<'_>,
    recorder: &mut Option<&mut Recorder>,
    progress: &mut impl FnMut(u64),
) -> Result<Driven, RuntimeError> {
    let scenario = &prepared.scenario;
    let timeout = args.timeout();
    // Subscriptions first: outputs, readiness, liveliness.
    let outputs: Vec<String> = Role::PARTICIPANTS
        .iter()
        .map(|r| keys::output(run, *r))
        .collect();
    // The orchestrator is off the critical path: it takes the outputs in batches.
    let (start, every) = (plan.start_step(), plan.checkpoint_every);
    link.subscribe_bulk(&outputs, 3 * BULK_STEPS, 3 * (scenario.steps() + 1 - start))?;
    if every != 0 {
        for role in Role::PARTICIPANTS {
            link.subscribe(&keys::checkpoint(run, role))?;
        }
    }
    link.subscribe(&keys::ready_any(run))?;
    link.watch_liveliness(&keys::alive_any(run))?;
    link.watch_liveliness(&keys::subscribed_any(run))?;
    // Everything on the run's keys that is not the run's own traffic, counted for the summary.
    let audit = link.audit(&format!("pac/{run}/**"))?;
    // The session that holds each role: the first to claim it. Started or attached
    // participants are waited for; services start an instance per run when the first
    // (unaddressed) Instantiate arrives, so for them the Instantiate loop below is the wait.
    let mut holders: [Option<String>; 3] = Default::default();
    if wait_alive {
        link.wait_claims(&Role::PARTICIPANTS, timeout)?;
    }

    // Instantiate: the design is solved once, here.
    // Each participant's own (a resumed run sends each its state); recorded without states.
    let base = instantiation(run, scenario, gains);
    let messages = plan.messages(&base);
    let message = wire::encode(&plan.recorded(&base).to_message());
    record(recorder, "/instantiate", start, &message)?;
    link.declare_token(&keys::subscribed(run, Role::Orchestrator))?;
    // Instantiate until every participant answered; a lost message is simply sent again. Each
    // goes to the role's holder by session id: a second claimant learns the role is taken.
    let mut hosts = Vec::new();
    let mut waiting: Vec<Role> = Role::PARTICIPANTS.to_vec();
    let deadline = std::time::Instant::now() + timeout;
    while !waiting.is_empty() {
        if std::time::Instant::now() >= deadline {
            let names: Vec<&str> = waiting.iter().map(|r| r.name()).collect();
            return Err(RuntimeError::Timeout {
                what: format!("Ready from {}", names.join(", ")),
                seconds: timeout.as_secs_f64(),
            });
        }
        for role in &waiting {
            let holder = &mut holders[participant_index(*role)];
            if holder.is_none() {
                *holder = link.claims(*role).into_iter().next();
                if let Some(key) = holder.as_ref() {
                    link.guard(std::slice::from_ref(key));
                }
            }
            match holder.as_deref().and_then(keys::session_in_alive) {
                Some(id) => {
                    let id = id.to_string();
                    let m = messages[participant_index(*role)].clone();
                    link.put_to(&keys::instantiate(run, *role), m, &id)?
                }
                None => link.put(
                    &keys::instantiate(run, *role),
                    messages[participant_index(*role)].clone(),
                )?,
            }
        }
        let ready_keys: Vec<String> = waiting.iter().map(|r| keys::ready(run, *r)).collect();
        // A participant that refuses answers Ready with the reason and exits: its liveliness
        // may vanish before the answer is read. Read the answers first; they say why.
        let mut lost = None;
        match link.wait_any(&ready_keys, RETRY) {
            Ok(_) => {}
            Err(e @ (RuntimeError::Lost { .. } | RuntimeError::Failure { .. })) => {
                link.drain_for(FAILURE_GRACE);
                lost = Some(e);
            }
            Err(e) => return Err(e),
        }
        for role in waiting.clone() {
            let bytes = match lost {
                Some(_) => link.take_pending(&keys::ready(run, role)),
                None => link.try_next(&keys::ready(run, role))?,
            };
            let Some(bytes) = bytes else {
                continue;
            };
            record(recorder, "/ready", start, &bytes)?;
            let ready: pb::Ready = wire::decode(&bytes)?;
            if ready.protocol_version != PROTOCOL_VERSION {
                return Err(RuntimeError::Version {
                    role: role.name(),
                    us: "orchestrator",
                    theirs: ready.protocol_version,
                    ours: PROTOCOL_VERSION,
                });
            }
            if !ready.error.is_empty() {
                return Err(RuntimeError::Refused {
                    role: role.name(),
                    reason: ready.error,
                });
            }
            hosts.push((role, ready.host));
            waiting.retain(|r| *r != role);
        }
        if let Some(e) = lost {
            return Err(e);
        }
    }
    hosts.sort_by_key(|(r, _)| *r as i32);
    let holders: Vec<String> = holders.into_iter().flatten().collect();
    link.guard(&holders);
    let mut refused = Vec::new();
    refuse_claimants(link, run, &holders, &message, &mut refused)?;
    // Start until the plant shows it started.
    link.watch_liveliness(&keys::started(run))?;
    let started = std::time::Instant::now();
    let deadline = started + timeout;
    record(
        recorder,
        "/control",
        start,
        &wire::encode(&pb::Control {
            command: pb::control::Command::Start as i32,
            reason: String::new(),
        }),
    )?;
    loop {
        link.control(pb::control::Command::Start, "")?;
        match link.wait_tokens(&[keys::started(run)], "the plant's start", RETRY) {
            Ok(()) => break,
            Err(RuntimeError::Timeout { .. }) => {}
            Err(e) => return Err(e),
        }
        if std::time::Instant::now() >= deadline {
            return Err(RuntimeError::Timeout {
                what: "the plant's first output after start".into(),
                seconds: timeout.as_secs_f64(),
            });
        }
    }
    link.start_stepping();
    let mut summary = SummaryBuilder::new(scenario)
        .with_design_bounds(gains.polytope.k_min, gains.polytope.k_max);
    let (n, h) = (scenario.steps(), scenario.simulation.step);
    // A participant's failure: reported once every step that fully arrived is recorded.
    let mut failed: Option<RuntimeError> = None;
    let mut last_complete = std::time::Instant::now();
    for k in start..=n {
        let (p, p_bytes) = fetch(
            link,
            &outputs[0],
            "the plant's outputs",
            k,
            &mut failed,
            |m: &pb::PlantOutput| m.step,
        )
        .map_err(|e| noticed(e, last_complete))?;
        let (o, o_bytes) = fetch(
            link,
            &outputs[1],
            "the observer's outputs",
            k,
            &mut failed,
            |m: &pb::ObserverOutput| m.step,
        )
        .map_err(|e| noticed(e, last_complete))?;
        let (c, c_bytes) = fetch(
            link,
            &outputs[2],
            "the controller's outputs",
            k,
            &mut failed,
            |m: &pb::ControllerOutput| m.step,
        )
        .map_err(|e| noticed(e, last_complete))?;
        record(recorder, "/plant/out", k, &p_bytes)?;
        record(recorder, "/observer/out", k, &o_bytes)?;
        record(recorder, "/controller/out", k, &c_bytes)?;
        if wire::is_checkpoint(every, k, n) {
            crate::resume::record_checkpoints(link, run, k, recorder)
                .map_err(|e| during_step(e, k))?;
        }
        let sample = Sample {
            step: k,
            t: protocol::signals::time_of_step(0.0, h, k),
            s: p.position,
            k: p.stiffness,
            y: p.force,
            u: c.actuation,
            z: four(&p.state, "PlantOutput.state")?,
            zhat: four(&o.estimate, "ObserverOutput.estimate")?,
            w: c.integral,
            readings: Readings::from_slice(&p.measurement).ok_or_else(|| {
                RuntimeError::Wire(wire::WireError::Invalid {
                    message: "PlantOutput",
                    reason: format!("{} measurements at step {k}", p.measurement.len()),
                })
            })?,
            actuator_force: p.actuator_force,
        };
        if let Some(r) = recorder.as_mut() {
            r.scene(&sample)
                .map_err(|e| RuntimeError::Output(e.to_string()))?;
        }
        summary.add(&sample);
        if let Some(w) = writer.as_mut() {
            w.write(&sample)
                .map_err(|e| RuntimeError::Output(e.to_string()))?;
        }
        if k % 1024 == 0 {
            progress(k);
        }
        if failed.is_none() {
            refuse_claimants(link, run, &holders, &message, &mut refused)?;
            last_complete = std::time::Instant::now();
        }
    }
    let mut summary = summary.finish();
    let mut ignored = link.rejected();
    // Envelope and tag rejections come from the audit (all keys); decoding ones from the step
    // loop.
    for why in [
        Rejection::NoEnvelope,
        Rejection::OtherVersion,
        Rejection::OtherRun,
        Rejection::Unauthenticated,
    ] {
        ignored[why.index()] = audit[why.index()].load(std::sync::atomic::Ordering::Relaxed);
    }
    summary.ignored_messages = ignored;
    summary.refused_participants = refused;
    Ok((summary, hosts, started.elapsed().as_secs_f64()))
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
        observer_substeps: gains.observer_substeps,
        checkpoint_every: 0,
        resume: None,
    }
}

fn record(
    recorder: &mut Option<&mut Recorder>,
    topic: &str,
    step: u64,
    bytes: &[u8],
) -> Result<(), RuntimeError> {
    match recorder.as_mut() {
        Some(r) => r
            .message(topic, step, bytes)
            .map_err(|e| RuntimeError::Output(e.to_string())),
        None => Ok(()),
    }
}

/// How long the orchestrator still collects in-flight outputs after a participant failed.
const FAILURE_GRACE: Duration = Duration::from_millis(300);

/// The step-k output on `key`, decoded, and its bytes; a message that does not decode or is of
/// another step is counted and skipped. After a failure only what already arrived is taken;
/// the failure is returned at the first step that is missing.
fn fetch<M: prost::Message + Default>(
    link: &mut Link,
    key: &str,
    what: &str,
    k: u64,
    failed: &mut Option<RuntimeError>,
    step_of: impl Fn(&M) -> u64,
) -> Result<(M, Vec<u8>), RuntimeError> {
    loop {
        let bytes = if failed.is_none() {
            match next_in_bulk(link, key, what) {
                Ok(bytes) => Some(bytes),
                Err(e @ (RuntimeError::Lost { .. } | RuntimeError::Failure { .. })) => {
                    // The survivors' outputs of the last steps may still be on the wire.
                    link.drain_for(FAILURE_GRACE);
                    *failed = Some(e);
                    None
                }
                Err(RuntimeError::Timeout { seconds, .. }) => {
                    return Err(RuntimeError::StepTimeout {
                        what: what.to_string(),
                        step: k,
                        seconds,
                    })
                }
                Err(e) => return Err(during_step(e, k)),
            }
        } else {
            None
        };
        let bytes = match bytes.or_else(|| link.take_pending(key)) {
            Some(bytes) => bytes,
            None => {
                return Err(during_step(
                    failed
                        .take()
                        .unwrap_or(RuntimeError::Zenoh(format!("no message on {key}"))),
                    k,
                ))
            }
        };
        if let Some(m) = link.accept_step(&bytes, k, &step_of) {
            return Ok((m, bytes));
        }
    }
}

/// How often a waiting orchestrator takes the unfinished batches of its bulk subscriptions.
const BULK_FLUSH: Duration = Duration::from_millis(50);

/// The next message on a bulk-subscribed `key`: when a participant is slow, the batch it
/// would complete is taken unfinished, so the step timeout counts from its last message.
fn next_in_bulk(link: &mut Link, key: &str, what: &str) -> Result<Vec<u8>, RuntimeError> {
    let timeout = link.wait_timeout();
    let deadline = std::time::Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if let Some(bytes) = link.next_within(key, left.min(BULK_FLUSH))? {
            return Ok(bytes);
        }
        link.flush_bulk();
        if let Some(bytes) = link.take_pending(key) {
            return Ok(bytes);
        }
        if left.is_zero() {
            return Err(RuntimeError::Timeout {
                what: what.to_string(),
                seconds: timeout.as_secs_f64(),
            });
        }
    }
}

/// Sessions that claim a role already held are sent the holder's Instantiate (addressed to
/// the holder): they learn that the role is taken and leave. Each is named in the summary.
fn refuse_claimants(
    link: &mut Link,
    run: &str,
    holders: &[String],
    message: &[u8],
    refused: &mut Vec<String>,
) -> Result<(), RuntimeError> {
    for key in link.take_fresh_tokens() {
        let (Some(role), Some(id)) = (keys::role_in(&key), keys::session_in_alive(&key)) else {
            continue;
        };
        if holders.contains(&key) || !Role::PARTICIPANTS.contains(&role) {
            continue;
        }
        let Some(holder) = holders
            .iter()
            .find(|h| keys::role_in(h) == Some(role))
            .and_then(|h| keys::session_in_alive(h))
        else {
            continue;
        };
        tracing::warn!(
            "refused a second {} (session {id}): the role is held by session {holder}",
            role.name()
        );
        refused.push(format!("{} (session {id})", role.name()));
        let holder = holder.to_string();
        link.put_to(&keys::instantiate(run, role), message.to_vec(), &holder)?;
    }
    Ok(())
}

/// Says how long after the last complete step a participant's loss was noticed: the
/// detection time users (and docs/RELIABILITY.md) quote.
fn noticed(e: RuntimeError, last_complete: std::time::Instant) -> RuntimeError {
    match e {
        RuntimeError::Failure {
            role,
            step,
            message,
        } => RuntimeError::Failure {
            role,
            step,
            message: format!(
                "{message} (noticed {:.3} s after the last complete step)",
                last_complete.elapsed().as_secs_f64()
            ),
        },
        other => other,
    }
}

fn participant_index(role: Role) -> usize {
    Role::PARTICIPANTS
        .iter()
        .position(|r| *r == role)
        .unwrap_or(0)
}

/// Marks a failure whose step the reporter did not know (a child's exit seen by its watcher).
pub(crate) const UNKNOWN_STEP: u64 = u64::MAX;

/// A participant lost or failed while the orchestrator waited for step k: name the step.
fn during_step(e: RuntimeError, k: u64) -> RuntimeError {
    match e {
        RuntimeError::Lost { role } => RuntimeError::Failure {
            role,
            step: k,
            message: "left the run (its session closed: killed, crashed or cut off)".into(),
        },
        RuntimeError::Failure {
            role,
            step: UNKNOWN_STEP,
            message,
        } => RuntimeError::Failure {
            role,
            step: k,
            message,
        },
        other => other,
    }
}

fn four(v: &[f64], what: &'static str) -> Result<[f64; 4], RuntimeError> {
    v.try_into().map_err(|_| {
        RuntimeError::Wire(wire::WireError::Invalid {
            message: what,
            reason: format!("{} values, expected 4", v.len()),
        })
    })
}
