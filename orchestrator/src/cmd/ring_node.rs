//! `orchestrator ring-node`: one node of the raw Zenoh ring, or with `--socket DIR` of the
//! socket ring (started by `bench`).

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
    /// A node of the Unix-socket ring in this directory instead (no Zenoh); node 0 prints the
    /// rate, rounds/s.
    #[arg(long, value_name = "DIR")]
    pub socket: Option<PathBuf>,
    #[command(flatten)]
    pub zenoh: runtime::ZenohArgs,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let Args {
        index,
        nodes,
        rounds,
        warmup,
        socket,
        zenoh,
    } = args;
    if let Some(dir) = socket {
        let timeout = std::time::Duration::from_secs_f64(zenoh.timeout.max(0.001));
        let rate = orchestrator::socket_ring::node(&dir, index, nodes, warmup, rounds, timeout)?;
        if let Some(rate) = rate {
            println!("{rate}");
        }
        return Ok(());
    }
    runtime::ring::node(&zenoh, index, nodes, warmup, rounds).map_err(OrchestratorError::Runtime)
}
