//! The wire format: protobuf messages (`proto/pac/v1/pac.proto`), key expressions scoped by a run
//! id, the protocol version, and the one encode/decode entry point.
//!
//! The bytes that cross Zenoh are exactly what a recording stores; [`DESCRIPTOR_SET`] is the
//! schema a recording carries for them.

use prost::Message;

use crate::gains::{
    ControllerGains, ObserverGains, ObserverIntegration, Resonator, Resonators, MAX_RESONATORS,
};
use crate::scenario::{ObserverForm, Scenario};

/// Generated protobuf types of package `pac.v1`.
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/pac.v1.rs"));
}

pub use pb::Role;

/// Version of the wire protocol; a peer of another version is refused by name.
/// Version 2 added the [`pb::Envelope`] attachment and per-session liveliness tokens; version 3
/// the step messages around the loop as [`pb::StepBundle`]s (three deliveries per step), the
/// orchestrator's batched copies ([`pb::OutputCopies`]) instead of its per-step copy of every
/// output, and `COMMAND_SALVAGE`; version 4 the observer's exact integration
/// (`Instantiate.observer_integration`), which a participant of version 3 would not run;
/// version 5 the gains as typed messages ([`pb::ControllerGains`], [`pb::ObserverGains`])
/// instead of positional lists (recordings of earlier versions are still read from those).
pub const PROTOCOL_VERSION: u32 = 5;

/// The encoded `google.protobuf.FileDescriptorSet` of `pac/v1/pac.proto`.
pub const DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/pac_descriptor.bin"));

/// Errors of decoding wire data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("cannot decode {message} from {len} bytes: {reason}")]
    Decode {
        message: &'static str,
        len: usize,
        reason: String,
    },
    #[error("{message}: {reason}")]
    Invalid {
        message: &'static str,
        reason: String,
    },
}

/// Encodes any wire message.
pub fn encode<M: Message>(message: &M) -> Vec<u8> {
    message.encode_to_vec()
}

/// Decodes a wire message of type `M`.
pub fn decode<M: Message + Default>(bytes: &[u8]) -> Result<M, WireError> {
    M::decode(bytes).map_err(|e| WireError::Decode {
        message: std::any::type_name::<M>()
            .rsplit("::")
            .next()
            .unwrap_or("message"),
        len: bytes.len(),
        reason: e.to_string(),
    })
}

/// The envelope (Zenoh attachment) of run `run`'s messages; `to` addresses one session.
pub fn envelope(run: &str, to: &str) -> Vec<u8> {
    encode(&pb::Envelope {
        protocol_version: PROTOCOL_VERSION,
        run_id: run.to_string(),
        to: to.to_string(),
        tags: Vec::new(),
    })
}

/// The bytes a message's authentication tag covers: a domain label with the protocol version,
/// the key expression (which names the run), the envelope's `to` and the payload, each
/// length-prefixed so that no two messages share an input.
pub fn tag_input(key: &str, to: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(32 + key.len() + to.len() + payload.len());
    out.extend_from_slice(format!("pac tag v{PROTOCOL_VERSION}\0").as_bytes());
    for part in [key.as_bytes(), to.as_bytes(), payload] {
        out.extend_from_slice(&(part.len() as u64).to_le_bytes());
        out.extend_from_slice(part);
    }
    out
}

/// The role whose message a key carries: the orchestrator publishes the control and every
/// Instantiate (`pac/<run>/<role>/instantiate` names its receiver); every other key of a run
/// names its sender (`pac/<run>/<role>/out`, `/ready`, `/failure`, `/checkpoint`).
pub fn sender_of(key: &str) -> Option<Role> {
    if key.ends_with("/control") || key.ends_with("/instantiate") {
        return Some(Role::Orchestrator);
    }
    keys::role_in(key)
}

