//! `orchestrator validate`: print the EN 50318 validation table(s) of the finite-element catenary
//! model, each figure beside the standard's range (a report: exit 0 whatever the verdict).

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub case: orchestrator::validate::Case,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args { case } = args;
    print!("{}", orchestrator::validate::run(&case)?);
    Ok(())
}
