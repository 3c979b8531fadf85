//! What `orchestrator run` does, for every front end (the CLI, `pac_cosim.run`): design and
//! check a scenario, open its recording, and run it in-process or distributed.

use std::path::Path;

use protocol::Scenario;

use crate::distributed::{self, Participants};
use crate::plan::Plan;
use crate::progress::Watch;
use crate::recording::{Recorder, RecordingInfo};
use crate::rest::RestCheck;
use crate::sampled::LoopCertificate;
use crate::{OrchestratorError, Prepared, Summary};

/// A scenario designed and checked: ready to run.
pub struct Checked {
    pub prepared: Prepared,
    /// The sampled loop's certificate at the scenario's step.
    pub certificate: LoopCertificate,
    /// The check at rest on an FE line (None for the other fidelities).
    pub at_rest: Option<RestCheck>,
}

/// Designs `scenario` (read from `path`), certifies its sampled loop and checks it at rest on
/// an FE line; an uncertified or unstable loop is refused unless `uncertified`.
pub fn check(
    path: &Path,
    scenario: Scenario,
    uncertified: bool,
    watch: &Watch,
) -> Result<Checked, OrchestratorError> {
    watch.stage("the controller and observer LMIs");
    let design = design::design(&scenario).map_err(|source| OrchestratorError::Design {
        scenario: path.to_path_buf(),
        source: Box::new(source),
    })?;
    let prepared = Prepared::solved(path, scenario, design);
    let certificate = crate::sampled::require(&prepared, uncertified, watch)?;
    watch.stage("the finite-element loop at rest");
    let at_rest = crate::rest::require(&prepared, uncertified)?;
    watch.done();
    Ok(Checked {
        prepared,
        certificate,
        at_rest,
    })
}

/// What `orchestrator design` computes (and `pac_cosim.design`): the design of `scenario`
/// (read from `path`), its sampled-loop certificate over `extent`, and its check at rest on an
/// FE line. Nothing is refused but an infeasible design: the certificate and the check are
/// reported.
pub fn design(
    path: &Path,
    scenario: Scenario,
    extent: crate::sampled::Extent,
    watch: &Watch,
) -> Result<Checked, OrchestratorError> {
    watch.stage("the controller and observer LMIs");
    let design = design::design(&scenario).map_err(|source| OrchestratorError::Design {
        scenario: path.to_path_buf(),
        source: Box::new(source),
    })?;
    let prepared = Prepared::solved(path, scenario, design);
    let certificate = crate::sampled::certificate(
        &prepared.path,
        &prepared.scenario,
        &prepared.gains,
        extent,
        watch,
    )?;
    watch.stage("the finite-element loop at rest");
    let at_rest = crate::rest::check(&prepared.path, &prepared.scenario, &prepared.gains)?;
    watch.done();
    Ok(Checked {
        prepared,
        certificate,
        at_rest,
    })
}

/// Where a run's participants run (one per run: its size does not matter).
#[allow(clippy::large_enum_variant)]
pub enum Placement {
    InProcess,
    Distributed(Participants),
}

impl Placement {
    /// The recording's `mode`.
    pub fn mode(&self) -> &'static str {
        match self {
            Placement::InProcess => "in-process",
            Placement::Distributed(_) => "distributed",
        }
    }
}

/// The recording of a run of `prepared` (read from `scenario_file`) at `path`.
pub fn recorder(
    path: &Path,
    scenario_file: &Path,
    prepared: &Prepared,
    placement: &Placement,
) -> Result<Recorder, OrchestratorError> {
    Recorder::create(
        path,
        &RecordingInfo {
            scenario_file,
            scenario: &prepared.scenario,
            design_json: prepared.design_json.clone(),
            mode: placement.mode(),
        },
    )
}

/// Runs `prepared` as `plan` says; its summary and how it ran ("in-process", or "distributed
/// (plant on HOST, …)", the participants' hosts also in the recording).
pub fn run(
    prepared: &Prepared,
    placement: &Placement,
    plan: &Plan,
    csv: Option<&Path>,
    mut recorder: Option<&mut Recorder>,
    progress: impl FnMut(u64),
) -> Result<(Summary, String), OrchestratorError> {
    let participants = match placement {
        Placement::InProcess => {
            let summary = crate::in_process::run(prepared, plan, csv, recorder, progress)?;
            return Ok((summary, "in-process".to_string()));
        }
        Placement::Distributed(participants) => participants,
    };
    let run = distributed::run_planned(
        prepared,
        participants,
        plan,
        csv,
        recorder.as_deref_mut(),
        progress,
    )?;
    if let Some(r) = recorder {
        let hosts: Vec<(String, String)> = run
            .hosts
            .iter()
            .map(|(role, host)| (role.name().to_string(), host.clone()))
            .collect();
        r.hosts(&hosts)?;
    }
    let hosts: Vec<String> = run
        .hosts
        .iter()
        .map(|(role, host)| format!("{} on {host}", role.name()))
        .collect();
    Ok((run.summary, format!("distributed ({})", hosts.join(", "))))
}
