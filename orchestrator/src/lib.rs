//! The orchestrator: designs the controller and observer of a scenario, runs the closed loop,
//! writes the run CSV and figures, and benchmarks.

pub mod bench;
pub mod certs;
pub mod compare;
pub mod csv;
pub mod distributed;
pub mod engine;
pub mod in_process;
pub mod launch;
pub mod plan;
pub mod plot;
pub mod progress;
pub mod recorded;
pub mod recording;
pub mod reference;
pub mod replay;
pub mod rest;
pub mod resume;
pub mod sampled;
pub mod scene;
pub mod services;
pub mod sink;
pub mod socket_ring;
pub mod spectrum;
pub mod structure;
pub mod summary;
pub mod sweep;
pub mod sweep_bench;
pub mod validate;

use std::path::{Path, PathBuf};

use protocol::{Scenario, ScenarioError, StepError};

pub use engine::{Engine, Gains, Sample};
pub use summary::{Summary, SummaryBuilder};

#[derive(Debug, thiserror::Error)]
pub enum OrchestratorError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    LoopCpu(#[from] runtime::affinity::CpuNotAllowed),
    #[error("{}: {source}", scenario.display())]
    Design {
        scenario: PathBuf,
        // Boxed: the design error carries whole check reports, and every Result pays its size.
        source: Box<design::DesignError>,
    },
    #[error("run failed: {0}")]
    Step(#[from] StepError),
    /// The run was asked to stop ([`plan::Stop`]); what it had written is kept.
    #[error("interrupted at step {step}")]
    Interrupted { step: u64 },
    #[error("{}: cannot write: {source}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot read: {source}", path.display())]
    Input {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: cannot draw the figure: {message}", path.display())]
    Plot { path: PathBuf, message: String },
    #[error("cannot start {}: {source} (the participants are built with `cargo build --release --workspace`; PAC_BIN_DIR overrides where they are looked up)", program.display())]
    Spawn {
        program: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Recording { path: PathBuf, message: String },
    #[error("sweep point {speed_kmh} km/h, gamma {gamma} (run {run}): {source}")]
    SweepPoint {
        speed_kmh: f64,
        gamma: f64,
        run: String,
        source: Box<OrchestratorError>,
    },
    #[error("cannot install the signal handlers: {0}")]
    Signals(std::io::Error),
    /// `orchestrator view`: rerun missing, or it failed.
    #[error("rerun ({}): {message}", program.display())]
    Viewer { program: PathBuf, message: String },
    #[error("{}: the replay differs from the recording, first on {topic} at step {step}", path.display())]
    Differs {
        path: PathBuf,
        topic: String,
        step: u64,
    },
    #[error("{}: the recorded scenario solved again here is not the recorded design: {summary}", path.display())]
    Resolve { path: PathBuf, summary: String },
    #[error("{}: simulation.step = {step} s: the sampled loop is not certified at this step (largest spectral radius of its one-step maps {spectral_radius:.6}{}){}{}{}; pass --uncertified to run it anyway", path.display(), if contraction.is_finite() { format!(", Lyapunov contraction {contraction:.6}") } else { ", no Lyapunov function found".to_string() }, limit.map_or(String::new(), |l| format!("; the largest certified step is {l:.4} s")), spectral_limit.map_or(String::new(), |l| format!("; a frozen-stiffness loop turns unstable beyond {l:.4} s")), sdp_stopped.as_ref().map_or(String::new(), |why| format!("; the certificate stage (its SDP) stopped at its work bound, {why}, without deciding: a smaller simulation.step or another observer.gamma gives it another loop")))]
    Uncertified {
        path: PathBuf,
        step: f64,
        limit: Option<f64>,
        spectral_limit: Option<f64>,
        spectral_radius: f64,
        contraction: f64,
        /// The certificate's SDP stopped at its work bound (status and bound).
        sdp_stopped: Option<String>,
    },
    #[error("{}: the designed loop is {verdict} on the finite-element line at rest at the {place} (s = {position} m): its response to a kick grows at {growth_rate:+.3}/s at {frequency:.2} Hz, smallest contact force {min_force:.1} N (orchestrator design prints the check); pass --uncertified to run it anyway", path.display())]
    UnstableAtRest {
        path: PathBuf,
        place: &'static str,
        position: f64,
        growth_rate: f64,
        frequency: f64,
        min_force: f64,
        verdict: &'static str,
    },
    #[error("distributed run failed: {0}")]
    Runtime(runtime::RuntimeError),
    #[error("{}: already exists (pass --force to overwrite it)", path.display())]
    Exists { path: PathBuf },
    #[error("{subject}: {message}")]
    Certificate { subject: String, message: String },
    /// The socket ring of `orchestrator bench` could not run.
    #[error("socket ring in {}: {what}: {source}", dir.display())]
    SocketRing {
        dir: PathBuf,
        what: String,
        #[source]
        source: std::io::Error,
    },
    /// A command-line value outside what it allows (the message names the option).
    #[error("{message}")]
    Usage { message: String },
    /// A whole run that `orchestrator bench` times did not succeed.
    #[error("{}: the timed run failed: {message}", scenario.display())]
    TimedRun { scenario: PathBuf, message: String },
}

/// The plant fidelity of a loaded scenario (`plant::fidelity`), its error naming the file.
pub fn fidelity(
    path: &std::path::Path,
    scenario: &protocol::Scenario,
) -> Result<Box<dyn plant::fidelity::Fidelity>, OrchestratorError> {
    plant::fidelity::of(scenario).map_err(|e| OrchestratorError::Usage {
        message: format!("{}: {e}", path.display()),
    })
}

impl OrchestratorError {
    /// 2 for bad input (scenario, infeasible design, unreadable or unwritable files), 1 for a run
    /// that failed while stepping.
    pub fn exit_code(&self) -> u8 {
        match self {
            OrchestratorError::Step(_)
            | OrchestratorError::Differs { .. }
            | OrchestratorError::Resolve { .. } => 1,
            OrchestratorError::Interrupted { .. } => 130,
            OrchestratorError::Runtime(e) => runtime::exit_code(e),
            OrchestratorError::SweepPoint { source, .. } => source.exit_code(),
            _ => 2,
        }
    }
}

/// A loaded scenario and the gains its run steps with.
pub struct Prepared {
    pub path: PathBuf,
    pub scenario: Scenario,
    /// The gains every participant is instantiated with: the design solved here, or the ones a
    /// recording ran with (replay and resume run those, bit for bit).
    pub gains: Gains,
    /// The design report (JSON) a recording of this run keeps.
    pub design_json: String,
    /// The design, when this run solved it (None when it runs a recording's gains).
    pub design: Option<design::Design>,
}

impl Prepared {
    /// A scenario with the design solved for it.
    pub fn solved(path: &Path, scenario: Scenario, design: design::Design) -> Prepared {
        let report = design::DesignReport::new(&path.display().to_string(), &scenario, &design);
        Prepared {
            path: path.to_path_buf(),
            gains: Gains::of(&design),
            design_json: report.to_json(),
            scenario,
            design: Some(design),
        }
    }

    /// Wall time of the design solved here, ms (0 when the gains came from a recording).
    pub fn solve_ms(&self) -> f64 {
        self.design.as_ref().map_or(0.0, |d| d.solve_ms)
    }
}

/// Loads and validates a scenario, then solves its design (the orchestrator solves once; the
/// participants only receive the gains).
pub fn prepare(path: &Path) -> Result<Prepared, OrchestratorError> {
    let scenario = Scenario::load(path)?;
    let design = design::design(&scenario).map_err(|source| OrchestratorError::Design {
        scenario: path.to_path_buf(),
        source: Box::new(source),
    })?;
    Ok(Prepared::solved(path, scenario, design))
}

/// Runs a prepared scenario in-process, writing the CSV if asked; returns the run summary
/// ([`in_process::run`] with the default plan: no checkpoints, from the first step).
pub fn run_in_process(
    prepared: &Prepared,
    csv: Option<&Path>,
    recorder: Option<&mut recording::Recorder>,
    progress: impl FnMut(u64),
) -> Result<Summary, OrchestratorError> {
    in_process::run(prepared, &plan::Plan::default(), csv, recorder, progress)
}

/// The scenario's file stem, for reports and default output names.
pub fn scenario_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into())
}

#[cfg(test)]
mod tests;