/// The plant's outputs of a step message, checked: four state values, and as many sensor
/// readings as the scenario declares (`sensors`).
pub fn plant_output(
    m: &pb::PlantOutput,
    sensors: usize,
) -> Result<crate::signals::PlantOutput, WireError> {
    let invalid = |reason: String| WireError::Invalid {
        message: "PlantOutput",
        reason,
    };
    let state: [f64; 4] = m.state.as_slice().try_into().map_err(|_| {
        invalid(format!(
            "{} state values at step {}, expected 4",
            m.state.len(),
            m.step
        ))
    })?;
    let readings = crate::signals::Readings::from_slice(&m.measurement)
        .filter(|r| r.len() == sensors)
        .ok_or_else(|| {
            invalid(format!(
                "{} measurements at step {}, the scenario declares {sensors} sensors",
                m.measurement.len(),
                m.step
            ))
        })?;
    Ok(crate::signals::PlantOutput {
        position: m.position,
        stiffness: m.stiffness,
        force: m.force,
        state,
        readings,
        actuator_force: m.actuator_force,
    })
}

/// Why a received message was dropped unread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// No envelope, or one that does not decode (garbage, or a peer of protocol version 1).
    NoEnvelope,
    /// An envelope of another protocol version.
    OtherVersion,
    /// An envelope of another run id.
    OtherRun,
    /// A step message that does not decode.
    Undecodable,
    /// A step message of a step other than the one expected (a stale or forged duplicate).
    UnexpectedStep,
    /// In a secured run, a message without a valid tag from its sender for this receiver (a
    /// forgery by a peer that holds other credentials, or a tampered message).
    Unauthenticated,
}

impl Rejection {
    pub const COUNT: usize = 6;
    pub const ALL: [Rejection; Rejection::COUNT] = [
        Rejection::NoEnvelope,
        Rejection::OtherVersion,
        Rejection::OtherRun,
        Rejection::Undecodable,
        Rejection::UnexpectedStep,
        Rejection::Unauthenticated,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Rejection::NoEnvelope => "without envelope",
            Rejection::OtherVersion => "of another protocol version",
            Rejection::OtherRun => "of another run",
            Rejection::Undecodable => "undecodable",
            Rejection::UnexpectedStep => "of an unexpected step",
            Rejection::Unauthenticated => "without a valid tag",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

/// Checks a message's envelope against run `run`: Ok(to) for the run's own messages, with the
/// session they are addressed to (empty: everybody). `expected` is `envelope(run, "")`, compared
/// first so that the common case costs one memcmp.
pub fn open_envelope(
    attachment: Option<&[u8]>,
    expected: &[u8],
    run: &str,
) -> Result<String, Rejection> {
    let bytes = attachment.ok_or(Rejection::NoEnvelope)?;
    if bytes == expected {
        return Ok(String::new());
    }
    let e: pb::Envelope = decode(bytes).map_err(|_| Rejection::NoEnvelope)?;
    if e.protocol_version != PROTOCOL_VERSION {
        Err(Rejection::OtherVersion)
    } else if e.run_id != run {
        Err(Rejection::OtherRun)
    } else {
        Ok(e.to)
    }
}

impl Role {
    /// Lower-case name used in key expressions and messages.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Observer => "observer",
            Role::Controller => "controller",
            Role::Orchestrator => "orchestrator",
            Role::Unspecified => "unspecified",
        }
    }

    /// The three stepped participants.
    pub const PARTICIPANTS: [Role; 3] = [Role::Plant, Role::Observer, Role::Controller];
}

/// The role as messages name it: its key name, and "a participant" when it is not known.
impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Role::Unspecified => f.write_str("a participant"),
            role => f.write_str(role.name()),
        }
    }
}

/// Key expressions of a run: everything lives under `pac/<run>/`.
pub mod keys {
    use super::Role;

    /// Liveliness token of a participant that is up (before instantiation): one per session
    /// (`id` is its Zenoh id), so two sessions claiming one role are told apart.
    pub fn alive(run: &str, role: Role, id: &str) -> String {
        format!("pac/{run}/alive/{}/{id}", role.name())
    }

