//! Recordings: every run is an MCAP file that independent readers decode; distributed and
//! in-process recordings of a scenario hold the same step messages, byte for byte.

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use common::{python, repo, run};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

/// topic -> (log_time, data) in file order, read with the mcap crate.
fn messages(path: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    out
}

#[test]
fn distributed_and_in_process_recordings_hold_the_same_step_messages() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let s = repo().join("scenarios/paper.toml");
    let s = s.to_str().unwrap();
    let a = run(
        Path::new(BIN),
        dir.path(),
        &["run", s, "--record", "d.mcap", "--quiet"],
    );
    assert!(a.status.success(), "{}", a.stderr);
    let b = run(
        Path::new(BIN),
        dir.path(),
        &["run", s, "--in-process", "--record", "i.mcap", "--quiet"],
    );
    assert!(b.status.success(), "{}", b.stderr);
    let (d, i) = (
        messages(&dir.path().join("d.mcap")),
        messages(&dir.path().join("i.mcap")),
    );
    for topic in ["/plant/out", "/observer/out", "/controller/out"] {
        assert_eq!(d[topic].len(), 5001, "{topic}");
        assert!(
            d[topic] == i[topic],
            "{topic} differs between distributed and in-process"
        );
        // log_time is k·h in ns.
        assert!(d[topic]
            .iter()
            .enumerate()
            .all(|(k, (t, _))| *t == k as u64 * 1_000_000));
    }
    // The 3D view is derived from the step messages: the same bytes too.
    for topic in ["/scene", "/tf", "/reference", "/robot_description"] {
        assert!(!d[topic].is_empty(), "{topic}");
        assert!(d[topic] == i[topic], "{topic} differs");
    }
    assert_eq!(d["/ready"].len(), 3);
    let inspect = run(Path::new(BIN), dir.path(), &["inspect", "d.mcap"]);
    assert!(inspect.status.success());
    assert!(
        inspect.stdout.contains("complete, indexed"),
        "{}",
        inspect.stdout
    );
    assert!(
        inspect.stdout.contains("metadata design"),
        "{}",
        inspect.stdout
    );
}

#[test]
fn the_python_mcap_reader_decodes_every_message() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "r.mcap",
        &["--csv", "r.csv"],
    );
    let script = repo().join("tests/python/read_recording.py");
    let py = run(&python(), dir.path(), &[script.to_str().unwrap(), "r.mcap"]);
    assert!(py.status.success(), "{}{}", py.stdout, py.stderr);
    let report: serde_json::Value = serde_json::from_str(&py.stdout).unwrap();
    for topic in ["/plant/out", "/observer/out", "/controller/out"] {
        assert_eq!(report["counts"][topic], 5001, "{topic}: {report}");
    }
    // The 3D view: at 100 Hz over 5 s, every entity and frame, the URDF, the layout.
    for topic in ["/scene", "/tf", "/reference"] {
        assert_eq!(report["counts"][topic], 501, "{topic}: {report}");
    }
    assert_eq!(
        report["entities"],
        serde_json::json!(["contact_wire", "pantograph_frame", "pantograph_head"])
    );
    assert_eq!(
        report["frames"],
        serde_json::json!(["pantograph_frame", "pantograph_head", "train"])
    );
    assert_eq!(report["urdf"], "<robot name=\"pantograph\">");
    assert_eq!(
        report["attachments"],
        serde_json::json!(["paper-200kmh.toml", "foxglove-layout.json"])
    );
    // The build metadata names the commit the binaries were built from.
    let head = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(repo())
        .output()
        .unwrap();
    if head.status.success() {
        assert_eq!(
            report["metadata"]["build"]["git_commit"],
            String::from_utf8_lossy(&head.stdout).trim()
        );
    }
    assert!(report["metadata"]["design"]["json"]
        .as_str()
        .unwrap()
        .contains("\"K\""));
    // The decoded contact force equals the run table's.
    let csv = fs::read_to_string(dir.path().join("r.csv")).unwrap();
    let ys: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    let decoded: Vec<f64> = report["force"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(decoded, ys);
}

