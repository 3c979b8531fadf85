//! `orchestrator compare`: what the controller buys on each plant fidelity: every scenario
//! in-process with its controller and with a passive pantograph (u = target_force), as a Markdown
//! table.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Also write the rows as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Draw each scenario's contact force, controlled against passive, over the evaluation
    /// window into DIR/<scenario>-compare.png.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Run each scenario at these constant speeds instead of its own, km/h (`250:300:5` or
    /// `260,290`), over the same stretch of line: the same start, evaluation start and end
    /// positions, so an FE scenario keeps EN 50318's spans at every speed.
    #[arg(long, value_name = "KMH")]
    pub speeds: Option<String>,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        scenarios,
        json,
        plot,
        speeds,
    } = args;
    let paths: Vec<&Path> = scenarios.iter().map(PathBuf::as_path).collect();
    let speeds = speeds
        .map(|text| orchestrator::sweep::parse_grid(&text, "speeds"))
        .transpose()
        .map_err(|message| OrchestratorError::Usage { message })?;
    let rows = orchestrator::compare::compare(&paths, speeds.as_deref())?;
    print!("{}", orchestrator::compare::table(&rows));
    print!("{}", orchestrator::compare::reach_table(&rows));
    write_json(json.as_deref(), &rows)?;
    if let Some(dir) = plot {
        for row in &rows {
            let path = orchestrator::plot::write_comparison(row, &dir)?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}