    /// The liveliness tokens of every session claiming `role`.
    pub fn alive_role(run: &str, role: Role) -> String {
        format!("pac/{run}/alive/{}/*", role.name())
    }

    /// All liveliness tokens of a run.
    pub fn alive_any(run: &str) -> String {
        format!("pac/{run}/alive/**")
    }

    /// The session id in an `alive` token key.
    pub fn session_in_alive(key: &str) -> Option<&str> {
        let mut parts = key.rsplitn(3, '/');
        let id = parts.next()?;
        let _role = parts.next()?;
        parts.next()?.ends_with("/alive").then_some(id)
    }

    /// Liveliness token of a participant whose step subscriptions are declared.
    pub fn subscribed(run: &str, role: Role) -> String {
        format!("pac/{run}/subscribed/{}", role.name())
    }

    pub fn subscribed_any(run: &str) -> String {
        format!("pac/{run}/subscribed/*")
    }

    /// Liveliness token of the plant once it has started stepping.
    pub fn started(run: &str) -> String {
        format!("pac/{run}/started/plant")
    }

    pub fn instantiate(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/instantiate", role.name())
    }

    pub fn ready(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/ready", role.name())
    }

    pub fn ready_any(run: &str) -> String {
        format!("pac/{run}/*/ready")
    }

    pub fn control(run: &str) -> String {
        format!("pac/{run}/control")
    }

    pub fn failure(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/failure", role.name())
    }

    pub fn failure_any(run: &str) -> String {
        format!("pac/{run}/*/failure")
    }

    /// Per-step outputs of a participant.
    pub fn output(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/out", role.name())
    }

    /// A participant's step bundles to its successor around the loop
    /// ([`super::pb::StepBundle`]).
    pub fn step(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/step", role.name())
    }

    /// A participant's batches of the orchestrator's copies of step outputs
    /// ([`super::pb::OutputCopies`]).
    pub fn copies(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/copies", role.name())
    }

    /// A participant's checkpoints (only published when the run checkpoints).
    pub fn checkpoint(run: &str, role: Role) -> String {
        format!("pac/{run}/{}/checkpoint", role.name())
    }

    /// The role named in a key `pac/<run>/<role>/...` or `pac/<run>/<kind>/<role>`.
    pub fn role_in(key: &str) -> Option<Role> {
        key.split('/').find_map(|part| match part {
            "plant" => Some(Role::Plant),
            "observer" => Some(Role::Observer),
            "controller" => Some(Role::Controller),
            "orchestrator" => Some(Role::Orchestrator),
            _ => None,
        })
    }
}

/// Most observer RK4 substeps per communication step a participant accepts (the RK4 integration
/// of older recordings; more is garbage that would stall the observer).
pub const MAX_OBSERVER_SUBSTEPS: u32 = 10_000;

/// What a participant receives before it can run: the scenario and the design.
#[derive(Debug, Clone, PartialEq)]
pub struct Instantiation {
    pub run_id: String,
    pub scenario: Scenario,
    pub k_min: f64,
    pub k_max: f64,
    pub controller: ControllerGains,
    pub observer: ObserverGains,
    pub observer_integration: ObserverIntegration,
    /// Checkpoint every this many steps, 0 for never (see [`is_checkpoint`]).
    pub checkpoint_every: u64,
    /// A resumed run: where it starts and this participant's state there.
    pub resume: Option<ResumePoint>,
    /// The hosting hint for participant services (`loop_slot` in the schema; 0: none).
    pub loop_slot: u32,
    /// The hosting hint for participant services (`rendezvous` in the schema; empty: none).
    pub rendezvous: Vec<String>,
}

/// The step a resumed run starts at and one participant's checkpointed state of that step.
#[derive(Debug, Clone, PartialEq)]
pub struct ResumePoint {
    pub step: u64,
    /// The participant's snapshot values ([`checkpoint_state`]).
    pub state: Vec<f64>,
}

