//! `orchestrator router`: a Zenoh router for runs whose processes cannot reach each other
//! directly (sites on different networks, behind NAT or firewalls). The orchestrator and the
//! participants then run with `--mode client --connect <this router>`.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    /// Endpoint to listen on (repeatable).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/0.0.0.0:7447")]
    pub listen: Vec<String>,
    /// A Zenoh configuration file (JSON5) for the router (TLS, access control, other routers
    /// to connect to); `--listen` is added to it and its mode set to router.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Zenoh's low-latency unicast transport instead of the queued one (as for the others: a
    /// link is low-latency only when both of its ends ask for it).
    #[arg(long = "low-latency-transport")]
    pub low_latency: bool,
    /// The queued transport: the default; accepted so that scripts that asked for it still run.
    #[arg(long = "queued-transport", hide = true, conflicts_with = "low_latency")]
    pub queued_transport: bool,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let config =
        runtime::router_config(&args.listen, args.zenoh_config.as_deref(), args.low_latency)
            .map_err(OrchestratorError::Runtime)?;
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
        .map_err(OrchestratorError::Signals)?;
    let session = runtime::open_router(config).map_err(OrchestratorError::Runtime)?;
    println!(
        "zenoh router {} listening on {}; clients: --mode client --connect <endpoint>. Stop with Ctrl-C.",
        session.zid(),
        args.listen.join(", ")
    );
    let signal = signals.forever().next().unwrap_or(SIGTERM);
    println!("router stopped (signal {signal})");
    drop(session);
    Ok(())
}
