//! The orchestrator's side of a distributed run, phase by phase: subscribe, instantiate every
//! participant until it is Ready, start, then collect each step's three outputs into the rows,
//! the recording and the summary. The participants step on their own; the orchestrator only
//! listens once started.

use std::time::{Duration, Instant};

use protocol::wire::{self, keys, pb, Rejection, Role, PROTOCOL_VERSION};
use runtime::{Link, RejectCounts, RuntimeError, ZenohArgs};

use super::instantiation;
use crate::engine::{Gains, Sample};
use crate::plan::Plan;
use crate::recording::topic;
use crate::recording::Recorder;
use crate::sink::RowSink;
use crate::Prepared;

/// How long to wait for an answer before repeating a handshake message.
const RETRY: Duration = Duration::from_millis(500);

/// What a driven run returns besides its rows (in the sink): the participants' hosts, the
/// seconds spent stepping, the messages it ignored by kind, the participants it refused.
pub(super) struct Driven {
    pub hosts: Hosts,
    pub stepping_seconds: f64,
    pub ignored: [u64; Rejection::COUNT],
    pub refused: Vec<String>,
}

/// Each participant's role and the host its Ready names.
pub(super) type Hosts = Vec<(Role, String)>;

/// The run being driven: its id, scenario and design, and its checkpoint or resume plan.
pub(super) struct RunSpec<'a> {
    pub run: &'a str,
    pub prepared: &'a Prepared,
    pub gains: &'a Gains,
    pub plan: &'a Plan,
}

/// Drives run `run` from the first subscription to the last step.
pub(super) fn drive<P: FnMut(u64)>(
    link: &mut Link,
    spec: &RunSpec<'_>,
    args: &ZenohArgs,
    wait_alive: bool,
    sink: &mut RowSink<'_, P>,
) -> Result<Driven, RuntimeError> {
    let RunSpec {
        run,
        prepared,
        gains,
        plan,
    } = *spec;
    let scenario = &prepared.scenario;
    let timeout = args.timeout();
    let start = plan.start_step();
    let subscribed = subscribe(link, run, plan)?;
    if wait_alive {
        // Started or attached participants are waited for; services start an instance per run
        // when the first (unaddressed) Instantiate arrives, so for them the Instantiate loop is
        // the wait.
        link.wait_claims(&Role::PARTICIPANTS, timeout)?;
    }
    // Instantiate: the design is solved once, here. Each participant gets its own message (a
    // resumed run sends each its state); the recording holds it without states.
    let base = wire::Instantiation {
        loop_slot: args.loop_slot.map_or(0, |slot| slot.saturating_add(1)),
        rendezvous: args.rendezvous.clone(),
        ..instantiation(run, scenario, gains)
    };
    let messages = plan.messages(&base);
    let recorded = wire::encode(&plan.recorded(&base).to_message());
    record(&mut sink.recorder, topic::INSTANTIATE, start, &recorded)?;
    link.declare_token(&keys::subscribed(run, Role::Orchestrator))?;
    let began = Instant::now();
    let (hosts, holders) = instantiate(link, run, &messages, timeout, &mut sink.recorder, start)?;
    tracing::debug!(
        "run {run}: every participant Ready after {:?}",
        began.elapsed()
    );
    link.guard(&holders);
    let mut refused = Vec::new();
    refuse_claimants(link, run, &holders, &recorded, &mut refused)?;
    start_run(link, run, timeout, &mut sink.recorder, start)?;
    let started = Instant::now();
    tracing::debug!("run {run}: started after {:?}", began.elapsed());
    link.start_stepping();
    let claimants = Claimants {
        holders: &holders,
        message: &recorded,
        refused: &mut refused,
    };
    collect(link, spec, &subscribed, claimants, sink)?;
    tracing::debug!("run {run}: last step after {:?}", began.elapsed());
    Ok(Driven {
        hosts,
        stepping_seconds: started.elapsed().as_secs_f64(),
        ignored: ignored(link, &subscribed),
        refused,
    })
}

