//! `pac_cosim._native`: the Rust half of the `pac_cosim` Python package. It calls the same
//! library functions as the `orchestrator` command line (`orchestrator::launch`, `compare`,
//! `sweep`, `recording`), so a run from Python is the CLI's run: the same design, the same
//! schedule, the same recorded bytes. The Python half (`python/pac_cosim/__init__.py`) turns
//! its results into numpy arrays and pandas DataFrames.

use std::path::PathBuf;

use pyo3::prelude::*;

mod errors;
mod running;
mod scenario;
mod tables;

/// Where the participant binaries (`plant`, `observer`, `controller`) are: `PAC_BIN_DIR`, or
/// else the release directory of the checkout this package was built from.
pub fn bin_dir() -> PathBuf {
    std::env::var_os("PAC_BIN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target/release")))
}

/// Plant, observer and controller as local processes, on the CPU `orchestrator run` picks.
pub fn local_participants() -> PyResult<orchestrator::distributed::Participants> {
    let cpu = runtime::affinity::LoopCpu::Auto
        .resolve()
        .map_err(|e| errors::to_py(e.into()))?;
    let mut participants = orchestrator::distributed::Participants::local(cpu);
    if let orchestrator::distributed::Participants::Local { bin_dir: dir, .. } = &mut participants {
        *dir = bin_dir();
    }
    Ok(participants)
}

#[pyfunction(name = "bin_dir")]
fn bin_dir_py() -> PathBuf {
    bin_dir()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // What every orchestrator process does first: Zenoh's runtime threads, logging, and
    // OpenBLAS on the caller's thread (the design solves controller and observer side by side).
    runtime::configure_process();
    design::single_threaded_blas();
    errors::register(m)?;
    m.add_class::<scenario::Scenario>()?;
    m.add_function(wrap_pyfunction!(running::design, m)?)?;
    m.add_function(wrap_pyfunction!(running::run, m)?)?;
    m.add_function(wrap_pyfunction!(tables::compare, m)?)?;
    m.add_function(wrap_pyfunction!(tables::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(tables::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(bin_dir_py, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PROTOCOL_VERSION", protocol::wire::PROTOCOL_VERSION)?;
    m.add("CSV_HEADER", orchestrator::csv::HEADER)?;
    m.add("CSV_UNITS", orchestrator::csv::UNITS.to_vec())?;
    Ok(())
}
