//! `design` and `run`: the CLI's `orchestrator design` and `orchestrator run`, with the
//! interpreter released while the tool works. A run steps on a thread of its own while the
//! calling thread waits, wakes every [`POLL`] to report progress and to let Python see a
//! Ctrl-C, and asks the run to stop (`orchestrator::plan::Stop`) when it does.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Mutex, PoisonError};
use std::time::Duration;

use orchestrator::launch::{self, Placement};
use orchestrator::plan::{KeptRows, Plan, Stop};
use orchestrator::progress::Watch;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::errors;
use crate::scenario::Scenario;

/// How often a waiting call wakes to report progress and check for Ctrl-C.
const POLL: Duration = Duration::from_millis(50);

/// Solves the controller and observer LMIs, certifies the sampled loop at the scenario's step
/// and checks the loop at rest on an FE line: `orchestrator design`. A loop that is not
/// certified is reported (not refused), as the CLI prints it.
#[pyfunction]
pub fn design<'py>(py: Python<'py>, scenario: &Scenario) -> PyResult<Bound<'py, PyDict>> {
    let (path, loaded) = (scenario.path().to_path_buf(), scenario.scenario.clone());
    let solved = py.detach(|| {
        errors::no_panic(errors::Kind::Design, || {
            launch::design(
                &path,
                loaded,
                orchestrator::sampled::Extent::AtStep,
                &Watch::silent(),
            )
            .map_err(errors::to_py)
        })
    })?;
    let launch::Checked {
        prepared,
        certificate,
        at_rest,
    } = solved;
    let out = PyDict::new(py);
    out.set_item("gains", gains(py, &prepared.gains)?)?;
    out.set_item("report_json", &prepared.design_json)?;
    out.set_item("solve_ms", prepared.solve_ms())?;
    out.set_item("certificate", certificate_dict(py, &certificate)?)?;
    out.set_item("at_rest", at_rest_dict(py, at_rest.as_ref())?)?;
    Ok(out)
}

/// Designs, checks and runs a scenario: `orchestrator run` (`mode` "in-process" or
/// "distributed", participants as local processes), recording to `record` and writing `csv`
/// if given. Returns the run table's columns (native-endian f64 bytes), the summary (JSON) and
/// how it ran. `progress(step, steps)` is called from the calling thread as the run goes.
#[pyfunction]
#[pyo3(signature = (scenario, mode, record = None, csv = None, uncertified = false, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    mode: &str,
    record: Option<PathBuf>,
    csv: Option<PathBuf>,
    uncertified: bool,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let placement = match mode {
        "in-process" => Placement::InProcess,
        "distributed" => Placement::Distributed(crate::local_participants()?),
        other => {
            return Err(PyValueError::new_err(format!(
                "mode = {other:?}: allowed are \"in-process\" and \"distributed\""
            )))
        }
    };
    let path = scenario.path().to_path_buf();
    let loaded = scenario.scenario.clone();
    let checked = py.detach(|| {
        errors::no_panic(errors::Kind::Design, || {
            launch::check(&path, loaded, uncertified, &Watch::silent()).map_err(errors::to_py)
        })
    })?;
    let prepared = &checked.prepared;
    let mut recorder = record
        .as_deref()
        .map(|r| launch::recorder(r, &path, prepared, &placement))
        .transpose()
        .map_err(errors::to_py)?;
    let stop = Stop::default();
    let kept = KeptRows::default();
    let plan = Plan {
        stop: Some(stop.clone()),
        keep_rows: Some(kept.clone()),
        ..Plan::default()
    };
    let steps = prepared.scenario.steps();
    let at = AtomicU64::new(0);
    let (outcome, recorded) = interruptible(
        py,
        || {
            let outcome = launch::run(
                prepared,
                &placement,
                &plan,
                csv.as_deref(),
                recorder.as_mut(),
                |k| at.store(k, Ordering::Relaxed),
            );
            // Closed whatever the outcome: an interrupted or failed run leaves a complete
            // file of the steps it made.
            (outcome, recorder.map(|r| r.finish()).transpose())
        },
        || (at.load(Ordering::Relaxed), steps),
        progress.as_ref(),
        &stop,
    )?;
    let (summary, how) = outcome.map_err(errors::to_py)?;
    let recorded = recorded.map_err(errors::to_py)?;
    let out = PyDict::new(py);
    out.set_item("columns", columns(py, &kept.take())?)?;
    out.set_item(
        "summary_json",
        serde_json::to_string(&summary).unwrap_or_default(),
    )?;
    out.set_item("mode", how)?;
    out.set_item("recording", recorded)?;
    out.set_item("solve_ms", prepared.solve_ms())?;
    out.set_item("certificate", certificate_dict(py, &checked.certificate)?)?;
    out.set_item("at_rest", at_rest_dict(py, checked.at_rest.as_ref())?)?;
    Ok(out)
}

