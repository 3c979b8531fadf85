//! Across hosts: orchestrator and participants each in their own network namespace with their
//! own address, joined by a bridge, running the paper scenario; and what a cut link does to such
//! a run. Needs CAP_NET_ADMIN (root); the tests say SKIPPED with the reason when namespaces
//! cannot be created.
//!
//! Addresses 10.231.0.0/24 exist only inside the namespaces this test creates and removes.

mod common;

use std::fs;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{repo, run, sibling, start, Guard};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// The namespaces of one test: removed on drop (which removes their links too).
struct Hosts {
    names: Vec<String>,
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = ip(&["netns", "del", n]);
        }
    }
}

/// A bridge namespace and one namespace per host, each host at 10.231.0.<i + 1>.
fn make_hosts(tag: &str, hosts: &[&str]) -> Result<Hosts, String> {
    let bridge = format!("pac{tag}br");
    let mut made = Hosts { names: Vec::new() };
    ip(&["netns", "add", &bridge])?;
    made.names.push(bridge.clone());
    ip(&["-n", &bridge, "link", "add", "br0", "type", "bridge"])?;
    ip(&["-n", &bridge, "link", "set", "br0", "up"])?;
    for (i, host) in hosts.iter().enumerate() {
        let ns = format!("pac{tag}{host}");
        ip(&["netns", "add", &ns])?;
        made.names.push(ns.clone());
        let (inside, outside) = (format!("e{i}"), format!("b{i}"));
        ip(&[
            "-n", &ns, "link", "add", &inside, "type", "veth", "peer", "name", &outside, "netns",
            &bridge,
        ])?;
        ip(&["-n", &bridge, "link", "set", &outside, "master", "br0"])?;
        ip(&["-n", &bridge, "link", "set", &outside, "up"])?;
        ip(&[
            "-n",
            &ns,
            "addr",
            "add",
            &format!("10.231.0.{}/24", i + 1),
            "dev",
            &inside,
        ])?;
        ip(&["-n", &ns, "link", "set", &inside, "up"])?;
        ip(&["-n", &ns, "link", "set", "lo", "up"])?;
    }
    Ok(made)
}

/// The hosts of a run: the orchestrator, then plant, observer and controller.
const HOSTS: [&str; 4] = ["orch", "plant", "obs", "ctrl"];

/// Starts the orchestrator (`run SCENARIO --remote ...` plus `orchestrator_args`) and the three
/// participants (plus `participant_args`), each in its own namespace.
fn start_across(
    tag: &str,
    dir: &Path,
    scenario: &str,
    orchestrator_args: &[&str],
    participant_args: &[&str],
) -> (Guard, Vec<Guard>) {
    let endpoint = "tcp/10.231.0.1:7447";
    let exec = |host: &str| format!("pac{tag}{host}");
    let orch_ns = exec("orch");
    let mut args = vec![
        "netns",
        "exec",
        &orch_ns,
        BIN,
        "run",
        scenario,
        "--remote",
        "--run",
        "netns",
        "--listen",
        endpoint,
        "--timeout",
        "60",
    ];
    args.extend(orchestrator_args);
    let orchestrator = start(Path::new("ip"), dir, "orchestrator", &args);
    let roles = [
        ("plant", "plant", 2),
        ("observer", "obs", 3),
        ("controller", "ctrl", 4),
    ];
    let participants = roles
        .iter()
        .map(|(role, host, i)| {
            let program = sibling(BIN, role);
            let listen = format!("tcp/10.231.0.{i}:7447");
            let ns = exec(host);
            let mut args = vec![
                "netns",
                "exec",
                &ns,
                program.to_str().unwrap(),
                "--run",
                "netns",
                "--connect",
                endpoint,
                "--listen",
                &listen,
                "--timeout",
                "60",
            ];
            args.extend(participant_args);
            start(Path::new("ip"), dir, role, &args)
        })
        .collect();
    (orchestrator, participants)
}

/// The namespaces of a test, or None (after printing SKIPPED) without CAP_NET_ADMIN.
fn hosts_or_skip(tag: &str) -> Option<Hosts> {
    named_hosts_or_skip(tag, &HOSTS)
}

fn named_hosts_or_skip(tag: &str, hosts: &[&str]) -> Option<Hosts> {
    match make_hosts(tag, hosts) {
        Ok(h) => Some(h),
        Err(e) => {
            println!("SKIPPED: needs CAP_NET_ADMIN to create network namespaces ({e})");
            None
        }
    }
}

