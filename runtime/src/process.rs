//! Process-wide settings and exit codes of the binaries.

use tracing_subscriber::filter::{EnvFilter, FilterExt};
use tracing_subscriber::fmt;
use tracing_subscriber::layer::{Context, Filter, Layer, SubscriberExt};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::util::SubscriberInitExt;

use crate::RuntimeError;

/// Process-wide settings every binary applies first: one Zenoh receive worker (RX defaults to
/// two; on 2-core machines with four processes one worker per process is faster) unless the user
/// set `ZENOH_RUNTIME`, and logging from `RUST_LOG` (warnings by default).
pub fn configure_process() {
    configure_process_with(DEFAULT_ZENOH_RUNTIME);
}

/// As [`configure_process`] for `orchestrator router`: Zenoh's own runtime threads
/// ([`ROUTER_ZENOH_RUNTIME`]) unless the user set `ZENOH_RUNTIME`.
pub fn configure_router_process() {
    configure_process_with(ROUTER_ZENOH_RUNTIME);
}

/// As [`configure_process`] for a process of the loop (a participant stepping a run, a node
/// of the raw ring, a service's hosted run): [`LOOP_ZENOH_RUNTIME`] unless the user set
/// `ZENOH_RUNTIME`.
pub fn configure_loop_process() {
    configure_process_with(LOOP_ZENOH_RUNTIME);
}

/// The Zenoh runtime threads a process of the loop uses: the user's `ZENOH_RUNTIME`, or else
/// [`LOOP_ZENOH_RUNTIME`] (what `orchestrator bench` reports).
pub fn loop_zenoh_runtime() -> String {
    user_zenoh_runtime().unwrap_or_else(|| LOOP_ZENOH_RUNTIME.to_string())
}

/// Set beside `ZENOH_RUNTIME` when one of these programs chose the value, not the user: the
/// children it starts inherit both and then choose their own (a participant its
/// [`LOOP_ZENOH_RUNTIME`] under an orchestrator of [`DEFAULT_ZENOH_RUNTIME`]).
const CHOSEN_MARK: &str = "PAC_ZENOH_RUNTIME_CHOSEN";

/// `ZENOH_RUNTIME` if the user set it (not a parent of ours that chose it).
fn user_zenoh_runtime() -> Option<String> {
    users_value(
        std::env::var("ZENOH_RUNTIME").ok(),
        std::env::var(CHOSEN_MARK).ok(),
    )
}

/// The user's value of a variable, given its value and the value one of these programs chose.
fn users_value(value: Option<String>, chosen: Option<String>) -> Option<String> {
    value.filter(|v| chosen.as_ref() != Some(v))
}

fn configure_process_with(zenoh_runtime: &str) {
    if user_zenoh_runtime().is_none() {
        std::env::set_var("ZENOH_RUNTIME", zenoh_runtime);
        std::env::set_var(CHOSEN_MARK, zenoh_runtime);
    }
    let _ = tracing_subscriber::registry()
        .with(log_layer(
            std::io::stderr,
            EnvFilter::try_from_default_env().ok(),
        ))
        .try_init();
}

/// The log layer: `RUST_LOG` as given (`from_env`), or else [`DEFAULT_LOG_FILTER`] without
/// the known Zenoh churn of [`ChurnFilter`].
fn log_layer<S, W>(writer: W, from_env: Option<EnvFilter>) -> impl Layer<S>
where
    S: tracing::Subscriber + for<'a> LookupSpan<'a>,
    W: for<'w> fmt::MakeWriter<'w> + 'static,
{
    let (filter, quiet) = match from_env {
        Some(filter) => (filter, ChurnFilter { active: false }),
        None => (
            EnvFilter::new(DEFAULT_LOG_FILTER),
            ChurnFilter { active: true },
        ),
    };
    fmt::layer()
        .with_writer(writer)
        .with_filter(filter.and(quiet))
}

/// Drops, by their text, the Zenoh logs that are routine churn here but share their modules
/// with logs that are not: a message or declaration naming a key-expression id the receiving
/// face does not know. Zenoh 1.10 logs it for messages that reach a session closing while
/// peers still send (eclipse-zenoh/zenoh#1050) and for a declaration or message that overtakes
/// the id's own declaration (#2106, #2529), and a sweep's per-run sessions open and close
/// hundreds of times next to running runs (docs/decisions/010-zenoh-runtime-threads.md). What
/// Zenoh drops that way inside a run is not silent: the run's step timeout, the
/// Ready/Instantiate repeat or the salvage of copies handle it, and a run that cannot finish
/// fails naming the role.
struct ChurnFilter {
    active: bool,
}