/// The run's subscriptions, all declared before anything is sent: the participants' copies of
/// their outputs (in batches: the orchestrator is off the critical path), checkpoints,
/// readiness, liveliness, and the audit of everything on the run's keys that is not its own
/// traffic. Returns the output keys in [`Role::PARTICIPANTS`] order and the audits.
fn subscribe(link: &mut Link, run: &str, plan: &Plan) -> Result<Subscribed, RuntimeError> {
    let outputs: Vec<String> = Role::PARTICIPANTS
        .iter()
        .map(|r| keys::output(run, *r))
        .collect();
    let (copy_audit, salvaging) = link.subscribe_copies(plan.start_step())?;
    if plan.checkpoint_every != 0 {
        for role in Role::PARTICIPANTS {
            link.subscribe(&keys::checkpoint(run, role))?;
        }
    }
    link.subscribe(&keys::ready_any(run))?;
    link.watch_liveliness(&keys::alive_any(run))?;
    link.watch_liveliness(&keys::subscribed_any(run))?;
    // The services: one that appears while its role waits is sent the Instantiate at once.
    link.watch_services("pac/services/**")?;
    // Every key of the run but the per-step `out` keys (a subscription there would bring
    // every step's messages back to the orchestrator): their consumers audit those.
    let audit = link.audit(&[
        format!("pac/{run}/*"),
        format!("pac/{run}/*/instantiate"),
        format!("pac/{run}/*/ready"),
        format!("pac/{run}/*/failure"),
        format!("pac/{run}/*/checkpoint"),
        format!("pac/{run}/*/copies"),
        format!("pac/{run}/*/*/*/**"),
    ])?;
    Ok(Subscribed {
        outputs,
        audit,
        copy_audit,
        salvaging,
    })
}

/// What [`subscribe`] set up.
struct Subscribed {
    outputs: Vec<String>,
    audit: RejectCounts,
    copy_audit: runtime::copies::CopyAudit,
    salvaging: runtime::copies::Salvaging,
}

/// Sends each participant its Instantiate until every one answered Ready (a lost message is
/// simply sent again), each to the role's holder by session id: the first session to claim a
/// role holds it, and a second claimant learns that the role is taken. Returns the hosts from
/// the Ready messages and the holders' liveliness keys.
fn instantiate(
    link: &mut Link,
    run: &str,
    messages: &[Vec<u8>],
    timeout: Duration,
    recorder: &mut Option<&mut Recorder>,
    start: u64,
) -> Result<(Hosts, Vec<String>), RuntimeError> {
    let mut holders: [Option<String>; 3] = Default::default();
    let mut hosts = Vec::new();
    let mut waiting: Vec<Role> = Role::PARTICIPANTS.to_vec();
    let deadline = Instant::now() + timeout;
    while !waiting.is_empty() {
        if Instant::now() >= deadline {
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
            let (key, m) = (
                keys::instantiate(run, *role),
                messages[participant_index(*role)].clone(),
            );
            match holder.as_deref().and_then(keys::session_in_alive) {
                Some(id) => {
                    let id = id.to_string();
                    link.put_to(&key, m, &id)?
                }
                None => link.put_unaddressed(&key, m)?,
            }
        }
        let unclaimed: Vec<Role> = waiting
            .iter()
            .copied()
            .filter(|r| holders[participant_index(*r)].is_none())
            .collect();
        for (role, host) in answers(link, run, &waiting, &unclaimed, recorder, start)? {
            hosts.push((role, host));
            waiting.retain(|r| *r != role);
        }
    }
    hosts.sort_by_key(|(r, _)| *r as i32);
    Ok((hosts, holders.into_iter().flatten().collect()))
}