fn in_process_csv(dir: &Path, scenario: &str, out: &str) -> Vec<u8> {
    let local = run(
        Path::new(BIN),
        dir,
        &["run", scenario, "--in-process", "--csv", out],
    );
    assert!(local.status.success(), "{}", local.stderr);
    fs::read(dir.join(out)).unwrap()
}

#[test]
fn paper_scenario_across_four_network_namespaces() {
    let tag = format!("{}", std::process::id() % 100_000);
    let Some(_hosts) = hosts_or_skip(&tag) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let s = scenario.to_str().unwrap();
    let (orchestrator, participants) =
        start_across(&tag, dir.path(), s, &["--csv", "net.csv"], &[]);
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}\n{}", out.stdout, out.stderr);
    for p in participants {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    assert!(
        fs::read(dir.path().join("net.csv")).unwrap() == in_process_csv(dir.path(), s, "local.csv"),
        "the run across namespaces differs from the in-process run"
    );
}

/// The plant's link (its veth end on the bridge), cut and restored.
fn plant_link(tag: &str, up: bool) {
    let bridge = format!("pac{tag}br");
    let state = if up { "up" } else { "down" };
    ip(&["-n", &bridge, "link", "set", "b1", state]).unwrap();
}

/// Waits (bounded) until the run has written `rows` CSV rows (to the CSV's partial file,
/// renamed when the run completes): it is stepping.
fn await_rows(csv: &Path, rows: usize, orchestrator: &mut Guard) {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let n = fs::read(csv).map(|b| b.iter().filter(|c| **c == b'\n').count());
        if n.is_ok_and(|n| n > rows) {
            return;
        }
        assert!(
            orchestrator.child.try_wait().unwrap().is_none(),
            "the run ended before it was cut"
        );
        assert!(
            Instant::now() < deadline,
            "the run never got to {rows} rows"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A run long enough to be cut in the middle (30 001 steps).
fn long_scenario(dir: &Path) -> String {
    let text = fs::read_to_string(repo().join("scenarios/paper.toml"))
        .unwrap()
        .replacen("duration = 5.0", "duration = 30.0", 1);
    let path = dir.join("long.toml");
    fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn a_link_cut_shorter_than_the_step_timeout_is_ridden_out_unchanged() {
    let tag = format!("{}s", std::process::id() % 100_000);
    let Some(_hosts) = hosts_or_skip(&tag) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let s = long_scenario(dir.path());
    let (mut orchestrator, participants) = start_across(
        &tag,
        dir.path(),
        &s,
        &["--csv", "net.csv", "--step-timeout", "10"],
        &["--step-timeout", "10"],
    );
    await_rows(
        &dir.path().join(".net.csv.partial"),
        2_000,
        &mut orchestrator,
    );
    // 1.5 s without the plant: TCP retransmits, Zenoh's lease (10 s) holds, and the
    // orchestrator's step timeout (10 s) is not reached.
    plant_link(&tag, false);
    std::thread::sleep(Duration::from_millis(1500));
    plant_link(&tag, true);
    assert!(
        orchestrator.child.try_wait().unwrap().is_none(),
        "the run ended during the cut"
    );
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}\n{}", out.stdout, out.stderr);
    for p in participants {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    assert!(
        fs::read(dir.path().join("net.csv")).unwrap() == in_process_csv(dir.path(), &s, "i.csv"),
        "the run with a cut link differs from the in-process run"
    );
}

#[test]
fn a_link_cut_longer_than_the_step_timeout_ends_the_run_cleanly_with_the_recording_intact() {
    let tag = format!("{}l", std::process::id() % 100_000);
    let Some(_hosts) = hosts_or_skip(&tag) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let s = long_scenario(dir.path());
    let (mut orchestrator, participants) = start_across(
        &tag,
        dir.path(),
        &s,
        &[
            "--csv",
            "net.csv",
            "--record",
            "r.mcap",
            "--quiet",
            "--step-timeout",
            "2",
        ],
        &["--step-timeout", "2"],
    );
    await_rows(
        &dir.path().join(".net.csv.partial"),
        2_000,
        &mut orchestrator,
    );
    plant_link(&tag, false);
    let cut = Instant::now();
    let out = orchestrator.finish();
    let noticed = cut.elapsed();
    plant_link(&tag, true);
    assert_eq!(out.status.code(), Some(1), "{}", out.stderr);
    // The plant's last output before the cut can reach the orchestrator and not the observer
    // or the controller (separate links, cut at once): then the step that times out waits for
    // one of those, which waits for the plant. The run names a participant whose outputs stopped
    // (seen: plant, observer and controller in three runs); which one is the cut's timing.
    let timed_out = |role: &str| {
        out.stderr.contains(&format!(
            "timed out after 2 s (the step timeout) waiting for the {role}'s outputs"
        ))
    };
    assert!(
        ["plant", "observer", "controller"]
            .into_iter()
            .any(timed_out),
        "{}",
        out.stderr
    );
    eprintln!("a cut of the plant's link ended the run {noticed:.2?} after the cut");
    // Everybody leaves: the observer and controller on the orchestrator's Terminate, the
    // plant on its own step timeout or the Terminate once the link is back.
    for p in participants {
        let o = p.finish();
        assert!(
            !o.status.success(),
            "a participant claims success: {}",
            o.stderr
        );
    }
    let bytes = fs::read(dir.path().join("r.mcap")).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "not indexed"
    );
    let mut counts = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        *counts
            .entry(m.unwrap().channel.topic.clone())
            .or_insert(0u64) += 1;
    }
    let steps = counts["/plant/out"];
    assert!(steps > 2_000, "{counts:?}");
    for topic in ["/observer/out", "/controller/out"] {
        assert_eq!(counts[topic], steps, "{topic}: {counts:?}");
    }
}

/// Hosts of a run through a router: the router at 10.231.0.1, then the orchestrator and the
/// participants, none of which can be dialled by the others (clients do not listen).
const ROUTED_HOSTS: [&str; 5] = ["router", "orch", "plant", "obs", "ctrl"];

#[test]
fn paper_scenario_with_every_process_a_client_of_one_zenoh_router() {
    let tag = format!("{}r", std::process::id() % 100_000);
    let Some(_hosts) = named_hosts_or_skip(&tag, &ROUTED_HOSTS) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let s = scenario.to_str().unwrap();
    let router_endpoint = "tcp/10.231.0.1:7447";
    let ns = |host: &str| format!("pac{tag}{host}");
    let client = [
        "--mode",
        "client",
        "--connect",
        router_endpoint,
        "--timeout",
        "60",
    ];
    let (orch_ns, router_ns) = (ns("orch"), ns("router"));
    let mut args = vec![
        "netns", "exec", &orch_ns, BIN, "run", s, "--remote", "--run", "routed",
    ];
    args.extend(client);
    args.extend(["--csv", "net.csv", "--quiet"]);
    let orchestrator = start(Path::new("ip"), dir.path(), "orchestrator", &args);
    let participants: Vec<_> = [
        ("plant", "plant"),
        ("observer", "obs"),
        ("controller", "ctrl"),
    ]
    .iter()
    .map(|(role, host)| {
        let program = sibling(BIN, role);
        let host_ns = ns(host);
        let mut args = vec!["netns", "exec", &host_ns, program.to_str().unwrap()];
        args.extend(["--run", "routed"]);
        args.extend(client);
        start(Path::new("ip"), dir.path(), role, &args)
    })
    .collect();
    // The router comes up last: clients keep dialling it for their --timeout, so the order in
    // which a site starts its processes does not matter.
    let router = start(
        Path::new("ip"),
        dir.path(),
        "router",
        &[
            "netns",
            "exec",
            &router_ns,
            BIN,
            "router",
            "--listen",
            router_endpoint,
        ],
    );
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}\n{}", out.stdout, out.stderr);
    for p in participants {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    // Every message went through the router: stopping it ends it cleanly.
    let pid = router.child.id() as i32;
    // SAFETY: kill(2) on our own child, still running (its Guard waits for it below).
    unsafe {
        libc::kill(pid, libc::SIGTERM);
    }
    let stopped = router.finish();
    assert!(stopped.status.success(), "router: {}", stopped.stderr);
    assert!(
        stopped.stdout.contains("listening on tcp/10.231.0.1:7447"),
        "{}",
        stopped.stdout
    );
    assert!(
        fs::read(dir.path().join("net.csv")).unwrap() == in_process_csv(dir.path(), s, "local.csv"),
        "the run through the router differs from the in-process run"
    );
}
