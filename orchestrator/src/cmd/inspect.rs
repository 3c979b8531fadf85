//! `orchestrator inspect`: print a recording's channels, message counts, time range and metadata.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub recording: PathBuf,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args { recording } = args;
    print!("{}", orchestrator::recording::inspect(&recording)?);
    Ok(())
}