/// Whether communication point `k` of a run of `steps` steps takes a checkpoint: every
/// `every`-th point strictly inside the run (at 0 nothing has happened, at N nothing is left).
#[inline]
#[allow(clippy::manual_is_multiple_of)] // is_multiple_of needs Rust 1.87; the MSRV is 1.85
pub fn is_checkpoint(every: u64, k: u64, steps: u64) -> bool {
    every != 0 && k > 0 && k < steps && k % every == 0
}

/// A snapshot as the bytes of `Checkpoint.state`: little-endian f64, bit for bit.
pub fn state_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The snapshot values of a checkpoint of step `step`: whole f64 values, all finite, the
/// first the step counter (which must be `step`).
#[allow(clippy::manual_is_multiple_of)] // is_multiple_of needs Rust 1.87; the MSRV is 1.85
pub fn checkpoint_state(step: u64, bytes: &[u8]) -> Result<Vec<f64>, WireError> {
    let invalid = |reason: String| WireError::Invalid {
        message: "Checkpoint",
        reason,
    };
    if bytes.is_empty() || bytes.len() % 8 != 0 {
        return Err(invalid(format!(
            "state of {} bytes: expected a non-empty whole number of f64 values",
            bytes.len()
        )));
    }
    let values: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|c| {
            let mut w = [0u8; 8];
            w.copy_from_slice(c);
            f64::from_le_bytes(w)
        })
        .collect();
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(invalid(format!(
            "state[{i}] = {}: must be finite",
            values[i]
        )));
    }
    // The snapshots count steps in an f64: exact up to 2^53.
    if values[0] != step as f64 {
        return Err(invalid(format!(
            "state of step {} where step {step} was expected",
            values[0]
        )));
    }
    Ok(values)
}

impl Instantiation {
    pub fn to_message(&self) -> pb::Instantiate {
        pb::Instantiate {
            protocol_version: PROTOCOL_VERSION,
            run_id: self.run_id.clone(),
            scenario_toml: self.scenario.to_toml_string(),
            k_min: self.k_min,
            k_max: self.k_max,
            controller_gain: Vec::new(),
            observer_form: String::new(),
            observer_gain: Vec::new(),
            controller: Some(controller_message(&self.controller)),
            observer: Some(observer_message(&self.observer)),
            observer_substeps: self.observer_integration.substeps(),
            observer_integration: self.observer_integration.as_str().to_string(),
            checkpoint_every: self.checkpoint_every,
            resume_step: self.resume.as_ref().map_or(0, |r| r.step),
            resume_state: self
                .resume
                .as_ref()
                .map_or_else(Vec::new, |r| state_bytes(&r.state)),
            loop_slot: self.loop_slot,
            rendezvous: self.rendezvous.clone(),
        }
    }

    /// The first communication point this participant steps (0 unless resumed).
    pub fn start_step(&self) -> u64 {
        self.resume.as_ref().map_or(0, |r| r.step)
    }

