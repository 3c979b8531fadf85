//! Checkpoint and resume (docs/CHECKPOINT.md).
//!
//! `run --checkpoint-every N` records every participant's state at the communication points
//! k = N, 2N, … inside the run, on `/checkpoint/<role>` (a `pac.v1.Checkpoint` each: the step,
//! the role and the participant's [`protocol::Snapshot`] values as little-endian f64). In-process
//! the engine takes the snapshots itself; distributed, the participants are told N in their
//! Instantiate and publish their state on `pac/<run>/<role>/checkpoint` as they pass those
//! points, so nothing waits for the orchestrator and a run without checkpoints sends nothing
//! more. Both give the same bytes.
//!
//! `resume FILE --from-step K` continues such a recording from its checkpoint of step K: every
//! participant is set to its state (in-process through the engine, distributed through the
//! Instantiate's `resume_step`/`resume_state`) and steps K..N. The step messages from K on are
//! the uninterrupted run's, byte for byte; the new recording holds steps K..N, the scenario, and
//! metadata `resume` naming FILE and K.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::num::NonZeroU64;
use std::path::{Path, PathBuf};

use protocol::wire::{self, keys, pb, Instantiation, ResumePoint, Role};
use runtime::{Link, RuntimeError};

use crate::distributed::{self, Participants};
use crate::engine::{Engine, States};
use crate::recorded::{DesignSource, ResolveCheck};
use crate::recording::topic;
use crate::recording::Recording;
use crate::recording::{checkpoint_topic, Recorder, RecordingInfo};
use crate::sink::RowSink;
use crate::summary::Summary;
use crate::{OrchestratorError, Prepared};

/// Where a resumed run starts: the checkpoint's step and the participants' states there.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub step: u64,
    pub states: States,
}

/// How a run checkpoints and where it starts; the default is a plain run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Checkpoint every this many steps (0: never).
    pub checkpoint_every: u64,
    pub resume: Option<Start>,
}

impl Plan {
    /// A run from the start, checkpointing every `n` steps if given.
    pub fn every(n: Option<NonZeroU64>) -> Plan {
        Plan {
            checkpoint_every: n.map_or(0, NonZeroU64::get),
            resume: None,
        }
    }

    pub fn start_step(&self) -> u64 {
        self.resume.as_ref().map_or(0, |s| s.step)
    }

    /// The Instantiate of each participant ([`Role::PARTICIPANTS`] order), encoded.
    pub fn messages(&self, base: &Instantiation) -> [Vec<u8>; 3] {
        std::array::from_fn(|i| {
            let mut m = self.recorded(base);
            m.loop_slot = base.loop_slot;
            m.rendezvous = base.rendezvous.clone();
            m.resume = self.resume.as_ref().map(|s| ResumePoint {
                step: s.step,
                state: s.states[i].clone(),
            });
            wire::encode(&m.to_message())
        })
    }

    /// The Instantiate a recording keeps: the plan, without the states (they are recorded on
    /// the checkpoint channels at the resume step).
    pub fn recorded(&self, base: &Instantiation) -> Instantiation {
        let mut m = base.clone();
        m.checkpoint_every = self.checkpoint_every;
        m.resume = None;
        m.loop_slot = 0;
        m.rendezvous = Vec::new();
        m
    }
}

/// Most state bytes sent over Zenoh's low-latency transport: it does not fragment, and drops
/// a message larger than its 64 KiB batch (a finite-element plant's state is ~116 KB).
const LOW_LATENCY_STATE_BYTES: usize = 32 * 1024;

/// Whether a plan's checkpoints or resume states are too large for the low-latency transport,
/// so that a local run must use the queued one (same bytes, fragmented).
pub(crate) fn needs_fragmentation(plan: &Plan, scenario: &protocol::Scenario) -> bool {
    use protocol::{CoSimulation, Snapshot};
    let too_big = |state: &[f64]| state.len() * 8 > LOW_LATENCY_STATE_BYTES;
    if let Some(start) = &plan.resume {
        return start.states.iter().any(|s| too_big(s));
    }
    // The observer's and controller's states are a few values; the plant's depends on its model.
    plan.checkpoint_every != 0
        && plant::Plant::new(scenario)
            .is_ok_and(|mut p| p.initialize().is_ok() && too_big(&p.get_state()))
}

fn checkpoint_message(step: u64, role: Role, state: &[f64]) -> Vec<u8> {
    wire::encode(&pb::Checkpoint {
        step,
        role: role as i32,
        state: wire::state_bytes(state),
    })
}

/// Shared by the engine's two callbacks: where rows and checkpoints go, and the first error
/// (after which nothing more is written, and the run returns it).
struct Sink<'r, P: FnMut(u64)> {
    rows: RowSink<'r, P>,
    error: Option<OrchestratorError>,
}

