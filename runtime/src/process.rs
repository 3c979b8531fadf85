//! Process-wide settings and exit codes of the binaries.

use crate::RuntimeError;

/// Process-wide settings every binary applies first: one Zenoh receive worker (RX defaults to
/// two; on 2-core machines with four processes one worker per process is faster) unless the user
/// set `ZENOH_RUNTIME`, and logging from `RUST_LOG` (warnings by default).
pub fn configure_process() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        std::env::set_var("ZENOH_RUNTIME", DEFAULT_ZENOH_RUNTIME);
    }
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(DEFAULT_LOG_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// The Zenoh runtime threads used unless `ZENOH_RUNTIME` is set.
///
/// The transmit tasks run on the receive runtime's single worker (`handover`). Zenoh 1.10's TLS
/// link reads and writes one rustls connection from its RX and TX tasks at the same time
/// (zenoh-link-tls `LinkUnicastTls`, an `UnsafeCell`); while the reader decrypts, rustls holds a
/// placeholder error in the connection's state, and a write that lands in that window fails with
/// "handshake not complete" and closes the link: a secured run lost a participant mid-run in 3 of
/// 10 runs on a loaded 2-core machine. On one worker the two tasks never overlap (0 of 8 under
/// the same load); plain TCP links are unaffected either way.
pub const DEFAULT_ZENOH_RUNTIME: &str = "(rx: (worker_threads: 1), tx: (handover: rx))";

/// Exit code for a participant error: 2 for refusals (bad input, version), 1 for a failed run.
pub fn exit_code(e: &RuntimeError) -> u8 {
    match e {
        RuntimeError::Version { .. }
        | RuntimeError::Refused { .. }
        | RuntimeError::RoleTaken { .. }
        | RuntimeError::Config { .. }
        | RuntimeError::Keys { .. }
        | RuntimeError::Output(_)
        | RuntimeError::Wire(_) => 2,
        _ => 1,
    }
}

/// Log filter used unless `RUST_LOG` is set. Zenoh logs as errors and warnings the routine
/// churn of a network whose peers come and go run after run, all harmless here (each seen in
/// the soak test's 240 undisturbed runs, `tests/soak.rs`):
/// - refused duplicate connections between gossiping peers (`unicast::establishment`), gossip
///   about sessions of runs that already ended (`runtime::orchestrator`);
/// - a gossip link state from a peer whose link just closed ("Received LinkStateList from
///   unknown link", `net::protocol::gossip` / `network`);
/// - data in flight for a subscription a closing session already undeclared ("Received Data
///   for unknown expr_id", `api::session`, whose other logs are likewise about ids it no
///   longer knows);
/// - a transport closed while it synchronised ("Error syncing transport with peer …: Transport
///   … is closed", `unicast::universal::transport`);
/// - a departed peer's key-expression id reused by its successor ("Resource 7 remapped",
///   `routing::dispatcher::resource`);
/// - the admin space's link event for a transport that closed before the event was handled
///   ("Unable to find transport for link event", `api::admin`; its errors stay visible).
///
/// A participant's real failure reaches the user as an error of this program naming the role
/// and step (a lost liveliness token, a step timeout), not through these logs; `RUST_LOG`
/// shows them again.
pub const DEFAULT_LOG_FILTER: &str = "warn,zenoh_transport::unicast::establishment=off,\
     zenoh::net::runtime::orchestrator=error,zenoh::net::protocol::gossip=off,\
     zenoh::net::protocol::network=off,zenoh::api::session=off,\
     zenoh_transport::unicast::universal::transport=off,\
     zenoh::net::routing::dispatcher::resource=off,zenoh::api::admin=error";

/// The exit of a participant binary: the error on stderr, prefixed with the role, and its code.
pub fn finish(role: &str, result: Result<(), RuntimeError>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{role}: {e}");
            std::process::ExitCode::from(exit_code(&e))
        }
    }
}
