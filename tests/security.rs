//! Access control for distributed runs (docs/SECURITY.md): the files `orchestrator certs`
//! writes give a run over mutual TLS with user/password authentication and ACL rules that equals
//! the in-process run; peers without a certificate or a password cannot connect; a peer with the
//! observer's certificate, password and message keys flooding forged actuator commands and the
//! orchestrator's control messages, with the correct envelope and tags, gets none accepted: with
//! the ACL and tags as generated, and with the tags alone (ACL off). A negative control shows
//! the same rogue does disturb a run without either.

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::{free_port, repo, run, sibling, start, Guard};
use protocol::wire::{self, keys, pb, Role};
use runtime::tags::MessageKeys;
use zenoh::qos::CongestionControl;
use zenoh::{Config, Wait};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");
const ROLES: [&str; 3] = ["plant", "observer", "controller"];

/// topic -> (log time, bytes) of every message of a recording, the handshake record aside (it
/// names the run id, which differs between runs).
fn messages(path: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/instantiate" {
            out.entry(m.channel.topic.clone())
                .or_default()
                .push((m.log_time, m.data.into_owned()));
        }
    }
    out
}

/// Whether every message of the in-process run `reference` is in run `run`, byte for byte and
/// in order.
fn same_as_reference(run: &Path, reference: &Path) -> bool {
    let (a, b) = (messages(run), messages(reference));
    b.iter().all(|(topic, m)| a.get(topic) == Some(m))
}

/// Every message of the in-process run `reference` is in the distributed run `run`, byte for
/// byte and in order; `run` has besides only the distributed handshake's topics.
fn assert_same_messages(run: &Path, reference: &Path) {
    let (a, b) = (messages(run), messages(reference));
    let extra: Vec<&String> = a.keys().filter(|t| !b.contains_key(*t)).collect();
    assert_eq!(extra, ["/control", "/ready"], "topics of {}", run.display());
    for (topic, m) in &b {
        assert!(m.len() > 1000 || !topic.ends_with("/out"), "{topic}");
    }
    assert!(
        same_as_reference(run, reference),
        "{} differs from the in-process run",
        run.display()
    );
}

/// The paper scenario over 20 s (20 001 steps): long enough for a rogue to act mid-run.
fn long_scenario(dir: &Path) -> PathBuf {
    let text = fs::read_to_string(repo().join("scenarios/paper.toml"))
        .unwrap()
        .replacen("duration = 5.0", "duration = 20.0", 1);
    let path = dir.join("long.toml");
    fs::write(&path, text).unwrap();
    path
}

fn generate_certs(dir: &Path) -> PathBuf {
    let certs = dir.join("certs");
    let o = run(Path::new(BIN), dir, &["certs", certs.to_str().unwrap()]);
    assert!(o.status.success(), "{}", o.stderr);
    certs
}

/// A remote run on loopback: the orchestrator listens on `endpoint`, each participant connects
/// to it and listens on its own port (so a rogue can reach each). With `certs`, every process
/// uses its generated configuration and TLS endpoints.
struct Run {
    orchestrator: Guard,
    participants: Vec<Guard>,
    endpoint: String,
    started: Instant,
}

fn start_run(dir: &Path, scenario: &Path, id: &str, certs: Option<&Path>, record: &str) -> Run {
    let scheme = if certs.is_some() { "tls" } else { "tcp" };
    let endpoint = format!("{scheme}/127.0.0.1:{}", free_port());
    let config = |role: &str| -> Vec<String> {
        certs.map_or(Vec::new(), |c| {
            vec![
                "--zenoh-config".into(),
                c.join(format!("{role}.json5")).display().to_string(),
            ]
        })
    };
    let started = Instant::now();
    let mut args: Vec<String> = [
        "run",
        scenario.to_str().unwrap(),
        "--remote",
        "--run",
        id,
        "--listen",
        &endpoint,
        "--record",
        record,
        "--timeout",
        "30",
    ]
    .map(String::from)
    .to_vec();
    args.extend(config("orchestrator"));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let orchestrator = start(Path::new(BIN), dir, "orchestrator", &args);
    Run {
        orchestrator,
        participants: Vec::new(),
        endpoint,
        started,
    }
}

