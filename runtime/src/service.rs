//! Participant services: one long-lived process hosting many runs.

use std::collections::{HashSet, VecDeque};
use std::time::{Duration, Instant};

use protocol::wire::{self, Role};

use zenoh::Wait;

use crate::{host_name, Incoming, Link, RuntimeError, ZenohArgs};

/// Liveliness token of a participant service (which hosts runs on demand).
pub fn service_token(role: Role) -> String {
    format!(
        "pac/services/{}/{}-{}",
        role.name(),
        host_name(),
        std::process::id()
    )
}

/// Liveliness token of a participant service that hosts a run at the rendezvous its
/// Instantiate names ([`run_args`]); declared before its [`service_token`].
pub fn rendezvous_token(role: Role) -> String {
    format!(
        "pac/rendezvous/{}/{}-{}",
        role.name(),
        host_name(),
        std::process::id()
    )
}

/// Whether a session of these settings may take part in a rendezvous: a plain peer (no Zenoh
/// configuration file, not a client), whose runs may dial any session that listens. A service
/// of these settings hosts its runs at the rendezvous an Instantiate names.
pub fn takes_rendezvous(service: &ZenohArgs) -> bool {
    service.zenoh_config.is_none() && service.mode == crate::SessionMode::Peer
}

/// How long the services' tokens must pause before [`services_take_rendezvous`] decides.
const QUIET: Duration = Duration::from_millis(200);

/// Whether the participant services that `session` reaches all host runs at a rendezvous:
/// waits up to `wait` until a service of each role is seen (false if not) and the tokens
/// pause for 200 ms, then compares their [`service_token`]s with their
/// [`rendezvous_token`]s (declared first, so seen first).
pub fn services_take_rendezvous(session: &zenoh::Session, wait: Duration) -> bool {
    let (tx, rx) = std::sync::mpsc::channel();
    let watch = |key: &'static str| {
        let tx = tx.clone();
        session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .callback(move |sample| {
                let _ = tx.send((
                    sample.key_expr().as_str().to_string(),
                    sample.kind() == zenoh::sample::SampleKind::Put,
                ));
            })
            .wait()
    };
    let (Ok(_rendezvous), Ok(_services)) = (watch("pac/rendezvous/**"), watch("pac/services/**"))
    else {
        return false;
    };
    let mut services: HashSet<String> = HashSet::new();
    let mut capable: HashSet<String> = HashSet::new();
    let deadline = Instant::now() + wait;
    let every_role = |services: &HashSet<String>| {
        Role::PARTICIPANTS.iter().all(|r| {
            let prefix = format!("{}/", r.name());
            services.iter().any(|s| s.starts_with(&prefix))
        })
    };
    // Until a service of each role is seen, then until the tokens pause for QUIET: a session
    // that joins hands over the tokens it knows in several messages, so the first service of
    // each role can arrive before a second one of some role.
    let mut quiet_since: Option<Instant> = None;
    loop {
        let now = Instant::now();
        if quiet_since.is_none() && every_role(&services) {
            quiet_since = Some(now);
        }
        let wait = match quiet_since {
            Some(since) => match (since + QUIET).checked_duration_since(now) {
                Some(left) => left,
                None => break,
            },
            None => match deadline.checked_duration_since(now) {
                Some(left) => left,
                None => return false,
            },
        };
        let (key, alive) = match rx.recv_timeout(wait) {
            Ok(item) => item,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) if quiet_since.is_some() => break,
            Err(_) => return false,
        };
        let (set, id) = match (
            key.strip_prefix("pac/services/"),
            key.strip_prefix("pac/rendezvous/"),
        ) {
            (Some(id), _) => (&mut services, id),
            (_, Some(id)) => (&mut capable, id),
            _ => continue,
        };
        if alive {
            set.insert(id.to_string());
            // Something new: wait another QUIET for more (not past `wait`: services that
            // keep coming and going do not hold the sweep).
            if quiet_since.is_some() && Instant::now() < deadline {
                quiet_since = Some(Instant::now());
            }
        } else {
            set.remove(id);
        }
    }
    services.is_subset(&capable)
}

/// The connection settings of one hosted run. With a `rendezvous` (the Instantiate's: where
/// the run's own orchestrator session listens), connect there only and listen on the
/// service's address at port 0: the run's sessions meet each other through it and no other
/// session. Without, connect where the service connects and to the service itself (whose
/// gossip introduces the run's session to the others), listening the same way (the service's
/// own session holds its port). A service of a Zenoh configuration file or of client mode
/// ignores a rendezvous: its runs must use the transport and routers it was given.
pub fn run_args(service: &ZenohArgs, run: &str, rendezvous: &[String]) -> ZenohArgs {
    let listen = if service.listen.is_empty() {
        crate::default_listen(&service.connect)
    } else {
        service
            .listen
            .iter()
            .map(|e| match e.rsplit_once(':') {
                Some((host, _port)) => format!("{host}:0"),
                None => e.clone(),
            })
            .collect()
    };
    let connect = if takes_rendezvous(service) && !rendezvous.is_empty() {
        rendezvous.to_vec()
    } else {
        let mut connect = service.connect.clone();
        // A port-0 listener has no address to dial; gossip through the hub introduces the run.
        connect.extend(
            service
                .listen
                .iter()
                .filter(|e| !e.ends_with(":0"))
                .cloned(),
        );
        connect
    };
    ZenohArgs {
        run: run.to_string(),
        listen,
        connect,
        // Several sessions in one process: Zenoh 1.10's low-latency transport can deadlock.
        low_latency: false,
        ..service.clone()
    }
}