    /// Checks and converts a received instantiation (the version is checked by the caller, so
    /// that it can answer with its own version).
    pub fn from_message(m: &pb::Instantiate) -> Result<Instantiation, WireError> {
        let invalid = |reason: String| WireError::Invalid {
            message: "Instantiate",
            reason,
        };
        let scenario = Scenario::from_toml_str(&m.scenario_toml, std::path::Path::new("<wire>"))
            .map_err(|e| invalid(format!("scenario: {e}")))?;
        let (controller, observer) = match (&m.controller, &m.observer) {
            (Some(c), Some(o)) => (
                controller_from_message(c).map_err(invalid)?,
                observer_from_message(o).map_err(invalid)?,
            ),
            (None, None) => positional_gains(m).map_err(invalid)?,
            _ => {
                return Err(invalid(
                    "controller and observer gains: both or neither (protocol version 4 and \
                     earlier: the positional lists)"
                        .into(),
                ))
            }
        };
        if observer.form() != scenario.observer.form {
            return Err(invalid(format!(
                "observer gains of form `{}` for a scenario of form `{}`",
                observer.form().as_str(),
                scenario.observer.form.as_str()
            )));
        }
        // Name the first bad value, so a peer sending garbage can be told what it got wrong.
        let mut controller_values = controller.k.to_vec();
        controller_values.extend(controller.k_actuator);
        for r in controller.resonators.as_slice() {
            controller_values.extend([r.omega, r.k[0], r.k[1]]);
        }
        let gains = [
            ("controller_gain", controller_values),
            ("observer_gain", observer.flat()),
        ];
        for (field, values) in gains {
            if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                return Err(invalid(format!(
                    "{field}[{i}] = {}: must be finite",
                    values[i]
                )));
            }
        }
        if !(m.k_min.is_finite() && m.k_min > 0.0) {
            return Err(invalid(format!(
                "k_min = {}: must be finite and > 0",
                m.k_min
            )));
        }
        if !(m.k_max.is_finite() && m.k_max >= m.k_min) {
            return Err(invalid(format!(
                "k_max = {}: must be finite and >= k_min = {}",
                m.k_max, m.k_min
            )));
        }
        let observer_integration = match m.observer_integration.as_str() {
            "exact" => ObserverIntegration::Exact,
            "" | "rk4" if m.observer_substeps > MAX_OBSERVER_SUBSTEPS => {
                return Err(invalid(format!(
                    "observer_substeps = {}: at most {MAX_OBSERVER_SUBSTEPS}",
                    m.observer_substeps
                )))
            }
            "" | "rk4" => ObserverIntegration::Rk4 {
                substeps: m.observer_substeps.max(1),
            },
            other => {
                return Err(invalid(format!(
                    "observer_integration = `{other}`: expected `exact` or `rk4`"
                )))
            }
        };
        let resume = match (m.resume_step, m.resume_state.is_empty()) {
            (0, true) => None,
            (0, false) => return Err(invalid("resume_state without resume_step".into())),
            (step, _) if step >= scenario.steps() => {
                return Err(invalid(format!(
                    "resume_step = {step}: must be below the run's {} steps",
                    scenario.steps()
                )))
            }
            (step, _) => Some(ResumePoint {
                step,
                state: checkpoint_state(step, &m.resume_state)
                    .map_err(|e| invalid(format!("resume_state: {e}")))?,
            }),
        };
        Ok(Instantiation {
            run_id: m.run_id.clone(),
            scenario,
            k_min: m.k_min,
            k_max: m.k_max,
            controller,
            observer,
            observer_integration,
            checkpoint_every: m.checkpoint_every,
            resume,
            loop_slot: m.loop_slot,
            rendezvous: m.rendezvous.clone(),
        })
    }

    pub fn observer_form(&self) -> ObserverForm {
        self.observer.form()
    }
}

#[cfg(test)]
#[path = "tests/wire.rs"]
mod tests;

fn controller_message(c: &ControllerGains) -> pb::ControllerGains {
    pb::ControllerGains {
        k: c.k.to_vec(),
        k_actuator: c.k_actuator,
        resonators: c
            .resonators
            .as_slice()
            .iter()
            .map(|r| pb::Resonator {
                omega: r.omega,
                k_r: r.k[0],
                k_r_dot: r.k[1],
            })
            .collect(),
    }
}

fn observer_message(o: &ObserverGains) -> pb::ObserverGains {
    use pb::observer_gains::Form;
    let gain = |l: &[f64; 4]| pb::ObserverGain { l: l.to_vec() };
    let form = match o {
        ObserverGains::Paper([l1, l2]) => Form::Paper(pb::PaperObserverGains {
            l1: Some(gain(l1)),
            l2: Some(gain(l2)),
        }),
        ObserverGains::Normalized(l) => Form::Normalized(gain(l)),
        ObserverGains::Instrumented(columns) => Form::Instrumented(pb::InstrumentedObserverGains {
            columns: columns.iter().map(gain).collect(),
        }),
    };
    pb::ObserverGains { form: Some(form) }
}