/// Runs a prepared scenario in-process, as `plan` says: checkpoints recorded, or resumed from
/// one (the default plan: neither). Its rows go to the CSV if asked and, with its step messages
/// and checkpoints, to the recording; returns the run summary.
pub fn run_in_process(
    prepared: &Prepared,
    plan: &Plan,
    csv: Option<&Path>,
    mut recorder: Option<&mut Recorder>,
    progress: impl FnMut(u64),
) -> Result<Summary, OrchestratorError> {
    let scenario = &prepared.scenario;
    let h = scenario.simulation.step;
    let gains = prepared.gains;
    let mut engine = Engine::new(scenario, &gains)?;
    if let Some(start) = &plan.resume {
        engine.resume_at(start.step, &start.states)?;
    }
    if let Some(r) = recorder.as_mut() {
        // The same handshake record as a distributed run (its run id says where it ran).
        let i = plan.recorded(&distributed::instantiation("in-process", scenario, &gains));
        r.message(
            topic::INSTANTIATE,
            plan.start_step(),
            &wire::encode(&i.to_message()),
        )?;
    }
    let sink = RefCell::new(Sink {
        rows: RowSink::new(scenario, &gains, csv, recorder, progress)?,
        error: None,
    });
    engine.run_checkpointed(
        plan.checkpoint_every,
        |sample| {
            let mut guard = sink.borrow_mut();
            let s = &mut *guard;
            if s.error.is_some() {
                return;
            }
            let messages = match s.rows.recorder.as_mut() {
                Some(r) => crate::recording::step_messages(sample, h)
                    .iter()
                    .try_for_each(|(topic, bytes)| r.message(topic, sample.step, bytes)),
                None => Ok(()),
            };
            s.error = messages.and_then(|()| s.rows.row(sample)).err();
        },
        |k, states| {
            let mut guard = sink.borrow_mut();
            let s = &mut *guard;
            let (Some(r), None) = (s.rows.recorder.as_mut(), &s.error) else {
                return;
            };
            for (role, state) in Role::PARTICIPANTS.into_iter().zip(&states) {
                let bytes = checkpoint_message(k, role, state);
                if let Err(e) = r.message(checkpoint_topic(role), k, &bytes) {
                    s.error = Some(e);
                    return;
                }
            }
        },
    )?;
    let sink = sink.into_inner();
    match sink.error {
        Some(e) => Err(e),
        None => sink.rows.finish(),
    }
}

/// Takes each participant's checkpoint of step `k` off the link and records it verbatim (the
/// distributed run's side of [`run_in_process`]'s checkpoints). A message that does not decode
/// or is of another step or role is counted and skipped, as step messages are.
pub(crate) fn record_checkpoints(
    link: &mut Link,
    run: &str,
    k: u64,
    recorder: &mut Option<&mut Recorder>,
) -> Result<(), RuntimeError> {
    for role in Role::PARTICIPANTS {
        let key = keys::checkpoint(run, role);
        let what = format!("the {}'s checkpoint", role.name());
        let bytes = loop {
            let bytes = link.next(&key, &what)?;
            let ok = link.accept_step(&bytes, k, |c: &pb::Checkpoint| c.step);
            if ok.is_some_and(|c| c.role == role as i32) {
                break bytes;
            }
        };
        if let Some(r) = recorder.as_mut() {
            r.message(checkpoint_topic(role), k, &bytes)
                .map_err(|e| RuntimeError::Zenoh(e.to_string()))?;
        }
    }
    Ok(())
}

/// Every complete checkpoint of a recording (all three participants), by step, decoded and
/// checked (topic, role, step, finite values).
pub fn checkpoints(recording: &Recording) -> Result<BTreeMap<u64, States>, OrchestratorError> {
    let bad = |message: String| OrchestratorError::Recording {
        path: recording.path.clone(),
        message,
    };
    let mut found: BTreeMap<u64, [Option<Vec<f64>>; 3]> = BTreeMap::new();
    for (i, role) in Role::PARTICIPANTS.into_iter().enumerate() {
        let topic = checkpoint_topic(role);
        for bytes in recording.checkpoints.get(topic).into_iter().flatten() {
            let c: pb::Checkpoint =
                wire::decode(bytes).map_err(|e| bad(format!("{topic}: {e}")))?;
            if c.role != role as i32 {
                return Err(bad(format!(
                    "{topic}: a checkpoint of role {} at step {}",
                    c.role().name(),
                    c.step
                )));
            }
            let state = wire::checkpoint_state(c.step, &c.state)
                .map_err(|e| bad(format!("{topic} at step {}: {e}", c.step)))?;
            found.entry(c.step).or_default()[i] = Some(state);
        }
    }
    Ok(found
        .into_iter()
        .filter_map(|(k, [p, o, c])| Some((k, [p?, o?, c?])))
        .collect())
}

