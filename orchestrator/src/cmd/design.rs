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
    watch.stage("the controller and observer LMIs");
    let loaded = protocol::Scenario::load(&scenario)?;
    let solved = design::design(&loaded).map_err(|source| OrchestratorError::Design {
        scenario: scenario.clone(),
        source: Box::new(source),
    })?;
    let report = design::DesignReport::new(&scenario.display().to_string(), &loaded, &solved);
    print!("{}", report.to_text());
    let has_line = orchestrator::fidelity(&scenario, &loaded)?.line().is_some();
    if let Some(robust) = &solved.controller.robust {
        if has_line {
            let levels =
                design::receptance::against_fe(&loaded, &robust.wire).map_err(|source| {
                    OrchestratorError::Design {
                        scenario: scenario.clone(),
                        source: Box::new(source),
                    }
                })?;
            print!("{}", design::receptance::to_text(&robust.wire, &levels));
        }
    }
    if has_line {
        let gains = design::reach::on_fe(&loaded).map_err(|source| OrchestratorError::Design {
            scenario: scenario.clone(),
            source: Box::new(source),
        })?;
        print!("{}", design::reach::to_text(&gains));
    }
    let prepared = orchestrator::Prepared::solved(&scenario, loaded, solved);
    let extent = if limits {
        orchestrator::sampled::Extent::Limits
    } else {
        orchestrator::sampled::Extent::AtStep
    };
    let certificate = orchestrator::sampled::certificate(
        &prepared.path,
        &prepared.scenario,
        &prepared.gains,
        extent,
        &watch,
    )?;
    print!("{}", certificate.to_text());
    watch.stage("the finite-element loop at rest");
    let at_rest = orchestrator::rest::check(&prepared.path, &prepared.scenario, &prepared.gains)?;
    watch.done();
    if let Some(check) = &at_rest {
        print!("{}", check.to_text());
    }
    if let Some(path) = json {
        write_file(&path, &report.to_json())?;
    }
    Ok(())
}