impl Run {
    /// Starts the participants once the orchestrator listens (polled, deadline 30 s), so that
    /// the time to the orchestrator's exit is the run's and not the design's.
    fn start_participants(&mut self, dir: &Path, id: &str, certs: Option<&Path>) {
        let address = self
            .endpoint
            .split_once('/')
            .map_or("", |(_, a)| a)
            .to_string();
        let deadline = Instant::now() + Duration::from_secs(30);
        while std::net::TcpStream::connect(&address).is_err() {
            assert!(Instant::now() < deadline, "the orchestrator never listened");
            std::thread::sleep(Duration::from_millis(20));
        }
        self.started = Instant::now();
        let scheme = if certs.is_some() { "tls" } else { "tcp" };
        for role in ROLES {
            let listen = format!("{scheme}/127.0.0.1:{}", free_port());
            let mut args: Vec<String> = [
                "--run",
                id,
                "--connect",
                &self.endpoint,
                "--listen",
                &listen,
                "--timeout",
                "30",
            ]
            .map(String::from)
            .to_vec();
            if let Some(c) = certs {
                args.push("--zenoh-config".into());
                args.push(c.join(format!("{role}.json5")).display().to_string());
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            self.participants
                .push(start(&sibling(BIN, role), dir, role, &args));
        }
    }

    /// Waits for every process; Ok(seconds, the orchestrator's stdout) when all succeeded,
    /// Err(the orchestrator's stderr and every participant's).
    fn finish(self) -> Result<(f64, String), String> {
        let o = self.orchestrator.finish();
        let took = self.started.elapsed().as_secs_f64();
        let others: Vec<_> = self.participants.into_iter().map(Guard::finish).collect();
        if !o.status.success() {
            // Every participant's exit and stderr: the orchestrator sees only that one left.
            let mut report = o.stderr;
            for (role, p) in ROLES.iter().zip(&others) {
                report.push_str(&format!("\n--- {role}: {} ---\n{}", p.status, p.stderr));
            }
            return Err(report);
        }
        for p in others {
            assert!(p.status.success(), "participant: {}", p.stderr);
        }
        Ok((took, o.stdout))
    }
}

fn set(c: &mut Config, key: &str, value: &str) {
    c.insert_json5(key, value)
        .unwrap_or_else(|e| panic!("{key} = {value}: {e}"));
}

/// How a rogue session is configured.
#[derive(Debug, Clone, Copy)]
enum Rogue {
    /// The observer's configuration file as generated (the positive control).
    Observer,
    /// Zenoh's defaults: no TLS material, no password.
    Plain,
    /// TLS that trusts the CA but presents no client certificate; the observer's password.
    NoCertificate,
    /// The observer's certificate, no user/password.
    NoPassword,
    /// The observer's certificate and user, a wrong password.
    WrongPassword,
}

/// A session config that dials `connect` once and fails to open if that dial fails.
fn rogue_config(certs: &Path, rogue: Rogue, connect: &str, listen: Option<&str>) -> Config {
    let mut c = match rogue {
        Rogue::Plain => {
            let mut c = Config::default();
            set(&mut c, "mode", "\"peer\"");
            set(&mut c, "scouting/multicast/enabled", "false");
            c
        }
        _ => Config::from_file(certs.join("observer.json5")).unwrap(),
    };
    // A rogue enforces nothing itself.
    if !matches!(rogue, Rogue::Plain) {
        set(&mut c, "access_control/enabled", "false");
    }
    match rogue {
        Rogue::NoCertificate => {
            set(&mut c, "transport/link/tls/enable_mtls", "false");
            set(&mut c, "transport/link/tls/connect_private_key", "null");
            set(&mut c, "transport/link/tls/connect_certificate", "null");
        }
        Rogue::NoPassword => {
            set(&mut c, "transport/auth/usrpwd/user", "null");
            set(&mut c, "transport/auth/usrpwd/password", "null");
        }
        Rogue::WrongPassword => set(&mut c, "transport/auth/usrpwd/password", "\"guessed\""),
        Rogue::Observer | Rogue::Plain => {}
    }
    set(&mut c, "connect/endpoints", &format!("[{connect:?}]"));
    let listen: Vec<&str> = listen.into_iter().collect();
    set(&mut c, "listen/endpoints", &format!("{listen:?}"));
    set(&mut c, "connect/timeout_ms", "0");
    set(&mut c, "connect/exit_on_failure", "true");
    c
}

/// The rogue sessions live in this test process: give them the binaries' Zenoh runtime, whose
/// one receive worker also runs the transmit tasks. Without it Zenoh 1.10's TLS link reads and
/// writes one rustls connection from two threads at once (docs/SECURITY.md), and under the
/// flood that corrupted the rogue's connection state: this test process aborted on an
/// allocation of 139 TB in `rustls::ConnectionCommon::check_error` (seen once in four runs).
/// Read by Zenoh when the process opens its first session.
fn tls_safe_zenoh_runtime() {
    runtime::configure_process();
}

/// Opens a rogue session, polling until the orchestrator listens (deadline 30 s).
fn open_rogue(certs: &Path, rogue: Rogue, endpoint: &str, listen: &str) -> zenoh::Session {
    tls_safe_zenoh_runtime();
    let listen = Some(listen);
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match zenoh::open(rogue_config(certs, rogue, endpoint, listen)).wait() {
            Ok(s) => return s,
            Err(e) if Instant::now() > deadline => panic!("the orchestrator never listened: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

#[test]
fn certs_refuses_existing_files_and_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let certs = generate_certs(dir.path());
    let mut names = common::listing(&certs);
    names.sort();
    assert_eq!(names.len(), 18, "{names:?}");
    for role in ["plant", "observer", "controller", "orchestrator"] {
        for suffix in [".pem", "-key.pem", ".json5", "-keys.toml"] {
            assert!(names.contains(&format!("{role}{suffix}")), "{names:?}");
        }
    }
    // Each role's keys file holds the keys of its own pairs only: the plant's check of the
    // controller is the controller's tag for the plant, and no other file has that key.
    let keys: BTreeMap<&str, toml::Table> = ["plant", "observer", "controller", "orchestrator"]
        .iter()
        .map(|r| {
            let text = fs::read_to_string(certs.join(format!("{r}-keys.toml"))).unwrap();
            (*r, text.parse::<toml::Table>().unwrap())
        })
        .collect();
    let key = |role: &str, table: &str, peer: &str| keys[role][table][peer].as_str().unwrap();
    let controller_to_plant = key("controller", "send", "plant");
    assert_eq!(key("plant", "receive", "controller"), controller_to_plant);
    for other in ["observer", "orchestrator"] {
        let text = fs::read_to_string(certs.join(format!("{other}-keys.toml"))).unwrap();
        assert!(
            !text.contains(controller_to_plant),
            "{other} holds controller -> plant"
        );
    }
    let before = fs::read(certs.join("ca.pem")).unwrap();
    let c = certs.to_str().unwrap();
    let again = run(Path::new(BIN), dir.path(), &["certs", c]);
    assert_eq!(again.status.code(), Some(2), "{}", again.stderr);
    assert!(
        again
            .stderr
            .contains(&format!("{c}/ca.pem: already exists")),
        "{}",
        again.stderr
    );
    assert_eq!(fs::read(certs.join("ca.pem")).unwrap(), before);
    let forced = run(Path::new(BIN), dir.path(), &["certs", c, "--force"]);
    assert!(forced.status.success(), "{}", forced.stderr);
    assert_ne!(fs::read(certs.join("ca.pem")).unwrap(), before);
    // A directory under a file cannot be made: named, exit 2.
    fs::write(dir.path().join("file"), "x").unwrap();
    let under = dir.path().join("file/sub");
    let o = run(
        Path::new(BIN),
        dir.path(),
        &["certs", under.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
    assert!(o.stderr.contains(under.to_str().unwrap()), "{}", o.stderr);
    // A bad host name: named, exit 2, nothing written.
    let fresh = dir.path().join("fresh");
    let o = run(
        Path::new(BIN),
        dir.path(),
        &["certs", fresh.to_str().unwrap(), "--hosts", "bad host"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
    assert!(o.stderr.contains("bad host"), "{}", o.stderr);
    assert!(common::listing(&fresh).is_empty());
    // The generated file keeps its TLS and ACL settings through ZenohArgs; --connect and
    // --listen replace its endpoints and nothing else is added.
    let args = runtime::ZenohArgs {
        zenoh_config: Some(certs.join("plant.json5")),
        connect: vec!["tls/127.0.0.1:7447".into()],
        ..Default::default()
    };
    let config = args.config().unwrap();
    let get = |key: &str| config.get_json(key).unwrap();
    assert_eq!(get("transport/link/tls/enable_mtls"), "true");
    assert_eq!(get("access_control/enabled"), "true");
    assert_eq!(get("access_control/default_permission"), "\"deny\"");
    assert_eq!(get("transport/link/protocols"), "[\"tls\"]");
    assert_eq!(get("transport/auth/usrpwd/user"), "\"plant\"");
    assert!(
        get("metadata").contains("plant-keys.toml"),
        "{}",
        get("metadata")
    );
    assert_eq!(get("connect/endpoints"), "[\"tls/127.0.0.1:7447\"]");
    assert_eq!(get("listen/endpoints"), "[\"tls/0.0.0.0:0\"]");
}

#[test]
fn a_run_over_mutual_tls_with_acl_equals_the_in_process_run_and_unauthenticated_peers_are_refused()
{
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let certs = generate_certs(d);
    let scenario = long_scenario(d);
    let s = scenario.to_str().unwrap();
    let local = run(
        Path::new(BIN),
        d,
        &["run", s, "--in-process", "--record", "i.mcap", "--quiet"],
    );
    assert!(local.status.success(), "{}", local.stderr);

    tls_safe_zenoh_runtime();
    let mut tls = start_run(d, &scenario, "tls", Some(&certs), "tls.mcap");
    // The positive control: the observer's own file connects (and so the orchestrator listens).
    let control = open_rogue(&certs, Rogue::Observer, &tls.endpoint, "tls/127.0.0.1:0");
    let _ = control.close().wait();
    // (a) Without a certificate or a password a peer cannot open a link.
    for rogue in [
        Rogue::Plain,
        Rogue::NoCertificate,
        Rogue::NoPassword,
        Rogue::WrongPassword,
    ] {
        // The plain session speaks unencrypted Zenoh to the TLS port.
        let endpoint = match rogue {
            Rogue::Plain => tls.endpoint.replacen("tls/", "tcp/", 1),
            _ => tls.endpoint.clone(),
        };
        let c = rogue_config(&certs, rogue, &endpoint, None);
        match zenoh::open(c).wait() {
            Ok(_) => panic!("{rogue:?}: the rogue's session connected"),
            Err(e) => eprintln!("{rogue:?}: refused: {e}"),
        }
    }
    // A participant binary without the configuration does not join either; had it joined, it
    // would hold the controller role and the run below would not equal the in-process one.
    let plain = run(
        &sibling(BIN, "controller"),
        d,
        &["--run", "tls", "--connect", &tls.endpoint, "--timeout", "3"],
    );
    assert!(!plain.status.success(), "a plain controller joined");
    eprintln!("plain controller: {}", plain.stderr.trim());

    tls.start_participants(d, "tls", Some(&certs));
    let (tls_seconds, _) = tls.finish().expect("the TLS run failed");
    assert_same_messages(&d.join("tls.mcap"), &d.join("i.mcap"));

    // The same run over plain TCP, for the cost of TLS.
    let mut tcp = start_run(d, &scenario, "tcp", None, "tcp.mcap");
    tcp.start_participants(d, "tcp", None);
    let (tcp_seconds, _) = tcp.finish().expect("the TCP run failed");
    assert_same_messages(&d.join("tcp.mcap"), &d.join("i.mcap"));
    let (t, p) = (messages(&d.join("tls.mcap")), messages(&d.join("tcp.mcap")));
    assert!(
        t["/control"] == p["/control"],
        "the orchestrator's control messages differ"
    );
    eprintln!(
        "20 001 steps: TLS + ACL run {tls_seconds:.2} s, plain TCP run {tcp_seconds:.2} s \
         (participants' start to the orchestrator's exit)"
    );
}

/// What a flood published.
struct Flood {
    sent: u64,
    seconds: f64,
}

impl Flood {
    fn rate(&self) -> f64 {
        self.sent as f64 / self.seconds.max(1e-9)
    }
}

/// Floods run `id` from the moment the plant has started stepping until the orchestrator exits
/// (at most 120 s), as fast as one thread publishes: forged actuator commands, and in every
/// thousand one Control TERMINATE and one Instantiate, all with the run's envelope and, with
/// `keys` (the observer's), tags made with them. Reliable and blocking on congestion, so what
/// is counted left the rogue.
fn flood(
    session: &zenoh::Session,
    id: &str,
    keys: Option<&MessageKeys>,
    orchestrator: &mut Guard,
) -> Flood {
    let (tx, rx) = mpsc::channel();
    let _started = session
        .liveliness()
        .declare_subscriber(format!("pac/{id}/started/plant"))
        .history(true)
        .callback(move |_| {
            let _ = tx.send(());
        })
        .wait()
        .unwrap();
    // The plant's token reaches the rogue only over a direct link to the plant (peers do not
    // forward each other's declarations): from here on the rogue's puts reach the plant.
    rx.recv_timeout(Duration::from_secs(60))
        .expect("the rogue never saw the plant start");
    let terminate = wire::encode(&pb::Control {
        command: pb::control::Command::Terminate as i32,
        reason: "rogue".into(),
    });
    let put = |key: String, payload: Vec<u8>| {
        let envelope = wire::encode(&pb::Envelope {
            protocol_version: wire::PROTOCOL_VERSION,
            run_id: id.into(),
            to: String::new(),
            tags: keys.map_or(Vec::new(), |k| k.tag(&key, "", &payload)),
        });
        session
            .put(key, payload)
            .attachment(envelope)
            .congestion_control(CongestionControl::Block)
            .wait()
            .unwrap();
    };
    let (actuation, control, instantiate) = (
        keys::output(id, Role::Controller),
        keys::control(id),
        keys::instantiate(id, Role::Plant),
    );
    let started = Instant::now();
    let deadline = started + Duration::from_secs(120);
    let (mut sent, mut step) = (0u64, 0u64);
    loop {
        put(control.clone(), terminate.clone());
        put(instantiate.clone(), terminate.clone());
        for _ in 0..998 {
            let forged = pb::ControllerOutput {
                step,
                t: step as f64 * 1e-3,
                actuation: 1e4,
                integral: 0.0,
            };
            put(actuation.clone(), wire::encode(&forged));
            step = (step + 1) % 20_001;
        }
        sent += 1000;
        let exited = orchestrator.child.try_wait().unwrap();
        if exited.is_some() || Instant::now() > deadline {
            return Flood {
                sent,
                seconds: started.elapsed().as_secs_f64(),
            };
        }
    }
}

/// Whether every message recorded in `run` is the in-process run's message at its place on
/// its topic (a run that stopped early recorded a prefix of it): nothing forged was taken.
fn a_prefix_of_reference(run: &Path, reference: &Path) -> bool {
    let (a, b) = (messages(run), messages(reference));
    a.iter()
        .filter(|(topic, _)| b.contains_key(*topic))
        .all(|(topic, m)| b[topic].starts_with(m))
}

/// The outcome a flooded secured run may have: it completed equal to the in-process run, or it
/// failed naming the cause with a readable recording of what it took, all of it genuine. Returns
/// the orchestrator's stdout when it completed.
fn completed_untouched_or_failed_cleanly(
    leg: &str,
    result: Result<(f64, String), String>,
    recording: &Path,
    reference: &Path,
) -> Option<String> {
    match result {
        Ok((seconds, stdout)) => {
            assert_same_messages(recording, reference);
            eprintln!(
                "{leg}: the flooded run completed in {seconds:.2} s, equal to the in-process run"
            );
            Some(stdout)
        }
        Err(report) => {
            let cause = report.lines().find(|l| l.starts_with("orchestrator:"));
            assert!(cause.is_some(), "{leg}: no cause named:\n{report}");
            assert!(
                a_prefix_of_reference(recording, reference),
                "{leg}: the failed run recorded a message the in-process run does not have"
            );
            eprintln!(
                "{leg}: the flooded run failed cleanly: {}",
                cause.unwrap_or_default()
            );
            None
        }
    }
}

/// How many messages the orchestrator's summary says it dropped for want of a valid tag.
fn unauthenticated_in(summary: &str) -> u64 {
    summary
        .lines()
        .filter(|l| l.trim_start().starts_with("ignored "))
        .flat_map(|l| l.rsplit(": ").next().unwrap_or_default().split(", "))
        .find_map(|part| part.trim().strip_suffix(" without a valid tag"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

/// The generated configurations with the access control switched off: what is left against a
/// rogue with the observer's credentials is the message tags.
fn without_acl(certs: &Path, dir: &Path) -> PathBuf {
    let out = dir.join("tags-only");
    fs::create_dir_all(&out).unwrap();
    for role in ["orchestrator", "plant", "observer", "controller"] {
        let text = fs::read_to_string(certs.join(format!("{role}.json5"))).unwrap();
        let json: String = text.lines().filter(|l| !l.starts_with("//")).collect();
        let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
        value["access_control"]["enabled"] = serde_json::Value::Bool(false);
        fs::write(out.join(format!("{role}.json5")), value.to_string()).unwrap();
    }
    out
}

#[test]
fn a_peer_with_the_observers_credentials_flooding_forgeries_gets_none_accepted() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let certs = generate_certs(d);
    let observer_keys = MessageKeys::load(&certs.join("observer-keys.toml"), Role::Observer)
        .expect("the observer's keys");
    let scenario = long_scenario(d);
    let s = scenario.to_str().unwrap();
    let local = run(
        Path::new(BIN),
        d,
        &["run", s, "--in-process", "--record", "i.mcap", "--quiet"],
    );
    assert!(local.status.success(), "{}", local.stderr);
    let reference = d.join("i.mcap");

    // (b) The generated setup (TLS, ACL and tags), flooded by a peer holding the observer's
    // certificate, password and message keys.
    let mut secured = start_run(d, &scenario, "acl", Some(&certs), "acl.mcap");
    let rogue = open_rogue(
        &certs,
        Rogue::Observer,
        &secured.endpoint,
        "tls/127.0.0.1:0",
    );
    secured.start_participants(d, "acl", Some(&certs));
    let sent = flood(
        &rogue,
        "acl",
        Some(&observer_keys),
        &mut secured.orchestrator,
    );
    let _ = rogue.close().wait();
    eprintln!(
        "ACL + tags: {} forged messages in {:.2} s ({:.0} messages/s)",
        sent.sent,
        sent.seconds,
        sent.rate()
    );
    if let Some(stdout) = completed_untouched_or_failed_cleanly(
        "ACL + tags",
        secured.finish(),
        &d.join("acl.mcap"),
        &reference,
    ) {
        // What got past the ACL to the orchestrator and was dropped for its tag (0 when the
        // ACL held).
        let past = unauthenticated_in(&stdout);
        eprintln!(
            "ACL + tags: {past} forgeries passed the orchestrator's ACL, dropped for their tags"
        );
    }

    // (c) The tags alone: the access control off in every file, so the forgeries reach the
    // receivers and only their tags tell them apart.
    let tags_only = without_acl(&certs, d);
    let mut tagged = start_run(d, &scenario, "tags", Some(&tags_only), "tags.mcap");
    let rogue = open_rogue(&certs, Rogue::Observer, &tagged.endpoint, "tls/127.0.0.1:0");
    tagged.start_participants(d, "tags", Some(&tags_only));
    let sent = flood(
        &rogue,
        "tags",
        Some(&observer_keys),
        &mut tagged.orchestrator,
    );
    let _ = rogue.close().wait();
    eprintln!(
        "tags only: {} forged messages in {:.2} s ({:.0} messages/s)",
        sent.sent,
        sent.seconds,
        sent.rate()
    );
    if let Some(stdout) = completed_untouched_or_failed_cleanly(
        "tags only",
        tagged.finish(),
        &d.join("tags.mcap"),
        &reference,
    ) {
        // The orchestrator audits every key of its run: without the ACL the forgeries reached
        // it, and it dropped them for their tags (had they not reached it, this proves nothing).
        let dropped = unauthenticated_in(&stdout);
        eprintln!("tags only: the orchestrator dropped {dropped} messages without a valid tag");
        assert!(
            dropped > 0,
            "no forgery reached the orchestrator:\n{stdout}"
        );
    }

    // Negative control: the same rogue against a run without access control or tags breaks it.
    let mut open = start_run(d, &scenario, "open", None, "open.mcap");
    let rogue = open_rogue(&certs, Rogue::Plain, &open.endpoint, "tcp/127.0.0.1:0");
    open.start_participants(d, "open", None);
    let sent = flood(&rogue, "open", None, &mut open.orchestrator);
    let _ = rogue.close().wait();
    // The participants may have been terminated by the rogue: only the orchestrator counts.
    let o = open.orchestrator.finish();
    drop(open.participants);
    if o.status.success() {
        assert!(
            !same_as_reference(&d.join("open.mcap"), &reference),
            "the rogue's {} messages did not disturb a run without ACL: the test proves nothing",
            sent.sent
        );
    } else {
        let last = o.stderr.lines().last().unwrap_or_default();
        eprintln!("without ACL or tags the run failed: {last}");
    }
}
