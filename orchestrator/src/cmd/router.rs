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
    /// Zenoh's queued unicast transport instead of the low-latency one (as for the others: a
    /// link is low-latency only when both of its ends ask for it).
    #[arg(long = "queued-transport")]
    pub queued: bool,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let config = runtime::router_config(&args.listen, args.zenoh_config.as_deref(), args.queued)
        .map_err(OrchestratorError::Runtime)?;
    // Zenoh's threads inherit the mask: the signals stay pending for sigwait below.
    let signals = block_termination_signals();
    let session = runtime::open_router(config).map_err(OrchestratorError::Runtime)?;
    println!(
        "zenoh router {} listening on {}; clients: --mode client --connect <endpoint>. Stop with Ctrl-C.",
        session.zid(),
        args.listen.join(", ")
    );
    let signal = wait_for(&signals);
    println!("router stopped (signal {signal})");
    drop(session);
    Ok(())
}

fn block_termination_signals() -> libc::sigset_t {
    // SAFETY: sigset_t is plain data initialised by sigemptyset; the calls only read and write
    // the set and this thread's mask.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::sigaddset(&mut set, libc::SIGHUP);
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
        set
    }
}

fn wait_for(set: &libc::sigset_t) -> i32 {
    let mut signal = 0;
    // SAFETY: `set` is an initialised signal set; sigwait writes one int.
    unsafe {
        libc::sigwait(set, &mut signal);
    }
    signal
}