/// Zenoh's module and a piece of the text of each dropped log (1.10.2).
const CHURN: [(&str, &str); 5] = [
    // "Unknown subscriber id=N": the undeclaration of a subscriber that the receiving face
    // never learned (declared before the two peers were linked), as a sweep's runs undeclare
    // theirs on the sweep's one session (`Link::on_session`).
    (
        "zenoh::net::routing::hat::peer::pubsub",
        "Unknown subscriber",
    ),
    // "<face> Route data with unknown scope N!"
    (
        "zenoh::net::routing::dispatcher::pubsub",
        "Route data with unknown scope",
    ),
    // "Route query with unknown scope", "Routing reply … for unknown scope": the same lookup.
    ("zenoh::net::routing::dispatcher::queries", "unknown scope"),
    // A declaration whose scope is unknown (its fields are the scope and mapping).
    ("zenoh::net::routing::dispatcher::face", "Unknown wire expr"),
    // The empty key expression such a lookup leaves: "Invalid Key Expr ``: empty chunks …".
    (
        "zenoh::net::routing::dispatcher::tables",
        "Invalid Key Expr ``",
    ),
];

impl<S> Filter<S> for ChurnFilter {
    fn enabled(&self, _: &tracing::Metadata<'_>, _: &Context<'_, S>) -> bool {
        true
    }

    fn event_enabled(&self, event: &tracing::Event<'_>, _: &Context<'_, S>) -> bool {
        if !self.active {
            return true;
        }
        let target = event.metadata().target();
        CHURN
            .iter()
            .filter(|(module, _)| *module == target)
            .all(|(_, text)| {
                let mut message = MessageContains { text, found: false };
                event.record(&mut message);
                !message.found
            })
    }
}

/// Whether an event's `message` field contains `text`.
struct MessageContains {
    text: &'static str,
    found: bool,
}

impl tracing::field::Visit for MessageContains {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.found = format!("{value:?}").contains(self.text);
        }
    }
}

/// The Zenoh runtime threads used unless `ZENOH_RUNTIME` is set.
///
/// The transmit tasks run on the receive runtime's single worker (`handover`). Zenoh 1.10's TLS
/// link reads and writes one rustls connection from its RX and TX tasks at the same time
/// (zenoh-link-tls `LinkUnicastTls`, an `UnsafeCell`); while the reader decrypts, rustls holds a
/// placeholder error in the connection's state, and a write that lands in that window fails with
/// "handshake not complete" and closes the link. On one worker the two tasks never overlap;
/// plain TCP links are unaffected either way.
///
/// The acceptor and network runtimes keep their own threads here; a process of the loop hands
/// them to the worker as well ([`LOOP_ZENOH_RUNTIME`]). The measurements behind both choices
/// are in docs/decisions/010-zenoh-runtime-threads.md.
pub const DEFAULT_ZENOH_RUNTIME: &str = "(rx: (worker_threads: 1), tx: (handover: rx))";

/// The Zenoh runtime threads of a process of the loop unless `ZENOH_RUNTIME` is set: as
/// [`DEFAULT_ZENOH_RUNTIME`], and the acceptor and network runtimes handed to the one receive
/// worker too, so that a received message wakes that worker alone.
///
/// Why only the loop's processes: a link's socket is registered with the reactor of the
/// runtime that accepted or dialled it, so with Zenoh's `acc` and `net` threads every received
/// message wakes one of them, which then wakes the receive worker: one more hand-over per hop.
/// A participant stepping a run has one session and only one thread of its loop with work at
/// a time, so one worker doing everything costs it nothing. Where the handover was measured as
/// a cost it stays off: a sweep's orchestrator, and a router, which must transmit on threads
/// of its own ([`ROUTER_ZENOH_RUNTIME`]). On the low-latency transport it makes the wedge of
/// docs/DISTRIBUTED.md, "Transport", likelier.
pub const LOOP_ZENOH_RUNTIME: &str =
    "(rx: (worker_threads: 1), tx: (handover: rx), acc: (handover: rx), net: (handover: rx))";

/// The Zenoh runtime threads of a router unless `ZENOH_RUNTIME` is set: Zenoh's defaults, so
/// its transmit tasks run on a runtime of their own.
///
/// A router forwards each message inside the receive task of the link it came in on, by
/// pushing it into the queue of the link it goes out on. On the queued transport that push
/// blocks its thread while the queue is full, and an express message takes a whole batch (two
/// per queue by default). With the transmit tasks on the one receive worker
/// ([`DEFAULT_ZENOH_RUNTIME`]), nothing drained that queue: Zenoh gave up after 5 s, logged
/// "Unable to push non droppable network message … Closing transport!" and closed the link.
/// 5 of 20 routed paper runs on loopback lost a participant at step 0 so, and 1 of 12 of
/// `tests/netns.rs`'s routed run; with Zenoh's defaults, 0 of 50. The cost: over TLS, a
/// router's links no longer have the one-worker guard against the rustls race described
/// above.
pub const ROUTER_ZENOH_RUNTIME: &str = "()";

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
        // As a shell reports a process ended by SIGINT.
        RuntimeError::Interrupted { .. } => 130,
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
///   ("Unable to find transport for link event", `api::admin`; its errors stay visible);
/// - a message or declaration naming a key-expression id the receiving face does not know
///   ("Route data with unknown scope", "Unknown wire expr", …), dropped by their text in
///   `ChurnFilter`: the other logs of those modules stay visible.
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
            eprint_line(&format!("{role}: {e}"));
            std::process::ExitCode::from(exit_code(&e))
        }
    }
}

