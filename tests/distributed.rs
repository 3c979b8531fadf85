//! Distributed runs: real participant processes over Zenoh on loopback.

mod common;

use std::fs;
use std::path::Path;

use common::{free_port, listing, participants, repo, run, sibling, start};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

/// An aborted run leaves no CSV, only its recording, finished and indexed.
fn only_a_complete_recording(dir: &Path) {
    assert_eq!(listing(dir), vec!["recordings"], "{:?}", listing(dir));
    let files = listing(&dir.join("recordings"));
    assert_eq!(files.len(), 1, "{files:?}");
    let file = dir.join("recordings").join(&files[0]);
    let inspect = run(Path::new(BIN), dir, &["inspect", file.to_str().unwrap()]);
    assert!(inspect.status.success(), "{}", inspect.stderr);
    assert!(
        inspect.stdout.contains("complete, indexed"),
        "{}",
        inspect.stdout
    );
}

fn shipped_scenarios() -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = fs::read_dir(repo().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn distributed_csv_equals_in_process_for_every_shipped_scenario() {
    let _serial = common::one_at_a_time();
    let scenarios = shipped_scenarios();
    assert!(scenarios.len() >= 2);
    for scenario in scenarios {
        let dir = tempfile::tempdir().unwrap();
        let s = scenario.to_str().unwrap();
        // --uncertified: the FE scenarios with the paper's design are refused by the check at
        // rest (tests/fe.rs); their runs must still be deterministic.
        let local = run(
            Path::new(BIN),
            dir.path(),
            &["run", s, "--in-process", "--csv", "i.csv", "--uncertified"],
        );
        assert!(local.status.success(), "{}", local.stderr);
        let dist = run(
            Path::new(BIN),
            dir.path(),
            &["run", s, "--csv", "d.csv", "--uncertified"],
        );
        assert!(dist.status.success(), "{s}: {}", dist.stderr);
        assert!(dist.stdout.contains("distributed"), "{}", dist.stdout);
        let (a, b) = (
            fs::read(dir.path().join("i.csv")).unwrap(),
            fs::read(dir.path().join("d.csv")).unwrap(),
        );
        assert!(a.len() > 100_000);
        assert!(
            a == b,
            "{s}: distributed CSV differs from the in-process one"
        );
        // Same summary lines too.
        let summary = |t: &str| {
            t.lines()
                .skip(1)
                .filter(|l| !l.starts_with("recording:"))
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        assert_eq!(summary(&local.stdout), summary(&dist.stdout));
    }
}

#[test]
fn remote_mode_attaches_to_participants_started_by_hand() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper-200kmh.toml");
    let s = scenario.to_str().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let orchestrator = start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run", s, "--remote", "--run", "by-hand", "--listen", &endpoint, "--csv", "r.csv",
        ],
    );
    let participants = participants(
        BIN,
        dir.path(),
        &["plant", "observer", "controller"],
        &["--run", "by-hand", "--connect", &endpoint],
    );
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}", out.stderr);
    for p in participants {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    let local = run(
        Path::new(BIN),
        dir.path(),
        &["run", s, "--in-process", "--csv", "i.csv"],
    );
    assert!(local.status.success());
    assert_eq!(
        fs::read(dir.path().join("r.csv")).unwrap(),
        fs::read(dir.path().join("i.csv")).unwrap()
    );
}

#[test]
fn remote_mode_names_the_missing_participant_and_writes_nothing() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let orchestrator = start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run",
            scenario.to_str().unwrap(),
            "--remote",
            "--run",
            "partial",
            "--listen",
            &endpoint,
            "--timeout",
            "3",
            "--csv",
            "r.csv",
        ],
    );
    let _present = participants(
        BIN,
        dir.path(),
        &["plant", "observer"],
        &["--run", "partial", "--connect", &endpoint, "--timeout", "5"],
    );
    let out = orchestrator.finish();
    assert_eq!(out.status.code(), Some(1), "{}", out.stderr);
    assert!(out.stderr.contains("missing: controller"), "{}", out.stderr);
    only_a_complete_recording(dir.path());
}

