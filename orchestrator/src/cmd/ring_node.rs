//! `orchestrator ring-node`: one node of the raw ring (started by `bench`).

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub index: usize,
    #[arg(long)]
    pub nodes: usize,
    #[arg(long)]
    pub rounds: u64,
    #[arg(long)]
    pub warmup: u64,
    #[command(flatten)]
    pub zenoh: runtime::ZenohArgs,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        index,
        nodes,
        rounds,
        warmup,
        zenoh,
    } = args;
    runtime::ring::node(&zenoh, index, nodes, warmup, rounds).map_err(OrchestratorError::Runtime)
}
