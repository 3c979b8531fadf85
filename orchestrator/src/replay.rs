//! `orchestrator replay`: re-running a recording and comparing it message by message.
//!
//! - [`rerun`]: the recorded scenario is run again (design included) and every step message is
//!   compared with the recorded bytes.
//! - [`replace`]: one participant runs live (its real binary, over Zenoh) while the orchestrator
//!   plays the other two from the recording, lock-step; the live outputs are compared with the
//!   recorded ones. The regression check for a changed participant.
//! - [`publish`]: the recorded messages are published again on Zenoh in (scaled) simulation time.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use protocol::schedule;
use protocol::wire::{self, keys, pb, Instantiation, Role};
use runtime::{Link, RuntimeError, ZenohArgs};

use crate::distributed::{self, Children, Participants};
use crate::recorded::{self, DesignSource, ResolveCheck};
use crate::recording::topic;
use crate::recording::{describe, Recording};
use crate::recording::{Recorder, RecordingInfo, STEP_TOPICS};
use crate::OrchestratorError;

/// The first message that differs between a recording and its replay.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub topic: String,
    pub step: u64,
    pub recorded: String,
    pub replayed: String,
}

/// How a replay compared with its recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Messages compared.
    pub compared: u64,
    /// Messages that differ.
    pub differing: u64,
    pub first: Option<Difference>,
}

impl Comparison {
    fn new() -> Comparison {
        Comparison {
            compared: 0,
            differing: 0,
            first: None,
        }
    }

    fn check(&mut self, topic: &str, step: u64, recorded: Option<&[u8]>, replayed: &[u8]) {
        self.compared += 1;
        if recorded == Some(replayed) {
            return;
        }
        self.differing += 1;
        if self.first.is_none() {
            self.first = Some(Difference {
                topic: topic.to_string(),
                step,
                recorded: recorded.map_or("(absent)".into(), |r| describe(topic, r)),
                replayed: describe(topic, replayed),
            });
        }
    }

    pub fn identical(&self) -> bool {
        self.differing == 0
    }

    pub fn to_text(&self) -> String {
        match &self.first {
            None => format!("identical: {} step messages byte for byte\n", self.compared),
            Some(d) => format!(
                "DIFFERENT: {} of {} step messages differ; first on {} at step {}\n  recorded: {}\n  replayed: {}\n",
                self.differing, self.compared, d.topic, d.step, d.recorded, d.replayed
            ),
        }
    }
}

/// Re-runs the recorded scenario (in the recorded mode unless `in_process` says otherwise) with
/// the recorded gains (or the re-solved ones, as `source` says) and compares every step
/// message; also solves the scenario again and says how far that is from the recorded design.
/// The replay's own recording goes to `record` if given.
pub fn rerun(
    recording: &Recording,
    in_process: bool,
    participants: Option<&Participants>,
    record: Option<&Path>,
    source: DesignSource,
) -> Result<(Comparison, ResolveCheck), OrchestratorError> {
    if recording.first_step > 0 {
        return rerun_resumed(recording, in_process, record, source);
    }
    let (prepared, check) = recorded::prepare(recording, source)?;
    let keep = record.is_some();
    let path = record
        .map(Path::to_path_buf)
        .unwrap_or_else(temporary_recording);
    let distributed = !in_process && recording.mode.as_deref() != Some("in-process");
    let mut recorder = Recorder::create(
        &path,
        &RecordingInfo {
            scenario_file: &recording.path,
            scenario: &prepared.scenario,
            design_json: prepared.design_json.clone(),
            mode: if distributed {
                "distributed"
            } else {
                "in-process"
            },
        },
    )?;
    let outcome = if distributed {
        let local = Participants::local(runtime::affinity::auto());
        distributed::run(
            &prepared,
            participants.unwrap_or(&local),
            None,
            Some(&mut recorder),
            |_| {},
        )
        .map(|_| ())
    } else {
        crate::run_in_process(&prepared, None, Some(&mut recorder), |_| {}).map(|_| ())
    };
    let finished = recorder.finish();
    let result = outcome.and(finished).and_then(|_| {
        let replayed = Recording::open(&path)?;
        Ok((compare_steps(recording, &replayed), check))
    });
    if !keep {
        let _ = std::fs::remove_file(&path);
    }
    result
}

fn temporary_recording() -> PathBuf {
    std::env::temp_dir().join(format!(
        "pac-replay-{}-{}.mcap",
        std::process::id(),
        distributed::unique_suffix()
    ))
}

/// A resumed recording re-runs from the checkpoint it started from (which it recorded too).
fn rerun_resumed(
    recording: &Recording,
    in_process: bool,
    record: Option<&Path>,
    source: DesignSource,
) -> Result<(Comparison, ResolveCheck), OrchestratorError> {
    let keep = record.is_some();
    let path = record
        .map(Path::to_path_buf)
        .unwrap_or_else(temporary_recording);
    let options = crate::resume::ResumeOptions {
        from_step: recording.first_step,
        in_process,
        record: Some(path.clone()),
        csv: None,
        design: source,
    };
    let result = crate::resume::resume(recording, &options).and_then(|resumed| {
        let replayed = Recording::open(&path)?;
        Ok((compare_steps(recording, &replayed), resumed.resolve))
    });
    if !keep {
        let _ = std::fs::remove_file(&path);
    }
    result
}

