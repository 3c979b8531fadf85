//! How a run checkpoints and where it starts (docs/CHECKPOINT.md): the plan both the in-process
//! engine and the distributed drive follow, and the checkpoint messages they record.

use std::num::NonZeroU64;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use protocol::wire::{self, keys, pb, Instantiation, ResumePoint, Role};
use runtime::{Link, RuntimeError};

use crate::engine::States;
use crate::recording::{checkpoint_topic, Recorder};

/// Where a resumed run starts: the checkpoint's step and the participants' states there.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub step: u64,
    pub states: States,
}

/// A request to stop a run, shared with whoever may ask (a Python caller's Ctrl-C): the run
/// ends at the next step with [`crate::OrchestratorError::Interrupted`], its rows and messages
/// so far recorded.
#[derive(Debug, Clone, Default)]
pub struct Stop(Arc<AtomicBool>);

impl Stop {
    /// Asks the run to stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

impl PartialEq for Stop {
    /// The same request (not the same state): two plans are alike when one stop stops both.
    fn eq(&self, other: &Stop) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// What a caller of a study (`sweep::run_cases_watched`, `compare::compare_watched`) sees while
/// it goes, and how it stops it.
#[derive(Debug, Default)]
pub struct Watched {
    /// Cases (grid points, compared scenarios) finished so far.
    pub finished: std::sync::atomic::AtomicUsize,
    /// Asked for: the runs under way stop at their next step, and no other case starts.
    pub stop: Stop,
}

impl Watched {
    pub fn finish_one(&self) {
        self.finished.fetch_add(1, Ordering::Relaxed);
    }

    pub fn finished(&self) -> usize {
        self.finished.load(Ordering::Relaxed)
    }
}

/// Where a run hands its table (the CSV's rows, [`crate::csv::RunTable`]) when it completes,
/// for a caller that wants the numbers in memory (`pac_cosim.run`).
#[derive(Debug, Clone, Default)]
pub struct KeptRows(Arc<Mutex<Vec<Vec<f64>>>>);

impl KeptRows {
    /// The rows handed over (empty before the run completes).
    pub fn take(&self) -> Vec<Vec<f64>> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(PoisonError::into_inner))
    }

    pub(crate) fn hand_over(&self, rows: Vec<Vec<f64>>) {
        *self.0.lock().unwrap_or_else(PoisonError::into_inner) = rows;
    }
}

impl PartialEq for KeptRows {
    fn eq(&self, other: &KeptRows) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// How a run checkpoints and where it starts; the default is a plain run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Checkpoint every this many steps (0: never).
    pub checkpoint_every: u64,
    pub resume: Option<Start>,
    /// Where a stop may be asked for (None: the run goes to its end).
    pub stop: Option<Stop>,
    /// Where the run's table goes when it completes (None: only to the CSV, if asked).
    pub keep_rows: Option<KeptRows>,
}

impl Plan {
    /// A run from the start, checkpointing every `n` steps if given.
    pub fn every(n: Option<NonZeroU64>) -> Plan {
        Plan {
            checkpoint_every: n.map_or(0, NonZeroU64::get),
            resume: None,
            stop: None,
            keep_rows: None,
        }
    }

    /// Whether a stop was asked for.
    pub fn stopping(&self) -> bool {
        self.stop.as_ref().is_some_and(Stop::requested)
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

pub(crate) fn checkpoint_message(step: u64, role: Role, state: &[f64]) -> Vec<u8> {
    wire::encode(&pb::Checkpoint {
        step,
        role: role as i32,
        state: wire::state_bytes(state),
    })
}

/// Takes each participant's checkpoint of step `k` off the link and records it verbatim (the
/// distributed run's side of [`crate::in_process::run`]'s checkpoints). A message that does not decode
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
                .map_err(|e| RuntimeError::Output(e.to_string()))?;
        }
    }
    Ok(())
}
