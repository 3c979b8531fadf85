//! Across hosts: orchestrator and participants each in their own network namespace with their
//! own address, joined by a bridge, running the paper scenario. Needs CAP_NET_ADMIN (root); the
//! test says SKIPPED with the reason when namespaces cannot be created.
//!
//! Addresses 10.231.0.0/24 exist only inside the namespaces this test creates and removes.

mod common;

use std::fs;
use std::path::Path;
use std::process::Command;

use common::{repo, run, sibling, start};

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

#[test]
fn paper_scenario_across_four_network_namespaces() {
    let tag = format!("{}", std::process::id() % 100_000);
    let hosts = ["orch", "plant", "obs", "ctrl"];
    let _hosts = match make_hosts(&tag, &hosts) {
        Ok(h) => h,
        Err(e) => {
            println!("SKIPPED: needs CAP_NET_ADMIN to create network namespaces ({e})");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let s = scenario.to_str().unwrap();
    let endpoint = "tcp/10.231.0.1:7447";
    let exec = |host: &str| format!("pac{tag}{host}");
    let orchestrator = start(
        Path::new("ip"),
        dir.path(),
        "orchestrator",
        &[
            "netns",
            "exec",
            &exec("orch"),
            BIN,
            "run",
            s,
            "--remote",
            "--run",
            "netns",
            "--listen",
            endpoint,
            "--csv",
            "net.csv",
            "--timeout",
            "60",
        ],
    );
    let roles = [
        ("plant", "plant", 2),
        ("observer", "obs", 3),
        ("controller", "ctrl", 4),
    ];
    let participants: Vec<_> = roles
        .iter()
        .map(|(role, host, i)| {
            let program = sibling(BIN, role);
            let listen = format!("tcp/10.231.0.{i}:7447");
            start(
                Path::new("ip"),
                dir.path(),
                role,
                &[
                    "netns",
                    "exec",
                    &exec(host),
                    program.to_str().unwrap(),
                    "--run",
                    "netns",
                    "--connect",
                    endpoint,
                    "--listen",
                    &listen,
                    "--timeout",
                    "60",
                ],
            )
        })
        .collect();
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}\n{}", out.stdout, out.stderr);
    for p in participants {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    let local = run(
        Path::new(BIN),
        dir.path(),
        &["run", s, "--in-process", "--csv", "local.csv"],
    );
    assert!(local.status.success());
    assert!(
        fs::read(dir.path().join("net.csv")).unwrap()
            == fs::read(dir.path().join("local.csv")).unwrap(),
        "the run across namespaces differs from the in-process run"
    );
}
