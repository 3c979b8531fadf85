//! The co-simulation step, declared once: which outputs each role needs at communication
//! point k (of which role, of which step), who consumes its own, and what its inputs are made
//! of. The in-process engine (`orchestrator/src/engine.rs`) and the participant host
//! (`runtime/src/host.rs`, around the plant's, observer's and controller's units) take their
//! subscriptions, their Ready waits, their waits and their input assembly from here, so the
//! step they run is the same by construction; the byte-identity tests still prove it.
//!
//! At point k every role first publishes its outputs at t_k, in [`ORDER`] (each one's inputs
//! of step k are published earlier in that order), then steps from t_k to t_k+1 holding its
//! inputs. The plant's only need, u_k, is a need before its step (`before_step`): the plant has
//! no direct feedthrough, so it publishes y_k before u_k exists.

use crate::signals::{ControllerInput, ObserverInput, PlantOutput};
use crate::wire::Role;

/// An output a role needs at point k: `from`'s output of step k − `lag`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Need {
    pub from: Role,
    pub lag: u64,
}

/// One role's part of the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stage {
    pub role: Role,
    /// Needed before it publishes its outputs of point k.
    pub before_outputs: &'static [Need],
    /// Needed before it steps from point k to k + 1 (after publishing).
    pub before_step: &'static [Need],
    /// Who takes its outputs (each must have subscribed before this role steps).
    pub consumers: &'static [Role],
}

/// The order in which the roles publish at each point: plant, observer, controller.
pub const ORDER: [Role; 3] = [Role::Plant, Role::Observer, Role::Controller];

/// The step of the paper's loop (Fig. 3): y_k and k_k go to the observer, which also takes the
/// u_k−1 held over the interval that just ended; ẑ_k and y_k go to the controller; u_k goes to
/// the plant (and, at k + 1, to the observer). The orchestrator records every output; it gets
/// them as batched copies (`runtime::copies`), not per step, so it is off the loop's path.
pub const STEP: [Stage; 3] = [
    Stage {
        role: Role::Plant,
        before_outputs: &[],
        before_step: &[Need {
            from: Role::Controller,
            lag: 0,
        }],
        consumers: &[Role::Observer, Role::Controller, Role::Orchestrator],
    },
    Stage {
        role: Role::Observer,
        before_outputs: &[
            Need {
                from: Role::Plant,
                lag: 0,
            },
            Need {
                from: Role::Controller,
                lag: 1,
            },
        ],
        before_step: &[],
        consumers: &[Role::Controller, Role::Orchestrator],
    },
    Stage {
        role: Role::Controller,
        before_outputs: &[
            Need {
                from: Role::Observer,
                lag: 0,
            },
            Need {
                from: Role::Plant,
                lag: 0,
            },
        ],
        before_step: &[],
        consumers: &[Role::Plant, Role::Observer, Role::Orchestrator],
    },
];

/// The stage of a participant role (the orchestrator has none: it only records).
pub fn stage(role: Role) -> Option<&'static Stage> {
    STEP.iter().find(|s| s.role == role)
}

/// Every role whose outputs `role` needs, before publishing or before stepping, in the order
/// declared (the host subscribes to each).
pub fn inputs_of(role: Role) -> Vec<Role> {
    let mut out: Vec<Role> = Vec::new();
    if let Some(s) = stage(role) {
        for need in s.before_outputs.iter().chain(s.before_step) {
            if !out.contains(&need.from) {
                out.push(need.from);
            }
        }
    }
    out
}

/// The role `role` sends its step messages to: the next one in [`ORDER`], around the loop
/// (plant → observer → controller → plant). Each step is then three deliveries, as a ring.
pub fn successor(role: Role) -> Option<Role> {
    let i = ORDER.iter().position(|r| *r == role)?;
    Some(ORDER[(i + 1) % ORDER.len()])
}

/// The role whose step messages `role` receives (see [`successor`]).
pub fn predecessor(role: Role) -> Option<Role> {
    let i = ORDER.iter().position(|r| *r == role)?;
    Some(ORDER[(i + ORDER.len() - 1) % ORDER.len()])
}

/// What `role` forwards to its successor with its own output of point k: the successor's
/// needs of other roles, each as the output of step k − lag. The plant forwards u_k−1 to the
/// observer, the observer y_k to the controller. A forwarder has each of them when it
/// publishes (the schedule's test checks it): it needed it itself, or it was forwarded to it.
pub fn forwards(role: Role) -> Vec<Need> {
    let Some(next) = successor(role).and_then(stage) else {
        return Vec::new();
    };
    let mut out: Vec<Need> = Vec::new();
    for need in next.before_outputs.iter().chain(next.before_step) {
        if need.from != role && !out.contains(need) {
            out.push(*need);
        }
    }
    out
}

/// Whether `role` holds `from`'s output of step k − `lag` when it publishes at point k: it
/// received that output before publishing at k (a before-output need of the same lag), before
/// stepping at an earlier point (a before-step need of a smaller lag), or as a forward.
pub fn holds_when_publishing(role: Role, from: Role, lag: u64) -> bool {
    let Some(s) = stage(role) else { return false };
    s.before_outputs
        .iter()
        .any(|n| n.from == from && n.lag == lag)
        || s.before_step.iter().any(|n| n.from == from && n.lag < lag)
        || predecessor(role)
            .is_some_and(|p| p == from && lag == 0 || forwards(p).contains(&Need { from, lag }))
}

/// The participant that audits `role`'s `out` key for the run (its successor, which receives
/// its step bundles): it counts the foreign traffic it drops there and reports it with its
/// copies, since no step message travels on `out` in a run.
pub fn auditor_of(role: Role) -> Option<Role> {
    successor(role)
}

/// Whether need `n` exists at point k of a run that starts at `start`: an output of a step
/// before the run's first was never published (the observer's u_k−1 at k = start is its own
/// held value, 0 at k = 0 or the checkpoint's on a resume).
pub fn exists_at(n: &Need, k: u64, start: u64) -> bool {
    k >= start + n.lag
}

/// A need as the host names it in a timeout ("the controller's u_k-1"): the source's output
/// symbol (y, zhat, u) with its step.
pub fn describe(n: &Need) -> String {
    let symbol = match n.from {
        Role::Plant => "y",
        Role::Observer => "zhat",
        Role::Controller => "u",
        Role::Orchestrator | Role::Unspecified => "output",
    };
    let step = match n.lag {
        0 => "k".to_string(),
        lag => format!("k-{lag}"),
    };
    format!("the {}'s {symbol}_{step}", n.from.name())
}

/// The observer's inputs at point k, from the plant's outputs of k and the actuation held over
/// [t_k−1, t_k): the force the sensors measure (the true force without a force sensor), the
/// stiffness, the readings.
pub fn observer_input(
    plant: &PlantOutput,
    previous_actuation: f64,
    force_sensor: Option<usize>,
) -> ObserverInput {
    ObserverInput {
        force: plant.measured_force(force_sensor),
        stiffness: plant.stiffness,
        previous_actuation,
        readings: plant.readings,
    }
}

/// The controller's inputs at point k, from the observer's estimate and the plant's measured
/// force of k.
pub fn controller_input(
    plant: &PlantOutput,
    estimate: [f64; 4],
    force_sensor: Option<usize>,
) -> ControllerInput {
    ControllerInput {
        estimate,
        force: plant.measured_force(force_sensor),
    }
}

#[cfg(test)]
#[path = "tests/schedule.rs"]
mod tests;
