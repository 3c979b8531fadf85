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
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        scenarios,
        json,
        plot,
    } = args;
    let paths: Vec<&Path> = scenarios.iter().map(PathBuf::as_path).collect();
    let rows = orchestrator::compare::compare(&paths)?;
    print!("{}", orchestrator::compare::table(&rows));
    write_json(json.as_deref(), &rows)?;
    if let Some(dir) = plot {
        for row in &rows {
            let path = orchestrator::plot::write_comparison(row, &dir)?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}