#[test]
fn a_participant_of_another_protocol_version_is_refused_by_name() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let orchestrator = start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run",
            scenario.to_str().unwrap(),
            "--remote",
            "--run",
            "versions",
            "--listen",
            &endpoint,
            "--timeout",
            "20",
            "--csv",
            "r.csv",
        ],
    );
    let participants: Vec<_> = ["plant", "observer", "controller"]
        .iter()
        .map(|role| {
            let mut args = vec![
                "--run",
                "versions",
                "--connect",
                &endpoint,
                "--timeout",
                "20",
            ];
            if *role == "plant" {
                args.extend(["--protocol-version", "99"]);
            }
            start(&sibling(BIN, role), dir.path(), role, &args)
        })
        .collect();
    let out = orchestrator.finish();
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("plant speaks protocol version 99"),
        "{}",
        out.stderr
    );
    let mut participants = participants.into_iter();
    let plant = participants.next().unwrap().finish();
    assert_eq!(plant.status.code(), Some(2), "{}", plant.stderr);
    only_a_complete_recording(dir.path());
}

/// The three participant services on loopback, the plant's listening on `hub`.
fn services(dir: &Path, hub: &str) -> Vec<common::Guard> {
    services_with(dir, hub, &[])
}

/// [`services`], the observer's with `observer_extra` arguments.
fn services_with(dir: &Path, hub: &str, observer_extra: &[&str]) -> Vec<common::Guard> {
    ["plant", "observer", "controller"]
        .iter()
        .enumerate()
        .map(|(i, role)| {
            let mut args = vec!["serve".to_string()];
            if i == 0 {
                args.extend(["--listen".into(), hub.to_string()]);
            } else {
                args.extend(["--connect".into(), hub.to_string()]);
                args.extend(["--listen".into(), "tcp/127.0.0.1:0".into()]);
            }
            if i == 1 {
                args.extend(observer_extra.iter().map(|a| a.to_string()));
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            start(&sibling(BIN, role), dir, role, &args)
        })
        .collect()
}

#[test]
fn sweep_against_services_gives_the_rows_of_single_runs() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let s = scenario.to_str().unwrap();
    let hub = format!("tcp/127.0.0.1:{}", free_port());
    let services = services(dir.path(), &hub);
    let out = run(
        Path::new(BIN),
        dir.path(),
        &[
            "sweep",
            s,
            "--speeds",
            "150,300",
            "--gammas",
            "20,30",
            "--jobs",
            "2",
            "--connect",
            &hub,
            "--timeout",
            "30",
            "--json",
            "rows.json",
        ],
    );
    assert!(out.status.success(), "{}", out.stderr);
    assert_eq!(out.stdout.lines().count(), 5, "{}", out.stdout);
    let rows: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("rows.json")).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 4);
    let text = fs::read_to_string(&scenario).unwrap();
    for row in rows {
        let (speed, gamma) = (
            row["speed_kmh"].as_f64().unwrap(),
            row["gamma"].as_f64().unwrap(),
        );
        let single = text
            .replacen("speed_kmh = 300.0", &format!("speed_kmh = {speed:?}"), 1)
            .replacen("gamma = 20.0", &format!("gamma = {gamma:?}"), 1);
        let name = format!("s{speed}-{gamma}.toml");
        fs::write(dir.path().join(&name), single).unwrap();
        let one = run(
            Path::new(BIN),
            dir.path(),
            &[
                "run",
                &name,
                "--in-process",
                "--quiet",
                "--summary-json",
                "one.json",
            ],
        );
        assert!(one.status.success(), "{}", one.stderr);
        let one: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(dir.path().join("one.json")).unwrap())
                .unwrap();
        for key in ["mean", "std", "max", "min", "contact_loss_percent"] {
            assert_eq!(
                row["summary"][key], one[key],
                "{key} at {speed} km/h, gamma {gamma}"
            );
        }
    }
    drop(services);
}

/// A sweep's jobs meet their runs at a rendezvous of their own only if every service hosts
/// runs there; a service of a Zenoh configuration file keeps its runs in the services' mesh
/// (its transport is the file's), and the sweep must then run there too, not wait at a
/// rendezvous its runs never join.
#[test]
fn a_service_that_takes_no_rendezvous_keeps_the_sweep_in_the_services_mesh() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("observer.json5");
    fs::write(
        &config,
        "{ mode: \"peer\", scouting: { multicast: { enabled: false } } }",
    )
    .unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let hub = format!("tcp/127.0.0.1:{}", free_port());
    let services = services_with(
        dir.path(),
        &hub,
        &["--zenoh-config", config.to_str().unwrap()],
    );
    let out = run(
        Path::new(BIN),
        dir.path(),
        &[
            "sweep",
            scenario.to_str().unwrap(),
            "--speeds",
            "150,300",
            "--gammas",
            "20",
            "--jobs",
            "2",
            "--connect",
            &hub,
            "--timeout",
            "20",
        ],
    );
    assert!(out.status.success(), "{}", out.stderr);
    assert_eq!(out.stdout.lines().count(), 3, "{}", out.stdout);
    drop(services);
}