fn controller_from_message(c: &pb::ControllerGains) -> Result<ControllerGains, String> {
    let k: [f64; 5] =
        c.k.as_slice()
            .try_into()
            .map_err(|_| format!("controller K: {} values, expected 5", c.k.len()))?;
    let list: Vec<Resonator> = c
        .resonators
        .iter()
        .map(|r| Resonator {
            omega: r.omega,
            k: [r.k_r, r.k_r_dot],
        })
        .collect();
    let resonators = Resonators::new(&list).ok_or_else(|| {
        format!(
            "{} controller resonators, at most {MAX_RESONATORS}",
            list.len()
        )
    })?;
    if !resonators.is_empty() && c.k_actuator.is_none() {
        return Err(
            "controller resonators without K_actuator (a catenary-aware design has both)".into(),
        );
    }
    Ok(ControllerGains {
        k,
        k_actuator: c.k_actuator,
        resonators,
    })
}

fn observer_from_message(o: &pb::ObserverGains) -> Result<ObserverGains, String> {
    use pb::observer_gains::Form;
    let four = |g: Option<&pb::ObserverGain>, what: &str| -> Result<[f64; 4], String> {
        let l = g.map_or(&[][..], |g| g.l.as_slice());
        l.try_into()
            .map_err(|_| format!("observer gain {what}: {} values, expected 4", l.len()))
    };
    match &o.form {
        Some(Form::Paper(p)) => Ok(ObserverGains::Paper([
            four(p.l1.as_ref(), "L1")?,
            four(p.l2.as_ref(), "L2")?,
        ])),
        Some(Form::Normalized(l)) => Ok(ObserverGains::Normalized(four(Some(l), "L")?)),
        Some(Form::Instrumented(i)) => {
            if i.columns.len() != 5 {
                return Err(format!(
                    "instrumented observer gain: {} columns, expected 5",
                    i.columns.len()
                ));
            }
            let column = |j: usize| four(Some(&i.columns[j]), &format!("column {j}"));
            Ok(ObserverGains::Instrumented([
                column(0)?,
                column(1)?,
                column(2)?,
                column(3)?,
                column(4)?,
            ]))
        }
        None => Err("observer gains without a form".into()),
    }
}

/// The gains of an Instantiate of protocol version 4 or earlier: positional lists.
fn positional_gains(m: &pb::Instantiate) -> Result<(ControllerGains, ObserverGains), String> {
    let cg = &m.controller_gain;
    let resonators: Vec<Resonator> = cg
        .get(6..)
        .unwrap_or_default()
        .chunks(3)
        .map(|c| Resonator {
            omega: c[0],
            k: [
                c.get(1).copied().unwrap_or(0.0),
                c.get(2).copied().unwrap_or(0.0),
            ],
        })
        .collect();
    let controller = match (cg.len(), Resonators::new(&resonators)) {
        (5, _) => ControllerGains {
            k: [cg[0], cg[1], cg[2], cg[3], cg[4]],
            k_actuator: None,
            resonators: Resonators::default(),
        },
        (n, Some(resonators)) if n >= 6 && (n - 6) % 3 == 0 => ControllerGains {
            k: [cg[0], cg[1], cg[2], cg[3], cg[4]],
            k_actuator: Some(cg[5]),
            resonators,
        },
        (n, _) => {
            return Err(format!(
                "{n} controller gains, expected 5 (or 6 with K_actuator, plus 3 per \
                 resonator, at most {MAX_RESONATORS})"
            ))
        }
    };
    let g = &m.observer_gain;
    let form = match m.observer_form.as_str() {
        "paper" => Some(ObserverForm::Paper),
        "normalized" => Some(ObserverForm::Normalized),
        "instrumented" => Some(ObserverForm::Instrumented),
        _ => None,
    };
    let observer = form
        .and_then(|f| ObserverGains::from_flat(f, g))
        .ok_or_else(|| {
            format!(
                "observer form `{}` with {} gains (paper: 8, normalized: 4, instrumented: 20)",
                m.observer_form,
                g.len()
            )
        })?;
    Ok((controller, observer))
}