/// What `orchestrator resume` is asked to do.
#[derive(Debug, Clone, Default)]
pub struct ResumeOptions {
    pub from_step: u64,
    /// In-process whatever the recorded mode.
    pub in_process: bool,
    /// Where the resumed run is recorded (default `recordings/<stem>-<UTC time>.mcap`).
    pub record: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    /// The recorded gains (default) or the scenario solved again here.
    pub design: DesignSource,
}

/// The outcome of a resumed run.
#[derive(Debug, Clone)]
pub struct Resumed {
    pub summary: Summary,
    pub mode: &'static str,
    pub from_step: u64,
    pub steps: u64,
    pub recording: PathBuf,
    /// The recorded scenario solved again here, against the recorded design.
    pub resolve: ResolveCheck,
}

impl Resumed {
    pub fn to_text(&self) -> String {
        format!(
            "resumed at step {} of {}, {}, with the recorded design\n{}{}recording: {}\n",
            self.from_step,
            self.steps,
            self.mode,
            self.resolve.to_text(),
            self.summary.to_text(),
            self.recording.display()
        )
    }
}

/// The step-K checkpoint of a recording, or why there is none (naming the ones there are).
fn start_of(recording: &Recording, step: u64) -> Result<Start, OrchestratorError> {
    let mut all = checkpoints(recording)?;
    match all.remove(&step) {
        Some(states) => Ok(Start { step, states }),
        None => Err(OrchestratorError::Recording {
            path: recording.path.clone(),
            message: if all.is_empty() {
                format!(
                    "no checkpoint at step {step}: the recording has none (record the run \
                     with `orchestrator run --checkpoint-every N`)"
                )
            } else {
                let steps: Vec<String> = all.keys().map(u64::to_string).collect();
                format!(
                    "no checkpoint at step {step}; checkpoints at steps {}",
                    steps.join(", ")
                )
            },
        }),
    }
}

/// The run of a recording with its recorded gains (see [`crate::recorded`]) and its recorded
/// checkpoint interval.
fn prepare(
    recording: &Recording,
    source: DesignSource,
) -> Result<(Prepared, ResolveCheck, u64), OrchestratorError> {
    let every = crate::recorded::instantiation(recording)?.map_or(0, |i| i.checkpoint_every);
    let (prepared, check) = crate::recorded::prepare(recording, source)?;
    Ok((prepared, check, every))
}

/// `orchestrator resume`: continues `recording` from its checkpoint of `options.from_step`, in
/// the recorded mode (or in-process), recording steps K..N.
pub fn resume(
    recording: &Recording,
    options: &ResumeOptions,
) -> Result<Resumed, OrchestratorError> {
    let start = start_of(recording, options.from_step)?;
    let (prepared, resolve, every) = prepare(recording, options.design)?;
    let plan = Plan {
        checkpoint_every: every,
        resume: Some(start),
    };
    let distributed = !options.in_process && recording.mode.as_deref() != Some("in-process");
    let mode = if distributed {
        "distributed"
    } else {
        "in-process"
    };
    let stem = crate::scenario_name(&recording.path);
    let path = options
        .record
        .clone()
        .unwrap_or_else(|| crate::recording::default_path(Path::new(&format!("{stem}.toml"))));
    // The scenario attached to the new recording is the recorded one, as a TOML file.
    let dir = std::env::temp_dir().join(format!(
        "pac-resume-{}-{}",
        std::process::id(),
        distributed::unique_suffix()
    ));
    let scenario_file = dir.join(format!("{stem}.toml"));
    std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::write(&scenario_file, prepared.scenario.to_toml_string()))
        .map_err(|source| OrchestratorError::Output {
            path: scenario_file.clone(),
            source,
        })?;
    let recorder = Recorder::create(
        &path,
        &RecordingInfo {
            scenario_file: &scenario_file,
            scenario: &prepared.scenario,
            design_json: prepared.design_json.clone(),
            mode,
        },
    );
    let _ = std::fs::remove_dir_all(&dir);
    let mut recorder = recorder?;
    recorder.resumed_from(&recording.path, options.from_step)?;
    let csv = options.csv.as_deref();
    let summary = if distributed {
        let local = Participants::Local {
            bin_dir: distributed::default_bin_dir(),
            timeout: 30.0,
            step_timeout: 10.0,
            low_latency: false,
            fault: None,
            cpu: runtime::affinity::auto(),
        };
        let run =
            distributed::run_planned(&prepared, &local, &plan, csv, Some(&mut recorder), |_| {})?;
        let hosts: Vec<(String, String)> = run
            .hosts
            .iter()
            .map(|(role, host)| (role.name().to_string(), host.clone()))
            .collect();
        recorder.hosts(&hosts)?;
        run.summary
    } else {
        run_in_process(&prepared, &plan, csv, Some(&mut recorder), |_| {})?
    };
    let recording_path = recorder.finish()?;
    Ok(Resumed {
        summary,
        mode,
        from_step: options.from_step,
        steps: prepared.scenario.steps(),
        recording: recording_path,
        resolve,
    })
}