/// Runs `work` on a thread of its own while this thread waits with the interpreter released,
/// waking every [`POLL`] to call `progress(done, total)` with `position()` and to let Python
/// see a Ctrl-C. Either raising asks `stop`; the error is raised once `work` has ended (it
/// stops at its next step, keeping what it wrote).
pub fn interruptible<R: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> R + Send,
    position: impl Fn() -> (u64, u64),
    progress: Option<&Bound<'_, PyAny>>,
    stop: &Stop,
) -> PyResult<R> {
    let (done, finished) = mpsc::channel::<()>();
    // Behind a lock to cross into the detached closure (a receiver is not Sync).
    let finished = Mutex::new(finished);
    let mut pending: Option<PyErr> = None;
    let outcome = std::thread::scope(|scope| {
        let worker = scope.spawn(move || {
            let outcome = work();
            // The waiting thread may have stopped listening: nothing to tell then.
            let _ = done.send(());
            outcome
        });
        loop {
            let over = py.detach(|| {
                let finished = finished.lock().unwrap_or_else(PoisonError::into_inner);
                !matches!(
                    finished.recv_timeout(POLL),
                    Err(mpsc::RecvTimeoutError::Timeout)
                )
            });
            if over {
                break;
            }
            if pending.is_some() {
                continue;
            }
            let reported = match progress {
                Some(callback) => callback.call1(position()).map(|_| ()),
                None => Ok(()),
            };
            if let Err(e) = reported.and_then(|()| py.check_signals()) {
                stop.request();
                pending = Some(e);
            }
        }
        worker.join()
    });
    let outcome =
        outcome.map_err(|payload| errors::panicked(errors::Kind::Run, payload.as_ref()))?;
    match pending {
        Some(e) => Err(e),
        None => {
            if let Some(callback) = progress {
                let (_, total) = position();
                callback.call1((total, total))?;
            }
            Ok(outcome)
        }
    }
}

/// The run table's columns (the CSV's header names), each as native-endian f64 bytes.
pub fn columns<'py>(py: Python<'py>, rows: &[Vec<f64>]) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (i, name) in orchestrator::csv::HEADER.split(',').enumerate() {
        let bytes: Vec<u8> = rows
            .iter()
            .flat_map(|r| r.get(i).copied().unwrap_or(f64::NAN).to_ne_bytes())
            .collect();
        out.set_item(name, PyBytes::new(py, &bytes))?;
    }
    Ok(out)
}

/// The gains every participant is instantiated with.
fn gains<'py>(py: Python<'py>, g: &orchestrator::Gains) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let controller = PyDict::new(py);
    controller.set_item("k", g.controller.k.to_vec())?;
    controller.set_item("k_actuator", g.controller.k_actuator)?;
    let resonators = g
        .controller
        .resonators
        .as_slice()
        .iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("omega", r.omega)?;
            d.set_item("k", r.k.to_vec())?;
            Ok(d)
        })
        .collect::<PyResult<Vec<_>>>()?;
    controller.set_item("resonators", resonators)?;
    out.set_item("controller", controller)?;
    let observer = PyDict::new(py);
    observer.set_item("form", g.observer.form().as_str())?;
    let l: Vec<Vec<f64>> = match g.observer {
        protocol::ObserverGains::Paper(l) => l.iter().map(|r| r.to_vec()).collect(),
        protocol::ObserverGains::Normalized(l) => vec![l.to_vec()],
        protocol::ObserverGains::Instrumented(cols) => cols.iter().map(|c| c.to_vec()).collect(),
    };
    observer.set_item("l", l)?;
    out.set_item("observer", observer)?;
    out.set_item("k_min", g.polytope.k_min)?;
    out.set_item("k_max", g.polytope.k_max)?;
    Ok(out)
}

fn certificate_dict<'py>(
    py: Python<'py>,
    c: &orchestrator::sampled::LoopCertificate,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = &c.certificate;
    d.set_item("step", c.step)?;
    d.set_item("certified", s.certified)?;
    d.set_item("contraction", s.contraction)?;
    d.set_item("spectral_radius", s.spectral_radius)?;
    d.set_item("worst_stiffness", s.worst_stiffness)?;
    d.set_item(
        "method",
        s.method.map(|m| match m {
            ::design::sampled::Method::Lyapunov => "lyapunov",
            ::design::sampled::Method::Sdp => "sdp",
        }),
    )?;
    d.set_item("states", s.states)?;
    d.set_item("sdp_stopped", s.sdp_stopped.clone())?;
    d.set_item("text", c.to_text())?;
    Ok(d)
}

fn at_rest_dict<'py>(
    py: Python<'py>,
    check: Option<&orchestrator::rest::RestCheck>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    check
        .map(|c| {
            let d = PyDict::new(py);
            d.set_item("stable", c.stable())?;
            d.set_item("text", c.to_text())?;
            Ok(d)
        })
        .transpose()
}
