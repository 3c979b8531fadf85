//! Participant runtime over Zenoh, shared by the plant, observer, controller and orchestrator.
//!
//! A [`Link`] is one Zenoh session bound to a run id and a role. Everything it receives (step
//! outputs, control, instantiation, liveliness) lands in one channel that the owner drains with
//! blocking receives, so a participant's step loop is a straight sequence of "wait for the input
//! of step k, compute, publish". The step itself travels in the data: the orchestrator is not on
//! the critical path of a step.
//!
//! Handshake: a participant declares `pac/<run>/alive/<role>`; the orchestrator sees all three,
//! sends each its `Instantiate`; the participant checks the protocol version, builds its unit,
//! declares its step subscriptions and the token `pac/<run>/subscribed/<role>`, waits until every
//! consumer of its outputs has declared theirs (so no step message can be lost to a subscription
//! still in flight), then answers `Ready`. `Control::START` begins the run.

pub mod affinity;
mod args;
pub mod cli;
pub mod copies;
mod envelope;
mod error;
mod handshake;
pub mod host;
mod link;
mod liveliness;
pub mod process;
pub mod relay;
pub mod ring;
pub mod service;
pub mod tags;
#[cfg(test)]
mod tests;

pub use args::{default_listen, router_config, SessionMode, ZenohArgs};
use error::zerr;
pub use error::RuntimeError;
pub use link::{
    close_session, open_router, open_session, FailureReporter, Link, RejectCounts,
    PARTICIPANT_TIMEOUT_MARGIN,
};
pub(crate) use link::{tagged_envelope, Incoming};
pub use process::{
    configure_loop_process, configure_process, configure_router_process, eprint_line, exit_code,
    finish,
};
pub use service::{run_args, serve};
pub use zenoh::Session;

use protocol::wire::{self, Role};

/// This machine's host name (for the Ready message and recordings).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_else(|_| "unknown".to_string())
}

/// Decodes a step message and checks that it is the expected step.
pub fn expect_step<M: prost::Message + Default>(
    bytes: &[u8],
    role: Role,
    key: &str,
    expected: u64,
    step_of: impl Fn(&M) -> u64,
) -> Result<M, RuntimeError> {
    let m: M = wire::decode(bytes)?;
    let got = step_of(&m);
    if got != expected {
        return Err(RuntimeError::OutOfOrder {
            role,
            key: key.to_string(),
            expected,
            got,
        });
    }
    Ok(m)
}
