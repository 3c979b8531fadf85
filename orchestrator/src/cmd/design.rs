//! `orchestrator design`: solve the controller and observer LMIs and print the design report.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub scenario: PathBuf,
    /// Also write the report as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also search for the largest step the sampled loop is certified at and the step where a
    /// frozen-stiffness loop turns unstable (a bisection: a certificate per step it tries).
    #[arg(long)]
    pub limits: bool,
    /// No progress lines on stderr while a stage is slow.
    #[arg(long)]
    pub quiet: bool,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        scenario,
        json,
        limits,
        quiet,
    } = args;
    let watch = orchestrator::progress::Watch::new(quiet);
    let loaded = protocol::Scenario::load(&scenario)?;
    let extent = if limits {
        orchestrator::sampled::Extent::Limits
    } else {
        orchestrator::sampled::Extent::AtStep
    };
    let orchestrator::launch::Checked {
        prepared,
        certificate,
        at_rest,
    } = orchestrator::launch::design(&scenario, loaded, extent, &watch)?;
    drop(watch);
    let (loaded, path) = (&prepared.scenario, &prepared.path);
    let Some(solved) = prepared.design.as_ref() else {
        unreachable!("launch::design solves the design it returns")
    };
    let design_error = |source| OrchestratorError::Design {
        scenario: path.clone(),
        source: Box::new(source),
    };
    let report = design::DesignReport::new(&path.display().to_string(), loaded, solved);
    print!("{}", report.to_text());
    let has_line = orchestrator::fidelity(path, loaded)?.line().is_some();
    if let (Some(robust), true) = (&solved.controller.robust, has_line) {
        let levels = design::receptance::against_fe(loaded, &robust.wire).map_err(design_error)?;
        print!("{}", design::receptance::to_text(&robust.wire, &levels));
    }
    if has_line {
        let gains = design::reach::on_fe(loaded).map_err(design_error)?;
        print!("{}", design::reach::to_text(&gains));
    }
    print!("{}", certificate.to_text());
    if let Some(check) = &at_rest {
        print!("{}", check.to_text());
    }
    if let Some(path) = json {
        write_file(&path, &prepared.design_json)?;
    }
    Ok(())
}
