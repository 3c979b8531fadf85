//! The runtime's one error type.

use std::path::PathBuf;

use protocol::wire::{self, Role};

/// Errors of the participant runtime.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("zenoh: {0}")]
    Zenoh(#[source] zenoh::Error),
    /// A Zenoh session could not be opened; its error, shared by every run that needed it.
    #[error("zenoh: {message}")]
    Session { message: String },
    #[error("the Zenoh session closed")]
    SessionClosed,
    #[error("no message on {key}")]
    NoMessage { key: String },
    /// Session options that do not go together (a command-line mistake).
    #[error("{message}")]
    Options { message: String },
    #[error("zenoh configuration {key} = {value}: {source}")]
    ConfigValue {
        key: String,
        value: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("cannot find this executable: {0}")]
    Executable(#[source] std::io::Error),
    /// A run output (CSV, recording) that cannot be written: bad output, exit 2 as in-process.
    #[error("{0}")]
    Output(String),
    #[error("{}: invalid Zenoh configuration: {message}", path.display())]
    Config { path: PathBuf, message: String },
    #[error("{}: invalid message keys file: {message}", path.display())]
    Keys { path: PathBuf, message: String },
    #[error("timed out after {seconds} s waiting for {what}")]
    Timeout { what: String, seconds: f64 },
    #[error("{role} speaks protocol version {theirs}, this {us} speaks {ours}: refused")]
    Version {
        role: Role,
        us: Role,
        theirs: u32,
        ours: u32,
    },
    #[error("{role} refused to run: {reason}")]
    Refused { role: Role, reason: String },
    /// The orchestrator was asked to stop the run (its caller's Ctrl-C).
    #[error("interrupted at step {step}")]
    Interrupted { step: u64 },
    #[error("run terminated by the orchestrator: {reason}")]
    Terminated { reason: String },
    #[error("{role} failed at step {step}: {message}")]
    Failure {
        role: Role,
        step: u64,
        message: String,
    },
    #[error("{role} left the run")]
    Lost { role: Role },
    #[error("role {role} of run {run} is already taken by participant {by}: refused")]
    RoleTaken { role: Role, run: String, by: String },
    #[error("step {step}: timed out after {seconds} s (the step timeout) waiting for {what}")]
    StepTimeout {
        what: String,
        step: u64,
        seconds: f64,
    },
    #[error("wire: {0}")]
    Wire(#[from] wire::WireError),
    #[error(transparent)]
    Step(#[from] protocol::StepError),
    #[error("{role} sent step {got} on {key}, expected step {expected}")]
    OutOfOrder {
        role: Role,
        key: String,
        expected: u64,
        got: u64,
    },
}

pub(crate) fn zerr(e: zenoh::Error) -> RuntimeError {
    RuntimeError::Zenoh(e)
}
