//! The participant host: the one step loop that the plant, observer and controller binaries
//! run around their unit. It takes everything about the step from `protocol::schedule`: the
//! keys it subscribes to (`inputs_of`), whom it waits for before Start (the stage's
//! consumers), which messages of which step it waits for before publishing and before
//! stepping (the stage's needs, `exists_at` on a resumed run), and it publishes the unit's
//! output of each point, checkpoints, and reports a unit's failure to the run.
//!
//! What stays with each role is its [`HostedUnit`]: how it turns the received messages into
//! its inputs and its output message, and how it steps. The in-process engine runs the same
//! units in the schedule's order; the byte-identity tests prove the two agree.

use protocol::schedule::{self, Need};
use protocol::wire::{self, keys, pb, Instantiation, Role};
use protocol::{CoSimulation, Snapshot};

use crate::{Link, RuntimeError, ZenohArgs};

/// The step messages a unit's inputs of point k are made of: those its stage needs at k
/// (None where the need does not exist at k, e.g. u_k−1 at the run's first step).
#[derive(Debug, Default)]
pub struct Received {
    pub plant: Option<pb::PlantOutput>,
    pub observer: Option<pb::ObserverOutput>,
    pub controller: Option<pb::ControllerOutput>,
}

impl Received {
    /// The plant's output of this point (a stage that declares the need always has it).
    pub fn plant(&self) -> Result<&pb::PlantOutput, RuntimeError> {
        self.plant.as_ref().ok_or_else(|| missing("PlantOutput"))
    }

    pub fn observer(&self) -> Result<&pb::ObserverOutput, RuntimeError> {
        self.observer
            .as_ref()
            .ok_or_else(|| missing("ObserverOutput"))
    }

    pub fn controller(&self) -> Result<&pb::ControllerOutput, RuntimeError> {
        self.controller
            .as_ref()
            .ok_or_else(|| missing("ControllerOutput"))
    }
}

fn missing(message: &'static str) -> RuntimeError {
    RuntimeError::Wire(wire::WireError::Invalid {
        message,
        reason: "not received: the unit reads a message its stage does not need".into(),
    })
}

/// Why a unit's part of a step failed.
#[derive(Debug)]
pub enum Fault {
    /// The unit itself failed at this step: the host reports `message` to the run (the
    /// orchestrator names it), then returns `error`.
    Unit {
        message: String,
        error: RuntimeError,
    },
    /// A message it could not use, or the transport: returned as is.
    Runtime(RuntimeError),
}

impl From<RuntimeError> for Fault {
    fn from(e: RuntimeError) -> Fault {
        Fault::Runtime(e)
    }
}

impl From<protocol::wire::WireError> for Fault {
    fn from(e: protocol::wire::WireError) -> Fault {
        Fault::Runtime(RuntimeError::Wire(e))
    }
}

/// A role's unit as the host steps it.
pub trait HostedUnit {
    /// Its output message of point k (encoded), from the stage's before-output needs of k.
    fn output(&mut self, k: u64, t: f64, received: &Received) -> Result<Vec<u8>, Fault>;
    /// Its step from point k to k + 1, with the stage's before-step needs of k.
    fn step(&mut self, k: u64, t: f64, received: &Received) -> Result<(), Fault>;
    /// Its state for a checkpoint at k (None: it has none to give, e.g. a hosted FMU).
    fn checkpoint(&self) -> Option<Vec<f64>>;
    /// The end of the run.
    fn terminate(&mut self) -> Result<(), RuntimeError>;
}

/// A unit of this project's own (a [`CoSimulation`] + [`Snapshot`]) hosted as it is: its step,
/// checkpoint and end are the unit's, so only its output message is the role's own code.
pub trait NativeUnit {
    type Unit: CoSimulation + Snapshot;
    fn unit(&self) -> &Self::Unit;
    fn unit_mut(&mut self) -> &mut Self::Unit;
    /// Its output message of point k (encoded), from the stage's before-output needs of k.
    fn output(&mut self, k: u64, t: f64, received: &Received) -> Result<Vec<u8>, Fault>;
}

impl<T: NativeUnit> HostedUnit for T {
    fn output(&mut self, k: u64, t: f64, received: &Received) -> Result<Vec<u8>, Fault> {
        NativeUnit::output(self, k, t, received)
    }

    fn step(&mut self, k: u64, _t: f64, _received: &Received) -> Result<(), Fault> {
        step_unit(self.unit_mut(), k)
    }

    fn checkpoint(&self) -> Option<Vec<f64>> {
        Some(self.unit().get_state())
    }

    fn terminate(&mut self) -> Result<(), RuntimeError> {
        Ok(self.unit_mut().terminate()?)
    }
}

/// Joins a run as `role` and makes its unit from the instantiation: initialised and, on a
/// resumed run, at the checkpoint's state (a state the unit refuses is answered as a refusal,
/// so the orchestrator names it).
pub fn join<U: CoSimulation + Snapshot>(
    args: &ZenohArgs,
    role: Role,
    make: impl FnOnce(&Instantiation) -> U,
) -> Result<(Link, Instantiation, U), RuntimeError> {
    let mut link = Link::open(args, role)?;
    link.announce()?;
    let inst = link.instantiation()?;
    let mut unit = make(&inst);
    unit.initialize()?;
    if let Some(r) = &inst.resume {
        if let Err(e) = unit.set_state(&r.state) {
            return Err(link.refuse(&e.to_string()));
        }
    }
    Ok((link, inst, unit))
}