/// `sweep --bench` measures in one invocation the socket ring (the machine's state), the runs
/// spawned one at a time and the same runs against the services at 1, 2 and 4 jobs, and its
/// JSON gives each rate and each ratio to the spawned rate of the same round.
#[test]
fn sweep_bench_reports_the_machine_state_and_the_rate_at_each_jobs() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::short_paper(dir.path());
    let hub = format!("tcp/127.0.0.1:{}", free_port());
    let services = services(dir.path(), &hub);
    let out = run(
        Path::new(BIN),
        dir.path(),
        &[
            "sweep",
            "short.toml",
            "--speeds",
            "150,300",
            "--bench",
            "--rounds",
            "1",
            "--connect",
            &hub,
            "--timeout",
            "30",
            "--json",
            "bench.json",
        ],
    );
    assert!(out.status.success(), "{}", out.stderr);
    let b: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("bench.json")).unwrap()).unwrap();
    assert_eq!(b["runs"], 2);
    assert_eq!(b["steps_per_run"], 500);
    assert!(b["socket_ring_rounds_per_s"].as_f64().unwrap() > 0.0, "{b}");
    let spawned = b["spawned_runs_per_s"].as_f64().unwrap();
    assert!(spawned > 0.0, "{b}");
    let jobs: Vec<u64> = b["services"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["jobs"].as_u64().unwrap())
        .collect();
    assert_eq!(jobs, [1, 2, 4]);
    for j in b["services"].as_array().unwrap() {
        let rate = j["runs_per_s"].as_f64().unwrap();
        assert!(rate > 0.0, "{j}");
        // One round: its ratio is the rate over that round's spawned rate.
        let ratio = j["ratio_to_spawned"].as_f64().unwrap();
        assert!(
            (ratio - rate / spawned).abs() <= 1e-9 * ratio,
            "{j} against {spawned}"
        );
    }
    drop(services);
}

/// A run table on a device that cannot take it (/dev/full: opening works, every write fails
/// with ENOSPC) is bad output, exit 2, in both modes, with the file named. The device is
/// written directly, never replaced by a renamed temporary file (which, as root, would turn
/// /dev/full into a regular file).
#[test]
fn an_unwritable_run_table_is_exit_2_distributed_and_in_process() {
    use std::os::unix::fs::FileTypeExt;
    let is_device = || fs::metadata("/dev/full").is_ok_and(|m| m.file_type().is_char_device());
    if !is_device() {
        eprintln!("SKIPPED: no /dev/full character device on this machine");
        return;
    }
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper-200kmh.toml");
    let s = scenario.to_str().unwrap();
    for mode in [None, Some("--in-process")] {
        let mut args = vec!["run", s, "--csv", "/dev/full", "--no-record", "--quiet"];
        args.extend(mode);
        let o = run(Path::new(BIN), dir.path(), &args);
        assert!(is_device(), "{mode:?}: /dev/full was replaced");
        assert_eq!(o.status.code(), Some(2), "{mode:?}: {}", o.stderr);
        assert!(o.stderr.contains("/dev/full"), "{mode:?}: {}", o.stderr);
    }
    assert!(!Path::new("/dev/.full.partial").exists());
}

/// The CPUs a thread may run on, as /proc lists them ("0-1", "1").
fn allowed_list(status: &Path) -> Option<String> {
    fs::read_to_string(status).ok()?.lines().find_map(|l| {
        l.strip_prefix("Cpus_allowed_list:")
            .map(|v| v.trim().to_string())
    })
}

/// A thread as the loop test sees it: its name, the CPUs it may run on, its policy.
#[derive(Debug)]
struct LoopThread {
    name: String,
    cpus: String,
    /// Field 41 of /proc/<pid>/task/<tid>/stat (0: SCHED_OTHER, 3: SCHED_BATCH).
    policy: String,
}

