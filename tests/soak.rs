//! Soak: participant services host a few hundred short runs (a sweep round after round, one
//! round with hosted participants killed mid-run, one after a service was killed and
//! restarted) and do not grow: each service's RSS, open file descriptors and threads after
//! the last round stay within a stated bound of their values after the first, read from /proc;
//! and the undisturbed runs print nothing, in the sweep or in the services.

mod common;

use std::fs;
use std::path::Path;
use std::time::{Duration, Instant};

use common::{free_port, repo, run, sibling, start, Guard};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");
const ROLES: [&str; 3] = ["plant", "observer", "controller"];

/// A service's footprint: resident memory (kB), open file descriptors, threads.
#[derive(Debug, Clone, Copy)]
struct Footprint {
    rss_kb: u64,
    fds: usize,
    threads: u64,
}

fn footprint(pid: u32) -> Footprint {
    let status = fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let field = |name: &str| -> u64 {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{name} not in /proc/{pid}/status"))
    };
    Footprint {
        rss_kb: field("VmRSS:"),
        fds: fs::read_dir(format!("/proc/{pid}/fd")).unwrap().count(),
        threads: field("Threads:"),
    }
}

/// The children of `pid` that host a sweep run.
fn hosted_runs(pid: u32) -> Vec<i32> {
    common::processes_with("sweep-")
        .into_iter()
        .filter(|child| {
            fs::read_to_string(format!("/proc/{child}/stat"))
                .ok()
                .and_then(|s| {
                    // pid (comm) state ppid ...: the comm may hold spaces, so split after ')'.
                    let rest = s.rsplit_once(')')?.1.to_string();
                    rest.split_whitespace().nth(1)?.parse::<u32>().ok()
                })
                == Some(pid)
        })
        .collect()
}

fn service(role: &str, hub: &str, dir: &Path, tag: &str) -> Guard {
    let mut args = vec!["serve"];
    if role == "plant" {
        args.extend(["--listen", hub]);
    } else {
        args.extend(["--connect", hub, "--listen", "tcp/127.0.0.1:0"]);
    }
    start(&sibling(BIN, role), dir, tag, &args)
}