#[test]
fn a_killed_orchestrator_leaves_every_message_but_the_open_chunk() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let s = repo().join("scenarios/paper.toml");
    let long = fs::read_to_string(&s)
        .unwrap()
        .replacen("duration = 5.0", "duration = 20.0", 1);
    fs::write(dir.path().join("long.toml"), long).unwrap();
    let kill_at = 9216u64;
    let out = run(
        Path::new(BIN),
        dir.path(),
        &[
            "run",
            "long.toml",
            "--in-process",
            "--record",
            "k.mcap",
            "--quiet",
            "--kill-self-at-step",
            &kill_at.to_string(),
        ],
    );
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(out.status.signal(), Some(9), "the run must die by SIGKILL");
    let script = repo().join("tests/python/read_truncated.py");
    let py = run(&python(), dir.path(), &[script.to_str().unwrap(), "k.mcap"]);
    assert!(py.status.success(), "{}{}", py.stdout, py.stderr);
    let report: serde_json::Value = serde_json::from_str(&py.stdout).unwrap();
    // Messages of steps 0..=kill_at were handed to the writer; only the open chunk (32 KiB of
    // uncompressed messages, about 600 of ~55 bytes) may be missing.
    for topic in ["/plant/out", "/observer/out", "/controller/out"] {
        let n = report["counts"][topic].as_u64().unwrap_or(0);
        assert!(n <= kill_at + 1, "{topic}: {n}");
        assert!(
            n + 700 >= kill_at,
            "{topic}: only {n} of {kill_at} steps recovered: {report}"
        );
    }
    let inspect = run(Path::new(BIN), dir.path(), &["inspect", "k.mcap"]);
    assert!(inspect.status.success(), "{}", inspect.stderr);
    assert!(
        inspect.stdout.contains("writer did not finish"),
        "{}",
        inspect.stdout
    );
}

#[test]
fn rerun_checks_and_converts_a_recording_and_finds_the_3d_view() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "r.mcap",
        &["--in-process"],
    );
    // rerun's CLI from the venv's rerun-sdk, with its settings kept inside the test directory.
    let rerun = python().with_file_name("rerun");
    let rerun_cmd = |args: &[&str]| {
        let o = std::process::Command::new(&rerun)
            .args(args)
            .current_dir(dir.path())
            .env("HOME", dir.path())
            .env("XDG_CONFIG_HOME", dir.path())
            .env("XDG_DATA_HOME", dir.path())
            .output()
            .unwrap_or_else(|e| panic!("{}: {e} (run scripts/install-deps)", rerun.display()));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            o.status.success(),
            "rerun {args:?}: {text}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        text
    };
    let check = rerun_cmd(&["mcap", "check", "r.mcap"]);
    let topics: Vec<&str> = check.lines().filter(|l| l.contains(" /")).collect();
    assert!(
        topics.iter().all(|l| l.trim_start().starts_with("ok")),
        "{check}"
    );
    for topic in [
        "/plant/out",
        "/observer/out",
        "/controller/out",
        "/instantiate",
        "/scene",
        "/tf",
        "/reference",
        "/robot_description",
    ] {
        assert!(
            topics
                .iter()
                .any(|l| l.split_whitespace().any(|w| w == topic)),
            "{topic} not checked:\n{check}"
        );
    }
    rerun_cmd(&["mcap", "convert", "r.mcap", "-o", "r.rrd"]);
    let print = rerun_cmd(&["rrd", "print", "r.rrd"]);
    for expected in [
        "/plant/out - data columns: [pac.v1.PlantOutput:message]",
        "/controller/out - data columns: [pac.v1.ControllerOutput:message]",
        "/tf - data columns: [Transform3D:child_frame Transform3D:parent_frame",
        "/pantograph/visual_geometries/pantograph_head/visual_0 - data columns: [Boxes3D",
        "/scene - data columns: [foxglove.SceneUpdate:message]",
    ] {
        assert!(
            print.contains(expected),
            "missing {expected:?} in:\n{print}"
        );
    }
}