/// Compares the step channels of two recordings message by message, step by step.
pub fn compare_steps(recorded: &Recording, replayed: &Recording) -> Comparison {
    let mut c = Comparison::new();
    let end = |r: &Recording| r.first_step + r.complete_steps() as u64;
    let first = recorded.first_step.min(replayed.first_step);
    for k in first..end(recorded).max(end(replayed)) {
        for topic in STEP_TOPICS {
            match (
                recorded.step_message(topic, k),
                replayed.step_message(topic, k),
            ) {
                (a, Some(b)) => c.check(topic, k, a, b),
                (Some(_), None) => c.check(topic, k, Some(&[]), b"(absent)"),
                (None, None) => {}
            }
        }
    }
    c
}

/// What `--replace` runs live.
#[derive(Debug, Clone)]
pub struct Replacement {
    pub role: Role,
    /// The participant program (default: the workspace binary of the role).
    pub program: PathBuf,
    /// Gains to instantiate the live participant with instead of the recorded ones (a design
    /// report JSON, as `orchestrator design --json` writes).
    pub gains_json: Option<String>,
    pub timeout: f64,
}

fn runtime_error(e: RuntimeError) -> OrchestratorError {
    OrchestratorError::Runtime(e)
}

/// Runs `replacement.role` live against the recorded messages of the other two participants.
pub fn replace(
    recording: &Recording,
    replacement: &Replacement,
) -> Result<Comparison, OrchestratorError> {
    let bad = |message: String| OrchestratorError::Recording {
        path: recording.path.clone(),
        message,
    };
    if recording.first_step > 0 {
        return Err(bad(format!(
            "a run resumed at step {} cannot be replayed with --replace (replay the recording \
             it was resumed from)",
            recording.first_step
        )));
    }
    let recorded = recording
        .instantiate
        .as_deref()
        .ok_or_else(|| bad("no /instantiate message to replay".into()))?;
    let message: pb::Instantiate =
        wire::decode(recorded).map_err(|e| bad(format!("/instantiate: {e}")))?;
    let mut instantiation =
        Instantiation::from_message(&message).map_err(|e| bad(format!("/instantiate: {e}")))?;
    if let Some(json) = &replacement.gains_json {
        let gains = protocol::gains::DesignGains::from_json(json)
            .map_err(|e| bad(format!("--gains: {e}")))?;
        instantiation.controller = gains.controller;
        instantiation.observer = gains.observer.l;
    }
    let run = format!(
        "replay-{}-{}",
        std::process::id(),
        distributed::unique_suffix()
    );
    instantiation.run_id = run.clone();
    let endpoint = format!("tcp/127.0.0.1:{}", distributed::free_port()?);
    let args = ZenohArgs {
        run: run.clone(),
        listen: vec![endpoint.clone()],
        timeout: replacement.timeout,
        ..ZenohArgs::default()
    };
    let mut link = Link::open(&args, Role::Orchestrator).map_err(runtime_error)?;
    let live = replacement.role;
    // The live participant's outputs arrive in its step bundles, split onto its `out` key.
    let live_output = keys::output(&run, live);
    link.subscribe_relay(live).map_err(runtime_error)?;
    link.subscribe(&keys::ready(&run, live))
        .map_err(runtime_error)?;
    link.watch_liveliness(&keys::alive_any(&run))
        .map_err(runtime_error)?;
    link.watch_liveliness(&keys::subscribed_any(&run))
        .map_err(runtime_error)?;
    // The orchestrator stands in for the recorded participants: their tokens say they are
    // there and subscribed, so the live one's handshake goes through unchanged.
    let id = link.id().to_string();
    for role in Role::PARTICIPANTS.iter().filter(|r| **r != live) {
        link.declare_token(&keys::alive(&run, *role, &id))
            .map_err(runtime_error)?;
        link.declare_token(&keys::subscribed(&run, *role))
            .map_err(runtime_error)?;
    }
    link.declare_token(&keys::subscribed(&run, Role::Orchestrator))
        .map_err(runtime_error)?;
    let child_args = vec![
        "--run".to_string(),
        run.clone(),
        "--connect".into(),
        endpoint,
        "--listen".into(),
        "tcp/127.0.0.1:0".into(),
        "--timeout".into(),
        replacement.timeout.to_string(),
    ];
    let children = Children::spawn(
        vec![(live, replacement.program.clone(), child_args)],
        None,
        &link,
    )?;
    let timeout = Duration::from_secs_f64(replacement.timeout.clamp(0.001, 1e6));
    let result = drive_replacement(
        &mut link,
        recording,
        &instantiation,
        live,
        &live_output,
        timeout,
    );
    let reason = match &result {
        Ok(_) => String::new(),
        Err(e) => e.to_string(),
    };
    let _ = link.control(pb::control::Command::Terminate, &reason);
    children.finish(Duration::from_secs(10));
    link.close();
    result.map_err(runtime_error)
}

