//! The package's exceptions: one class per kind of error, each carrying the command line's
//! message (what `orchestrator` prints after `error: `) and its exit code.

use orchestrator::OrchestratorError;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;

pyo3::create_exception!(
    pac_cosim,
    PacError,
    PyException,
    "Base of the package's errors; `exit_code` is what the CLI exits with for the same error."
);
pyo3::create_exception!(
    pac_cosim,
    ScenarioError,
    PacError,
    "A scenario that does not parse or validate (the file, the key and the allowed range)."
);
pyo3::create_exception!(
    pac_cosim,
    DesignError,
    PacError,
    "A design refused: LMIs infeasible, the sampled loop not certified, or unstable at rest."
);
pyo3::create_exception!(
    pac_cosim,
    RunError,
    PacError,
    "A run that failed while stepping (a participant failed, left or timed out)."
);
pyo3::create_exception!(
    pac_cosim,
    RecordingError,
    PacError,
    "A recording, CSV or other file that cannot be read or written."
);

/// The kind of an error: which exception class carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Scenario,
    Design,
    Run,
    Recording,
}

impl Kind {
    pub fn of(e: &OrchestratorError) -> Kind {
        use OrchestratorError as E;
        match e {
            E::Scenario(_) | E::Usage { .. } | E::LoopCpu(_) => Kind::Scenario,
            E::Design { .. }
            | E::Uncertified { .. }
            | E::UnstableAtRest { .. }
            | E::Resolve { .. }
            | E::Certificate { .. } => Kind::Design,
            E::Output { .. }
            | E::Input { .. }
            | E::Csv { .. }
            | E::Plot { .. }
            | E::Recording { .. }
            | E::Differs { .. }
            | E::Exists { .. } => Kind::Recording,
            E::SweepPoint { source, .. } => Kind::of(source),
            _ => Kind::Run,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Kind::Scenario => "scenario",
            Kind::Design => "design",
            Kind::Run => "run",
            Kind::Recording => "recording",
        }
    }
}

/// The exception of an error of the tool. An interrupted run is Python's own
/// `KeyboardInterrupt` (the caller pressed Ctrl-C); its message says where the run stopped.
pub fn to_py(e: OrchestratorError) -> PyErr {
    if let OrchestratorError::Interrupted { .. } = e {
        return PyKeyboardInterrupt::new_err(e.to_string());
    }
    exception(Kind::of(&e), e.to_string(), e.exit_code())
}

/// An exception of `kind` with `message` and the CLI's `exit_code`.
pub fn exception(kind: Kind, message: String, exit_code: u8) -> PyErr {
    let err = match kind {
        Kind::Scenario => ScenarioError::new_err(message),
        Kind::Design => DesignError::new_err(message),
        Kind::Run => RunError::new_err(message),
        Kind::Recording => RecordingError::new_err(message),
    };
    Python::attach(|py| {
        let value = err.value(py);
        // Setting attributes on a fresh exception instance cannot fail.
        let _ = value.setattr("exit_code", exit_code);
        let _ = value.setattr("kind", kind.name());
    });
    err
}

/// Runs `f`, a panic of the tool (a bug) becoming an exception of `kind` that says so, rather
/// than crossing into Python.
pub fn no_panic<R>(kind: Kind, f: impl FnOnce() -> PyResult<R>) -> PyResult<R> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|payload| Err(panicked(kind, payload.as_ref())))
}

/// The exception of a panic with `payload`.
pub fn panicked(kind: Kind, payload: &(dyn std::any::Any + Send)) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into());
    exception(
        kind,
        format!("internal error, please report it: the tool panicked: {message}"),
        1,
    )
}

/// A scenario error (the CLI exits with 2).
pub fn scenario(e: protocol::ScenarioError) -> PyErr {
    to_py(OrchestratorError::Scenario(e))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PacError", py.get_type::<PacError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("DesignError", py.get_type::<DesignError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    Ok(())
}