/// The Ready answers of the `waiting` roles that arrived within one retry interval (cut short
/// when an `unclaimed` role is claimed: its Instantiate goes out again at once), each
/// recorded and checked: another protocol version or a refusal ends the run, naming the role.
fn answers(
    link: &mut Link,
    run: &str,
    waiting: &[Role],
    unclaimed: &[Role],
    recorder: &mut Option<&mut Recorder>,
    start: u64,
) -> Result<Hosts, RuntimeError> {
    let ready_keys: Vec<String> = waiting.iter().map(|r| keys::ready(run, *r)).collect();
    // A participant that refuses answers Ready with the reason and exits: its liveliness may
    // vanish before the answer is read. Read the answers first; they say why.
    let mut lost = None;
    match link.wait_any_or_claim(&ready_keys, unclaimed, RETRY) {
        Ok(_) => {}
        Err(e @ (RuntimeError::Lost { .. } | RuntimeError::Failure { .. })) => {
            link.drain_for(FAILURE_GRACE);
            lost = Some(e);
        }
        Err(e) => return Err(e),
    }
    let mut out = Vec::new();
    for &role in waiting {
        let bytes = match lost {
            Some(_) => link.take_pending(&keys::ready(run, role)),
            None => link.try_next(&keys::ready(run, role))?,
        };
        let Some(bytes) = bytes else {
            continue;
        };
        record(recorder, topic::READY, start, &bytes)?;
        let ready: pb::Ready = wire::decode(&bytes)?;
        if ready.protocol_version != PROTOCOL_VERSION {
            return Err(RuntimeError::Version {
                role,
                us: Role::Orchestrator,
                theirs: ready.protocol_version,
                ours: PROTOCOL_VERSION,
            });
        }
        if !ready.error.is_empty() {
            return Err(RuntimeError::Refused {
                role,
                reason: ready.error,
            });
        }
        out.push((role, ready.host));
    }
    match lost {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// Sends Start (recorded once) until the plant shows it started.
fn start_run(
    link: &mut Link,
    run: &str,
    timeout: Duration,
    recorder: &mut Option<&mut Recorder>,
    start: u64,
) -> Result<(), RuntimeError> {
    link.watch_liveliness(&keys::started(run))?;
    let deadline = Instant::now() + timeout;
    let command = pb::Control {
        command: pb::control::Command::Start as i32,
        reason: String::new(),
    };
    record(recorder, topic::CONTROL, start, &wire::encode(&command))?;
    loop {
        link.control(pb::control::Command::Start, "")?;
        match link.wait_tokens(&[keys::started(run)], "the plant's start", RETRY) {
            Ok(()) => return Ok(()),
            Err(RuntimeError::Timeout { .. }) => {}
            Err(e) => return Err(e),
        }
        if Instant::now() >= deadline {
            return Err(RuntimeError::Timeout {
                what: "the plant's first output after start".into(),
                seconds: timeout.as_secs_f64(),
            });
        }
    }
}

/// The holders of the roles, and the sessions refused while the run steps.
struct Claimants<'a> {
    holders: &'a [String],
    /// The recorded Instantiate, sent to a second claimant (addressed to the holder).
    message: &'a [u8],
    refused: &'a mut Vec<String>,
}

/// Takes each step's three outputs, records them, and assembles the row the engine would:
/// into the scene, the summary, the CSV and the progress.
fn collect<P: FnMut(u64)>(
    link: &mut Link,
    spec: &RunSpec<'_>,
    subscribed: &Subscribed,
    claimants: Claimants<'_>,
    sink: &mut RowSink<'_, P>,
) -> Result<(), RuntimeError> {
    let (run, scenario, plan) = (spec.run, &spec.prepared.scenario, spec.plan);
    let (n, h, every) = (
        scenario.steps(),
        scenario.simulation.step,
        plan.checkpoint_every,
    );
    // A participant's failure: reported once every step that fully arrived is recorded.
    let mut failed: Option<RuntimeError> = None;
    let mut last_complete = Instant::now();
    for k in plan.start_step()..=n {
        if plan.stopping() {
            return Err(RuntimeError::Interrupted { step: k });
        }
        let sample = step_sample(link, subscribed, k, h, &mut failed, &mut sink.recorder)
            .map_err(|e| noticed(e, last_complete))?;
        if wire::is_checkpoint(every, k, n) {
            crate::plan::record_checkpoints(link, run, k, &mut sink.recorder)
                .map_err(|e| during_step(e, k))?;
        }
        sink.row(&sample)
            .map_err(|e| RuntimeError::Output(e.to_string()))?;
        if failed.is_none() {
            refuse_claimants(
                link,
                run,
                claimants.holders,
                claimants.message,
                claimants.refused,
            )?;
            last_complete = Instant::now();
        }
    }
    Ok(())
}

/// Step k's three outputs, recorded verbatim, as the row the engine assembles.
fn step_sample(
    link: &mut Link,
    subscribed: &Subscribed,
    k: u64,
    h: f64,
    failed: &mut Option<RuntimeError>,
    recorder: &mut Option<&mut Recorder>,
) -> Result<Sample, RuntimeError> {
    let (outputs, salvaging) = (&subscribed.outputs, &subscribed.salvaging);
    let (p, p_bytes) = fetch(
        link,
        &outputs[0],
        "the plant's outputs",
        k,
        failed,
        salvaging,
        |m: &pb::PlantOutput| m.step,
    )?;
    let (o, o_bytes) = fetch(
        link,
        &outputs[1],
        "the observer's outputs",
        k,
        failed,
        salvaging,
        |m: &pb::ObserverOutput| m.step,
    )?;
    let (c, c_bytes) = fetch(
        link,
        &outputs[2],
        "the controller's outputs",
        k,
        failed,
        salvaging,
        |m: &pb::ControllerOutput| m.step,
    )?;
    record(recorder, topic::PLANT_OUT, k, &p_bytes)?;
    record(recorder, topic::OBSERVER_OUT, k, &o_bytes)?;
    record(recorder, topic::CONTROLLER_OUT, k, &c_bytes)?;
    Sample::from_messages(k, h, &p, &o, &c).map_err(RuntimeError::Wire)
}

/// The dropped messages by kind: envelope and tag rejections from the audit (it sees every
/// key but the `out` ones), decoding ones from the orchestrator's own reading, and what the
/// participants report of the `out` keys they audit.
fn ignored(link: &Link, subscribed: &Subscribed) -> [u64; Rejection::COUNT] {
    let mut ignored = link.rejected();
    for why in [
        Rejection::NoEnvelope,
        Rejection::OtherVersion,
        Rejection::OtherRun,
        Rejection::Unauthenticated,
    ] {
        ignored[why.index()] =
            subscribed.audit[why.index()].load(std::sync::atomic::Ordering::Relaxed);
    }
    if let Ok(reported) = subscribed.copy_audit.lock() {
        for participant in reported.iter() {
            for (total, n) in ignored.iter_mut().zip(participant) {
                *total += n;
            }
        }
    }
    ignored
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
    salvaging: &runtime::copies::Salvaging,
    step_of: impl Fn(&M) -> u64,
) -> Result<(M, Vec<u8>), RuntimeError> {
    loop {
        let bytes = if failed.is_none() {
            match link.next(key, what) {
                Ok(bytes) => Some(bytes),
                Err(e @ (RuntimeError::Lost { .. } | RuntimeError::Failure { .. })) => {
                    // The survivors' last outputs may still be on the wire, and they hold
                    // what the lost one computed but did not send.
                    if let Err(e) = link.salvage(salvaging) {
                        tracing::warn!("could not ask for the survivors' copies: {e}");
                    }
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
                    failed.take().unwrap_or(RuntimeError::NoMessage {
                        key: key.to_string(),
                    }),
                    k,
                ))
            }
        };
        if let Some(m) = link.accept_step(&bytes, k, &step_of) {
            return Ok((m, bytes));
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
pub(super) fn during_step(e: RuntimeError, k: u64) -> RuntimeError {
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