fn drive_replacement(
    link: &mut Link,
    recording: &Recording,
    instantiation: &Instantiation,
    live: Role,
    live_output: &str,
    timeout: Duration,
) -> Result<Comparison, RuntimeError> {
    let run = instantiation.run_id.clone();
    link.wait_claims(&[live], timeout)?;
    let holder = link.claims(live).into_iter().next().unwrap_or_default();
    link.guard(std::slice::from_ref(&holder));
    let holder_id = keys::session_in_alive(&holder)
        .unwrap_or_default()
        .to_string();
    let message = wire::encode(&instantiation.to_message());
    let ready = keys::ready(&run, live);
    let deadline = Instant::now() + timeout;
    let answer = loop {
        link.put_to(&keys::instantiate(&run, live), message.clone(), &holder_id)?;
        link.wait_any(std::slice::from_ref(&ready), Duration::from_millis(500))?;
        if let Some(bytes) = link.try_next(&ready)? {
            break bytes;
        }
        if Instant::now() >= deadline {
            return Err(RuntimeError::Timeout {
                what: format!("Ready from {}", live.name()),
                seconds: timeout.as_secs_f64(),
            });
        }
    };
    let answer: pb::Ready = wire::decode(&answer)?;
    if !answer.error.is_empty() {
        return Err(RuntimeError::Refused {
            role: live,
            reason: answer.error,
        });
    }
    if live == Role::Plant {
        // The plant shows it started with a token; the others simply wait for their inputs.
        link.watch_liveliness(&keys::started(&run))?;
        loop {
            link.control(pb::control::Command::Start, "")?;
            match link.wait_tokens(
                &[keys::started(&run)],
                "the plant's start",
                Duration::from_millis(500),
            ) {
                Ok(()) => break,
                Err(RuntimeError::Timeout { .. }) if Instant::now() < deadline => {}
                Err(e) => return Err(e),
            }
        }
    } else {
        link.control(pb::control::Command::Start, "")?;
    }
    let mut comparison = Comparison::new();
    let steps = recording.complete_steps();
    let live_topic = topic_of(live);
    // The live one receives its predecessor's bundles (the schedule's forwards included),
    // made here of the recorded outputs.
    let feeder = schedule::predecessor(live).unwrap_or(Role::Controller);
    let forwards = schedule::forwards(feeder);
    let recorded = |role: Role, step: u64| {
        recording
            .steps
            .get(topic_of(role))
            .and_then(|v| v.get(usize::try_from(step).ok()?))
    };
    for k in 0..steps {
        // The causal order of a step: plant, observer, controller. The live one's output is
        // awaited; its predecessor's bundle is published in its place.
        for role in Role::PARTICIPANTS {
            let step = k as u64;
            if role == live {
                let bytes = link.next(live_output, "the live participant's output")?;
                comparison.check(
                    live_topic,
                    step,
                    recorded(live, step).map(Vec::as_slice),
                    &bytes,
                );
                // What it forwarded of others is not compared here.
                for other in Role::PARTICIPANTS.iter().filter(|r| **r != live) {
                    link.discard_pending(&keys::output(&run, *other));
                }
            } else if role == feeder {
                let Some(own) = recorded(role, step) else {
                    continue;
                };
                let mut items = vec![(role, own.clone())];
                for f in forwards.iter().filter(|f| schedule::exists_at(f, step, 0)) {
                    if let Some(m) = recorded(f.from, step - f.lag) {
                        items.push((f.from, m.clone()));
                    }
                }
                link.put(&keys::step(&run, role), runtime::relay::bundle(items))?;
            }
        }
    }
    Ok(comparison)
}

fn topic_of(role: Role) -> &'static str {
    match role {
        Role::Plant => topic::PLANT_OUT,
        Role::Observer => topic::OBSERVER_OUT,
        _ => topic::CONTROLLER_OUT,
    }
}

/// Publishes a recording's step messages on Zenoh under run id `args.run`, paced at `speed` ×
/// simulation time (0 = as fast as possible), once a subscriber of the plant's outputs is there
/// (within `--timeout`). Returns the number of messages published.
pub fn publish(
    recording: &Recording,
    args: &ZenohArgs,
    speed: f64,
) -> Result<u64, OrchestratorError> {
    let mut link = Link::open(args, Role::Orchestrator).map_err(runtime_error)?;
    let run = link.run_id().to_string();
    // Published data nobody receives is gone: wait for the viewer or tool first.
    link.wait_subscriber(&keys::output(&run, Role::Plant), args.timeout())
        .map_err(runtime_error)?;
    let h = recording.scenario.simulation.step;
    let start = Instant::now();
    let mut published = 0;
    for k in 0..recording.complete_steps() {
        if speed > 0.0 {
            let due = Duration::from_secs_f64(k as f64 * h / speed);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        for role in Role::PARTICIPANTS {
            if let Some(bytes) = recording.steps.get(topic_of(role)).and_then(|v| v.get(k)) {
                link.put(&keys::output(&run, role), bytes.clone())
                    .map_err(runtime_error)?;
                published += 1;
            }
        }
    }
    link.close();
    Ok(published)
}