/// The hosting hints of an Instantiate (fields 13 and 14), read without the rest of it.
#[derive(Clone, PartialEq, prost::Message)]
struct HostingOf {
    #[prost(uint32, tag = "13")]
    loop_slot: u32,
    #[prost(string, repeated, tag = "14")]
    rendezvous: Vec<String>,
}

/// How many recent run ids a service remembers, so that the Instantiate a run repeats until
/// answered starts one participant, not one per copy (bounded: a study may host millions).
const REMEMBERED_RUNS: usize = 4096;

/// `<participant> serve`: stays up and hosts many runs at once, one participant per run id,
/// started when the run's first Instantiate arrives - like FMU instantiation.
///
/// Each hosted run is a child process: this same executable, as a plain participant of that
/// run. A run's Zenoh session, threads and buffers end with its process, so a service hosting
/// a long study does not grow (in threads each run's closed session left links and memory
/// behind: RSS +70 MB, +20 fds per 100 runs), and a participant that crashes or is killed
/// mid-run takes only its own run down. Runs until the process is stopped.
pub fn serve(args: &ZenohArgs, role: Role) -> Result<(), RuntimeError> {
    let program = std::env::current_exe().map_err(RuntimeError::Executable)?;
    let service_args = ZenohArgs {
        low_latency: false,
        kill_self_at_step: None,
        stall_at_step: None,
        ..args.clone()
    };
    let mut link = Link::open(&service_args, role)?;
    link.subscribe_any_run(&format!("pac/*/{}/instantiate", role.name()))?;
    if takes_rendezvous(args) {
        link.declare_token(&rendezvous_token(role))?;
    }
    link.declare_token(&service_token(role))?;
    let allowed = crate::affinity::allowed_cpus();
    let mut hosted: HashSet<String> = HashSet::new();
    let mut order: VecDeque<String> = VecDeque::new();
    loop {
        let item = link.rx.recv().map_err(|_| RuntimeError::SessionClosed)?;
        let Incoming::Data { key, payload, .. } = item else {
            continue;
        };
        let Some(run) = key.strip_prefix("pac/").and_then(|k| k.split('/').next()) else {
            continue;
        };
        if !key.ends_with("/instantiate") || hosted.contains(run) {
            continue;
        }
        hosted.insert(run.to_string());
        order.push_back(run.to_string());
        if order.len() > REMEMBERED_RUNS {
            if let Some(old) = order.pop_front() {
                hosted.remove(&old);
            }
        }
        // A run's three participants on one CPU, runs at once on different ones (a sweep's
        // jobs): the Instantiate's slot says which. Undecodable, it is the participant's to
        // refuse; it is hosted unpinned.
        let hints = wire::decode::<HostingOf>(&payload).unwrap_or_default();
        let cpu = crate::affinity::slot_cpu_among(hints.loop_slot, &allowed);
        host(&program, role, &run_args(args, run, &hints.rendezvous), cpu);
    }
}

/// Starts the participant of one run as a child process (on `cpu` if given), and a thread
/// that reaps it.
fn host(program: &std::path::Path, role: Role, run_args: &ZenohArgs, cpu: Option<usize>) {
    let run = run_args.run.clone();
    let mut command = std::process::Command::new(program);
    command
        .args(run_args.to_args())
        .stdin(std::process::Stdio::null());
    // The loop's settings, as for `orchestrator run`: pinned, `SCHED_BATCH`, and (a participant
    // process of its own) `LOOP_ZENOH_RUNTIME`; with one session per sweep they keep the soak
    // test's services within its memory limit (docs/decisions/010-zenoh-runtime-threads.md).
    if let Some(cpu) = cpu {
        crate::affinity::pin_command(&mut command, cpu, true);
    }
    match command.spawn() {
        Ok(mut child) => {
            tracing::info!("{} hosts run {run} (process {})", role.name(), child.id());
            std::thread::spawn(move || match child.wait() {
                Ok(status) if status.success() => {}
                Ok(status) => tracing::warn!("{} in run {run}: {status}", role.name()),
                Err(e) => tracing::warn!("{} in run {run}: {e}", role.name()),
            });
        }
        Err(e) => tracing::warn!("{} cannot host run {run}: {e}", role.name()),
    }
}