/// Prints a line to stderr in one write. Rust's stderr is unbuffered, so `eprintln!` writes
/// each formatted piece apart, and the processes of a run, which share one stderr, cut into
/// each other's lines (seen: `controllererror: distributed run failed: …`).
pub fn eprint_line(line: &str) {
    let text = format!("{line}\n");
    let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), text.as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// A log writer into memory.
    #[derive(Clone, Default)]
    struct Captured(Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Captured {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// What the layer writes for Zenoh's churn error and for one of its neighbours.
    fn logged(from_env: Option<EnvFilter>) -> String {
        let out = Captured::default();
        let writer = out.clone();
        let subscriber =
            tracing_subscriber::registry().with(log_layer(move || writer.clone(), from_env));
        tracing::subscriber::with_default(subscriber, || {
            tracing::error!(
                target: "zenoh::net::routing::dispatcher::pubsub",
                "{} Route data with unknown scope {}!",
                "north/56277981:24",
                1
            );
            tracing::error!(
                target: "zenoh::net::routing::dispatcher::pubsub",
                "Error treating timestamp for received Data (late). Replace timestamp"
            );
            tracing::error!(
                target: "zenoh::net::routing::dispatcher::face",
                scope = 8,
                "Unknown wire expr"
            );
            tracing::error!(
                target: "zenoh::net::routing::hat::peer::pubsub",
                id = 22,
                "Unknown subscriber"
            );
            tracing::error!(
                target: "zenoh::net::routing::hat::peer::queries",
                id = 3,
                "Unknown queryable"
            );
            tracing::warn!(
                target: "zenoh::net::routing::dispatcher::tables",
                "Invalid KE reached the system: {}",
                "Invalid Key Expr ``: empty chunks are forbidden"
            );
            tracing::warn!(
                target: "zenoh::net::routing::dispatcher::tables",
                "Invalid KE reached the system: {}",
                "Invalid Key Expr `a//b`"
            );
            tracing::warn!(target: "zenoh::net::runtime::orchestrator", "Unable to connect");
        });
        let bytes = out.0.lock().map(|b| b.clone()).unwrap_or_default();
        String::from_utf8_lossy(&bytes).into_owned()
    }

    #[test]
    fn a_runtime_chosen_by_a_parent_is_not_the_users() {
        let v = |s: &str| Some(s.to_string());
        assert_eq!(users_value(None, None), None);
        assert_eq!(users_value(None, v("()")), None);
        assert_eq!(users_value(v("()"), None), v("()"));
        // An orchestrator's choice, inherited by a participant: the participant chooses.
        assert_eq!(
            users_value(v(DEFAULT_ZENOH_RUNTIME), v(DEFAULT_ZENOH_RUNTIME)),
            None
        );
        // The user changed it after one of ours chose: the user's.
        assert_eq!(users_value(v("()"), v(DEFAULT_ZENOH_RUNTIME)), v("()"));
    }

    #[test]
    fn the_default_filter_drops_only_the_unknown_scope_churn() {
        let text = logged(None);
        assert!(!text.contains("unknown scope"), "{text}");
        assert!(!text.contains("Unknown wire expr"), "{text}");
        assert!(!text.contains("Invalid Key Expr ``"), "{text}");
        assert!(!text.contains("Unknown subscriber"), "{text}");
        assert!(text.contains("Unknown queryable"), "{text}");
        assert!(text.contains("Error treating timestamp"), "{text}");
        assert!(text.contains("Invalid Key Expr `a//b`"), "{text}");
        assert!(!text.contains("Unable to connect"), "{text}");
    }

    #[test]
    fn rust_log_shows_the_churn_again() {
        let text = logged(Some(EnvFilter::new("warn")));
        assert!(text.contains("Route data with unknown scope 1!"), "{text}");
        assert!(text.contains("Unknown wire expr"), "{text}");
        assert!(text.contains("Unknown subscriber"), "{text}");
        assert!(text.contains("Unable to connect"), "{text}");
    }
}