#[test]
fn a_killed_distributed_orchestrator_leaves_a_readable_file_and_no_participants() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let s = repo().join("scenarios/paper.toml");
    let long = fs::read_to_string(&s)
        .unwrap()
        .replacen("duration = 5.0", "duration = 20.0", 1);
    fs::write(dir.path().join("long.toml"), long).unwrap();
    let kill_at = 6144u64;
    let mut orchestrator = common::start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run",
            "long.toml",
            "--record",
            "k.mcap",
            "--quiet",
            "--kill-self-at-step",
            &kill_at.to_string(),
        ],
    );
    let pid = orchestrator.child.id();
    let status = orchestrator.child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(9), "the run must die by SIGKILL");
    // Its participants notice that the orchestrator left and end on their own.
    let left = common::processes_with(&format!("local-{pid}-"));
    assert!(left.len() <= 3, "{left:?}");
    let started = std::time::Instant::now();
    for p in &left {
        assert!(
            common::await_exit(*p, std::time::Duration::from_secs(10)),
            "participant {p} still runs 10 s after the orchestrator died"
        );
    }
    eprintln!(
        "{} participants exited {:.2} s after the orchestrator's death",
        left.len(),
        started.elapsed().as_secs_f64()
    );
    let script = repo().join("tests/python/read_truncated.py");
    let py = run(&python(), dir.path(), &[script.to_str().unwrap(), "k.mcap"]);
    assert!(py.status.success(), "{}{}", py.stdout, py.stderr);
    let report: serde_json::Value = serde_json::from_str(&py.stdout).unwrap();
    for topic in ["/plant/out", "/observer/out", "/controller/out"] {
        let n = report["counts"][topic].as_u64().unwrap_or(0);
        assert!(n <= kill_at + 1, "{topic}: {n}");
        // The orchestrator takes outputs in batches of 64 steps: one batch may not have been
        // handed to the writer yet, and the open chunk is lost.
        assert!(
            n + 700 + 64 >= kill_at,
            "{topic}: only {n} of {kill_at} steps recovered: {report}"
        );
    }
}

/// pymcap-cli's `doctor` (an independent implementation of the MCAP specification's checks)
/// finds nothing to report, error or warning, on a paper, a spatial and an FE recording.
#[test]
fn pymcap_doctor_finds_no_error_and_no_warning_in_three_kinds_of_recording() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let fe = common::short_fe_scenario(dir.path(), "fe-active-300kmh.toml");
    let recordings = [
        (repo().join("scenarios/paper.toml"), "paper.mcap"),
        (repo().join("scenarios/spatial-300kmh.toml"), "spatial.mcap"),
        (fe, "fe.mcap"),
    ];
    let doctor = python().with_file_name("pymcap-cli");
    for (scenario, out) in &recordings {
        let s = scenario.to_str().unwrap();
        let o = run(
            Path::new(BIN),
            dir.path(),
            &[
                "run",
                s,
                "--in-process",
                "--uncertified",
                "--record",
                out,
                "--quiet",
            ],
        );
        assert!(o.status.success(), "{s}: {}", o.stderr);
        let report = std::process::Command::new(&doctor)
            .args(["doctor", "--format", "jsonl", out])
            .current_dir(dir.path())
            .env("HOME", dir.path())
            .output()
            .unwrap_or_else(|e| panic!("{}: {e} (run scripts/install-deps)", doctor.display()));
        let text = String::from_utf8_lossy(&report.stdout).into_owned();
        let findings: Vec<serde_json::Value> = text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect();
        let summary = findings
            .iter()
            .find(|f| f["type"] == "summary")
            .unwrap_or_else(|| panic!("{out}: no summary from doctor: {text}"));
        assert!(summary["complete"] == true, "{out}: {summary}");
        assert!(
            summary["messages"].as_u64().unwrap_or(0) > 1000,
            "{out}: {summary}"
        );
        // Errors, warnings, and the one informational finding the issue named: a chunk without
        // messages. (SMALL_CHUNKS stays: 32 KiB chunks bound what a killed writer loses.)
        let bad: Vec<&serde_json::Value> = findings
            .iter()
            .filter(|f| f["type"] == "finding")
            .filter(|f| {
                matches!(f["severity"].as_str(), Some("error" | "warning"))
                    || f["code"] == "EMPTY_CHUNK"
            })
            .collect();
        assert!(
            bad.is_empty() && summary["errors"] == 0 && summary["warnings"] == 0,
            "{out}: doctor reports:\n{text}\n{}",
            String::from_utf8_lossy(&report.stderr)
        );
        assert!(
            report.status.success(),
            "{out}: doctor exit {:?}",
            report.status
        );
        // Published at its simulated time, like its log time: never after it (MCAP spec).
        let bytes = fs::read(dir.path().join(out)).unwrap();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert_eq!(m.publish_time, m.log_time, "{out}: {}", m.channel.topic);
        }
    }
}
