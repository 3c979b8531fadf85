//! `orchestrator plot`: draw the figures of a run CSV or of a recording (.mcap).

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    /// A run CSV or an MCAP recording.
    #[arg(value_name = "CSV|MCAP")]
    pub csv: PathBuf,
    /// Scenario of the run, for the target force line.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Target force line, N (overrides the scenario's).
    #[arg(long)]
    pub target: Option<f64>,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "figures")]
    pub out: PathBuf,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        csv,
        scenario,
        target,
        out,
    } = args;
    let recording = if csv.extension().is_some_and(|e| e == "mcap") {
        Some(Recording::open(&csv)?)
    } else {
        None
    };
    let target = match (target, scenario, &recording) {
        (Some(t), _, _) => Some(t),
        (None, Some(s), _) => Some(protocol::Scenario::load(&s)?.controller.target_force),
        (None, None, Some(r)) => Some(r.scenario.controller.target_force),
        (None, None, None) => None,
    };
    let table = match &recording {
        Some(r) => RunTable::from_samples(&r.samples()?),
        None => RunTable::read(&csv)?,
    };
    for f in plot::write_figures(&table, target, &out)? {
        println!("{}", f.display());
    }
    Ok(())
}
