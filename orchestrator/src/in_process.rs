//! A run in one process: the engine steps the three participants' units in the schedule the
//! distributed run follows, and its rows, step messages and checkpoints go where a distributed
//! run's do.

use std::cell::RefCell;
use std::ops::ControlFlow;
use std::path::Path;

use protocol::wire::{self, Role};

use crate::distributed;
use crate::engine::Engine;
use crate::plan::{checkpoint_message, Plan};
use crate::recording::topic;
use crate::recording::{checkpoint_topic, Recorder};
use crate::sink::RowSink;
use crate::summary::Summary;
use crate::{OrchestratorError, Prepared};

/// Shared by the engine's two callbacks: where rows and checkpoints go, and the first error
/// (after which nothing more is written, and the run returns it).
struct Sink<'r, P: FnMut(u64)> {
    rows: RowSink<'r, P>,
    error: Option<OrchestratorError>,
}

/// Runs a prepared scenario in-process, as `plan` says: checkpoints recorded, or resumed from
/// one (the default plan: neither). Its rows go to the CSV if asked and, with its step messages
/// and checkpoints, to the recording; returns the run summary.
pub fn run(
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
        rows: RowSink::new(scenario, &gains, csv, recorder, progress)?
            .keeping(plan.keep_rows.clone()),
        error: None,
    });
    engine.run_checkpointed(
        plan.checkpoint_every,
        |sample| {
            let mut guard = sink.borrow_mut();
            let s = &mut *guard;
            if s.error.is_none() && plan.stopping() {
                s.error = Some(OrchestratorError::Interrupted { step: sample.step });
            }
            if s.error.is_some() {
                return ControlFlow::Break(());
            }
            let messages = match s.rows.recorder.as_mut() {
                Some(r) => crate::recording::step_messages(sample, h)
                    .iter()
                    .try_for_each(|(topic, bytes)| r.message(topic, sample.step, bytes)),
                None => Ok(()),
            };
            s.error = messages.and_then(|()| s.rows.row(sample)).err();
            match s.error {
                Some(_) => ControlFlow::Break(()),
                None => ControlFlow::Continue(()),
            }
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
