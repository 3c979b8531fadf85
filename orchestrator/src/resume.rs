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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use protocol::wire::{self, pb, Role};

use crate::distributed::{self, Participants};
use crate::engine::States;
use crate::launch::Placement;
use crate::plan::{Plan, Start};
use crate::recorded::{DesignSource, ResolveCheck};
use crate::recording::Recording;
use crate::recording::{checkpoint_topic, Recorder, RecordingInfo};
use crate::summary::Summary;
use crate::{OrchestratorError, Prepared};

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
        stop: None,
        keep_rows: None,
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
    let placement = if distributed {
        Placement::Distributed(Participants::local(runtime::affinity::auto()))
    } else {
        Placement::InProcess
    };
    let (summary, _) = crate::launch::run(
        &prepared,
        &placement,
        &plan,
        csv,
        Some(&mut recorder),
        |_| {},
    )?;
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