/// Waits (bounded) until no process hosts a run for these services: a service's footprint is
/// read at rest, not while the children of the runs that just ended are closing.
fn hosted_runs_ended(services: &[Guard]) {
    let started = Instant::now();
    for (role, s) in ROLES.iter().zip(services) {
        let deadline = Instant::now() + Duration::from_secs(30);
        while !hosted_runs(s.child.id()).is_empty() {
            assert!(
                Instant::now() < deadline,
                "{role}: hosted runs outlived their runs"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    eprintln!("hosted runs ended {:?} after", started.elapsed());
}

fn sweep(dir: &Path, hub: &str, json: &str) -> common::Outcome {
    sweep_of(dir, hub, json, "short.toml", "150:340:10")
}

fn sweep_of(dir: &Path, hub: &str, json: &str, scenario: &str, speeds: &str) -> common::Outcome {
    run(
        Path::new(BIN),
        dir,
        &[
            "sweep",
            scenario,
            "--speeds",
            speeds,
            "--gammas",
            "20,30",
            "--jobs",
            "4",
            "--connect",
            hub,
            "--timeout",
            "10",
            "--json",
            json,
        ],
    )
}

#[test]
fn services_host_hundreds_of_runs_with_faults_and_a_restart_without_growing() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    fs::copy(
        repo().join("scenarios/paper.toml"),
        dir.path().join("long.toml"),
    )
    .unwrap();
    common::short_paper(dir.path());
    let hub = format!("tcp/127.0.0.1:{}", free_port());
    let mut services: Vec<Guard> = ROLES
        .iter()
        .map(|role| service(role, &hub, dir.path(), role))
        .collect();
    let pids = |s: &[Guard]| -> Vec<u32> { s.iter().map(|g| g.child.id()).collect() };
    // The rows without their speed (steps/s): the simulated results, which must not change.
    let rows = |json: &str| -> Vec<serde_json::Value> {
        let text = fs::read_to_string(dir.path().join(json)).unwrap();
        let mut rows: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
        for r in &mut rows {
            r.as_object_mut().unwrap().remove("steps_per_s");
        }
        rows
    };

    // Round 1: 40 runs; the footprint after it is the reference.
    let first = sweep(dir.path(), &hub, "r1.json");
    assert!(first.status.success(), "{}", first.stderr);
    // What undisturbed runs printed (their teardown must print nothing), checked after round 6.
    let mut printed: Vec<String> = Vec::new();
    if !first.stderr.trim().is_empty() {
        printed.push(format!("round 1, the sweep:\n{}", first.stderr));
    }
    let reference = rows("r1.json");
    assert_eq!(reference.len(), 40);
    hosted_runs_ended(&services);
    let before: Vec<Footprint> = pids(&services).into_iter().map(footprint).collect();

    let mut runs = 40;
    for round in 2..=6 {
        let o = sweep(dir.path(), &hub, "r.json");
        assert!(o.status.success(), "round {round}: {}", o.stderr);
        assert!(
            rows("r.json") == reference,
            "round {round} differs from round 1"
        );
        // An undisturbed run's teardown prints nothing: not in the sweep, not in the services
        // (whose hosted children write to the service's stderr).
        if !o.stderr.trim().is_empty() {
            printed.push(format!("round {round}, the sweep:\n{}", o.stderr));
        }
        runs += 40;
    }
    for role in ROLES {
        let log = fs::read_to_string(dir.path().join(format!(".{role}.err"))).unwrap();
        if !log.trim().is_empty() {
            printed.push(format!("the {role} service, over {runs} runs:\n{log}"));
        }
    }
    assert!(
        printed.is_empty(),
        "undisturbed runs printed:\n{}",
        printed.join("\n")
    );

    // A fault round: hosted plant and controller processes killed mid-sweep. The sweep fails
    // naming the run; the services stay up. Its runs are ten times longer (5 000 steps), so
    // that the first hosted process found is stepping, not closing after its run (a 500-step
    // run steps in under 0.1 s).
    hosted_runs_ended(&services);
    let faulty = std::thread::scope(|scope| {
        let sweeping =
            scope.spawn(|| sweep_of(dir.path(), &hub, "f.json", "long.toml", "150:180:10"));
        let mut killed = 0;
        let deadline = Instant::now() + Duration::from_secs(60);
        for service in [&services[0], &services[2]] {
            loop {
                assert!(Instant::now() < deadline, "no hosted run to kill");
                if let Some(&child) = hosted_runs(service.child.id()).first() {
                    // SAFETY: kill(2) on a process we found hosting a run of this test.
                    unsafe {
                        libc::kill(child, libc::SIGKILL);
                    }
                    killed += 1;
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        assert_eq!(killed, 2);
        sweeping.join().unwrap()
    });
    runs += 8;
    assert!(
        !faulty.status.success(),
        "a sweep with killed participants succeeded"
    );
    assert!(
        faulty.stderr.contains("sweep point ") && faulty.stderr.contains("(run sweep-"),
        "{}",
        faulty.stderr
    );
    for (role, s) in ROLES.iter().zip(services.iter_mut()) {
        assert!(
            s.child.try_wait().unwrap().is_none(),
            "the {role} service died"
        );
    }

    // The observer service killed and started again: the next round uses the new one.
    services[1].child.kill().unwrap();
    services[1].child.wait().unwrap();
    services[1] = service("observer", &hub, dir.path(), "observer2");
    let again = sweep(dir.path(), &hub, "r.json");
    assert!(
        again.status.success(),
        "after the restart: {}",
        again.stderr
    );
    assert!(
        rows("r.json") == reference,
        "after the restart, a row differs"
    );
    runs += 40;

    // The plant and controller services hosted every run; the restarted observer service only
    // the last round, so its footprint is printed, not bounded. Every hosted run has ended
    // with its run.
    hosted_runs_ended(&services);
    let after: Vec<Footprint> = pids(&services).into_iter().map(footprint).collect();
    for ((role, b), a) in ROLES.iter().zip(&before).zip(&after) {
        eprintln!("{role} service: after round 1 {b:?}, after {runs} runs {a:?}");
        if *role == "observer" {
            continue;
        }
        // 12 MB over 280 runs: measured +4 to +9 MB, most likely the service's session keeping each run's
        // key expressions in Zenoh's routing tables (eclipse-zenoh/zenoh #2393, #2248: entries
        // of departed peers are not removed), against +56 MB per 150 runs when a hosted run's
        // session leaked with it.
        assert!(
            a.rss_kb <= b.rss_kb + 12 * 1024,
            "{role}: RSS grew: {b:?} -> {a:?}"
        );
        assert!(a.fds <= b.fds + 4, "{role}: fds grew: {b:?} -> {a:?}");
        assert!(
            a.threads <= b.threads + 12,
            "{role}: threads grew: {b:?} -> {a:?}"
        );
    }
}