/// A unit's step as the host runs it: its failure is reported to the run with its own text.
pub fn step_unit<U: CoSimulation>(unit: &mut U, k: u64) -> Result<(), Fault> {
    unit.do_step(k).map_err(|e| Fault::Unit {
        message: e.to_string(),
        error: e.into(),
    })
}

/// One need as the host waits for it: the key, the timeout's name for it.
struct Wait {
    need: Need,
    key: String,
    what: String,
}

fn waits(run: &str, needs: &[Need]) -> Vec<Wait> {
    needs
        .iter()
        .map(|need| Wait {
            need: *need,
            key: keys::output(run, need.from),
            what: schedule::describe(need),
        })
        .collect()
}

/// Waits for each need that exists at k into `received`.
fn receive(
    link: &mut Link,
    waits: &[Wait],
    k: u64,
    start: u64,
    received: &mut Received,
) -> Result<(), RuntimeError> {
    for w in waits {
        if !schedule::exists_at(&w.need, k, start) {
            continue;
        }
        let step = k - w.need.lag;
        match w.need.from {
            Role::Plant => {
                received.plant =
                    Some(link.next_step(&w.key, &w.what, step, |m: &pb::PlantOutput| m.step)?)
            }
            Role::Observer => {
                received.observer =
                    Some(link.next_step(&w.key, &w.what, step, |m: &pb::ObserverOutput| m.step)?)
            }
            Role::Controller => {
                received.controller =
                    Some(link.next_step(&w.key, &w.what, step, |m: &pb::ControllerOutput| m.step)?)
            }
            Role::Orchestrator | Role::Unspecified => {
                return Err(RuntimeError::Refused {
                    role: link.role(),
                    reason: format!("the schedule names {}", w.what),
                })
            }
        }
    }
    Ok(())
}

/// Steps `unit` through the run `inst` describes, on a link that has its instantiation: the
/// subscriptions and Ready, Start, every point from the run's first step to its last, the
/// end of the run; then closes the link.
pub fn step_to_end(
    mut link: Link,
    inst: &Instantiation,
    unit: &mut dyn HostedUnit,
) -> Result<(), RuntimeError> {
    let role = link.role();
    let stage = schedule::stage(role).ok_or(RuntimeError::Refused {
        role,
        reason: "the schedule has no stage for this role".into(),
    })?;
    let run = link.run_id().to_string();
    // Step messages arrive around the loop, in the predecessor's bundles; the `out` key this
    // role audits carries none in a run.
    let predecessor = schedule::predecessor(role).ok_or(RuntimeError::Refused {
        role,
        reason: "the schedule has no predecessor for this role".into(),
    })?;
    link.subscribe_relay(predecessor)?;
    for audited in Role::PARTICIPANTS {
        if schedule::auditor_of(audited) == Some(role) {
            link.audit_out(&keys::output(&run, audited))?;
        }
    }
    link.keep_copies(&schedule::inputs_of(role));
    let forwards = schedule::forwards(role);
    link.ready(stage.consumers)?;
    link.wait_start()?;
    if schedule::ORDER.first() == Some(&role) {
        // The first publisher's start is the run's (the orchestrator watches for it).
        link.declare_token(&keys::started(&run))?;
    }
    let (before_output, before_step) = (
        waits(&run, stage.before_outputs),
        waits(&run, stage.before_step),
    );
    let (n, h, start) = (
        inst.scenario.steps(),
        inst.scenario.simulation.step,
        inst.start_step(),
    );
    let fail = |link: &mut Link, k: u64, fault: Fault| match fault {
        Fault::Unit { message, error } => {
            // The orchestrator records every step before the failed one.
            link.flush_copies();
            link.report_failure(k, &message);
            error
        }
        Fault::Runtime(e) => e,
    };
    let mut received = Received::default();
    for k in start..=n {
        link.step_reached(k);
        let t = k as f64 * h;
        receive(&mut link, &before_output, k, start, &mut received)?;
        let message = unit
            .output(k, t, &received)
            .map_err(|f| fail(&mut link, k, f))?;
        let forwarded: Vec<(Role, u64)> = forwards
            .iter()
            .filter(|f| schedule::exists_at(f, k, start))
            .map(|f| (f.from, k - f.lag))
            .collect();
        link.put_bundle(message, &forwarded, k == n)?;
        if k == n {
            break;
        }
        if wire::is_checkpoint(inst.checkpoint_every, k, n) {
            if let Some(state) = unit.checkpoint() {
                link.publish_checkpoint(k, &state)?;
            }
        }
        receive(&mut link, &before_step, k, start, &mut received)?;
        unit.step(k, t, &received)
            .map_err(|f| fail(&mut link, k, f))?;
    }
    link.wait_terminate()?;
    crate::affinity::release_loop_cpu();
    unit.terminate()?;
    link.close();
    Ok(())
}