/// The policy field of a /proc stat line: after the name in parentheses, which may hold
/// spaces, it is the 39th field.
fn policy_of(stat: &str) -> Option<String> {
    let rest = stat.rsplit_once(')')?.1;
    rest.split_whitespace().nth(38).map(str::to_string)
}

/// Every thread of `pid` (empty once it has exited).
fn loop_threads(pid: i32) -> Vec<LoopThread> {
    let Ok(tasks) = fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    tasks
        .filter_map(|t| {
            let path = t.ok()?.path();
            Some(LoopThread {
                name: fs::read_to_string(path.join("comm"))
                    .ok()?
                    .trim()
                    .to_string(),
                cpus: allowed_list(&path.join("status"))?,
                policy: policy_of(&fs::read_to_string(path.join("stat")).ok()?)?,
            })
        })
        .collect()
}

/// Starts a local run whose plant stalls 2 s at step 200, finds its three participants while
/// they are up with their Zenoh threads, and returns every participant thread.
fn participant_threads(dir: &Path, loop_cpu: &str) -> Vec<LoopThread> {
    let scenario = repo().join("scenarios/paper.toml");
    let orchestrator = start(
        Path::new(BIN),
        dir,
        "affinity",
        &[
            "run",
            scenario.to_str().unwrap(),
            "--no-record",
            "--quiet",
            "--loop-cpu",
            loop_cpu,
            "--stall-participant",
            "plant:200:2",
        ],
    );
    // The participants' run id starts with the orchestrator's pid.
    let needle = format!("--run\0local-{}-", orchestrator.child.id());
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let lists = loop {
        let pids = common::processes_with(&needle);
        // Up and stepping: each has its session's receive worker and its copies' flusher
        // (the step thread alone at exec).
        let lists: Vec<Vec<LoopThread>> = pids.iter().map(|p| loop_threads(*p)).collect();
        let has = |l: &[LoopThread], name: &str| l.iter().any(|t| t.name == name);
        if pids.len() == 3 && lists.iter().all(|l| has(l, "rx-0") && has(l, "pac-copies")) {
            break lists.into_iter().flatten().collect();
        }
        assert!(
            std::time::Instant::now() < deadline,
            "three participants with their threads did not appear: {pids:?}"
        );
        // Polling /proc: nothing announces a process's threads.
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}", out.stderr);
    lists
}

#[test]
fn local_participants_run_on_the_loop_cpu_as_batch_and_a_cpu_not_allowed_is_refused() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let own = allowed_list(Path::new("/proc/self/status")).unwrap();
    // The first allowed CPU (auto would take the last): "0-1" -> "0", "2,5" -> "2".
    let first = own.split([',', '-']).next().unwrap().to_string();
    let own_policy = policy_of(&fs::read_to_string("/proc/thread-self/stat").unwrap()).unwrap();
    // Pinned: on that CPU, under SCHED_BATCH (3), and Zenoh's acceptor and network runtimes
    // handed to the receive worker (no `acc-`/`net-` threads: `LOOP_ZENOH_RUNTIME`).
    let pinned = participant_threads(dir.path(), &first);
    assert!(
        pinned.iter().all(|t| t.cpus == first),
        "{first}: {pinned:?}"
    );
    assert!(pinned.iter().all(|t| t.policy == "3"), "{pinned:?}");
    let io = |t: &LoopThread| t.name.starts_with("acc-") || t.name.starts_with("net-");
    assert!(!pinned.iter().any(io), "{pinned:?}");
    // Off: they may run wherever this process may, under its policy.
    let free = participant_threads(dir.path(), "off");
    assert!(free.iter().all(|t| t.cpus == own), "{own}: {free:?}");
    assert!(free.iter().all(|t| t.policy == own_policy), "{free:?}");
    // A CPU this process may not use: exit 2 before anything is designed or written.
    let o = run(
        Path::new(BIN),
        dir.path(),
        &[
            "run",
            repo().join("scenarios/paper.toml").to_str().unwrap(),
            "--loop-cpu",
            "4000",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
    assert!(
        o.stderr
            .contains("--loop-cpu 4000: this process may run on CPUs"),
        "{}",
        o.stderr
    );
    assert!(listing(dir.path()).is_empty(), "{:?}", listing(dir.path()));
}
