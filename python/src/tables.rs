//! `compare`, `sweep` and `read_recording`: the CLI's tables and exports as rows for
//! DataFrames (the Python half builds them).

use std::path::PathBuf;

use orchestrator::recording::Recording;
use orchestrator::OrchestratorError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors;
use crate::scenario::Scenario;

/// `orchestrator compare`: each scenario (at its own speed, or at each of `speeds` km/h over
/// the same stretch of line) with its controller and with a passive pantograph. Returns the
/// table's lines and the full rows, as JSON. `progress(done, rows)` as rows finish; a Ctrl-C
/// stops it before the next row.
#[pyfunction]
#[pyo3(signature = (scenarios, speeds = None, progress = None))]
pub fn compare<'py>(
    py: Python<'py>,
    scenarios: Vec<PyRef<'py, Scenario>>,
    speeds: Option<Vec<f64>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<(String, String)> {
    let loaded: Vec<(PathBuf, protocol::Scenario)> = scenarios
        .iter()
        .map(|s| (s.path().to_path_buf(), s.scenario.clone()))
        .collect();
    let total = (loaded.len() * speeds.as_ref().map_or(1, Vec::len)) as u64;
    let watched = orchestrator::plan::Watched::default();
    let rows = crate::running::interruptible(
        py,
        || orchestrator::compare::compare_watched(&loaded, speeds.as_deref(), &watched),
        || (watched.finished() as u64, total),
        progress.as_ref(),
        &watched.stop,
    )?
    .map_err(errors::to_py)?;
    let lines = orchestrator::compare::table_lines(&rows);
    Ok((json(&lines), json(&rows)))
}

/// `orchestrator sweep`: every speed × gamma of the grid, each with its own design, run
/// distributed, at most `jobs` at a time, against the participant services at `connect`
/// (started here on loopback when None), each waiting at most `timeout` s for a peer (the
/// CLI's `--timeout`). `progress(done, cases)` as cases finish. Returns the rows as JSON.
#[pyfunction]
#[pyo3(signature = (scenario, speeds, gammas = None, jobs = 2, connect = None, timeout = None, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    py: Python<'_>,
    scenario: &Scenario,
    speeds: Vec<f64>,
    gammas: Option<Vec<f64>>,
    jobs: usize,
    connect: Option<Vec<String>>,
    timeout: Option<f64>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let defaults = runtime::ZenohArgs::default();
    let timeout = match timeout {
        Some(t) if t.is_finite() && t > 0.0 => t,
        Some(t) => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "timeout = {t}: allowed is a positive number of seconds"
            )))
        }
        None => defaults.timeout,
    };
    let (path, loaded) = (scenario.path().to_path_buf(), scenario.scenario.clone());
    let cases = py.detach(|| {
        errors::no_panic(errors::Kind::Design, || {
            let gammas = gammas.unwrap_or_else(|| vec![loaded.observer.gamma]);
            orchestrator::sweep::cases(&path, &loaded, &speeds, &gammas).map_err(errors::to_py)
        })
    })?;
    let (services, connect) = match connect {
        Some(endpoints) => (None, endpoints),
        None => {
            let services = orchestrator::services::LocalServices::start(&crate::bin_dir())
                .map_err(errors::to_py)?;
            let hub = services.hub.clone();
            (Some(services), vec![hub])
        }
    };
    let args = runtime::ZenohArgs {
        connect,
        timeout,
        ..defaults
    };
    let watched = orchestrator::plan::Watched::default();
    let total = cases.len() as u64;
    let outcomes = crate::running::interruptible(
        py,
        || orchestrator::sweep::run_cases_watched(&cases, jobs, &args, &watched),
        || (watched.finished() as u64, total),
        progress.as_ref(),
        &watched.stop,
    )?;
    drop(services);
    let rows = outcomes
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(errors::to_py)?;
    Ok(json(&rows))
}

/// `orchestrator export` and `inspect`: the run table of a recording (complete or cut short)
/// and what it says about its run.
#[pyfunction]
pub fn read_recording<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let read = py.detach(|| {
        errors::no_panic(errors::Kind::Recording, || {
            read_table(&path).map_err(errors::to_py)
        })
    })?;
    let (recording, rows, summary) = read;
    let out = PyDict::new(py);
    out.set_item("columns", crate::running::columns(py, &rows)?)?;
    out.set_item("scenario_toml", recording.scenario.to_toml_string())?;
    out.set_item("design_json", recording.design_json.clone())?;
    out.set_item("mode", recording.mode.clone())?;
    out.set_item("blas_kernel", recording.blas_kernel.clone())?;
    out.set_item("first_step", recording.first_step)?;
    out.set_item("resumed_from", recording.resumed_from.clone())?;
    out.set_item("complete", recording.complete)?;
    out.set_item("summary_json", json(&summary))?;
    Ok(out)
}

/// A recording, its run table and the summary of its steps.
fn read_table(
    path: &std::path::Path,
) -> Result<(Recording, Vec<Vec<f64>>, orchestrator::Summary), OrchestratorError> {
    let recording = Recording::open(path)?;
    let samples = recording.samples()?;
    let mut summary = orchestrator::SummaryBuilder::new(&recording.scenario);
    if let Some(i) = orchestrator::recorded::instantiation(&recording)? {
        let g = orchestrator::recorded::gains_of(&i);
        summary = summary.with_design_bounds(g.polytope.k_min, g.polytope.k_max);
    }
    for s in &samples {
        summary.add(s);
    }
    let rows = samples
        .iter()
        .map(orchestrator::csv::RunTable::row_of)
        .collect();
    Ok((recording, rows, summary.finish()))
}

fn json<T: serde::Serialize>(value: &T) -> String {
    // The tool's rows are plain numbers and strings: serialising them cannot fail.
    serde_json::to_string(value).unwrap_or_default()
}
