//! Replay: a fresh recording re-runs byte for byte; one participant runs live against the
//! others' recorded messages and is compared with the recording; CSV and figures come back out
//! of a recording.

mod common;

use std::fs;
use std::path::Path;

use common::{repo, run};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

#[test]
fn a_fresh_recording_replays_byte_for_byte_and_a_changed_controller_is_caught() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(BIN, dir.path(), "paper.toml", "run.mcap", &[]);

    let same = run(Path::new(BIN), dir.path(), &["replay", "run.mcap"]);
    assert!(same.status.success(), "{}{}", same.stdout, same.stderr);
    assert!(
        same.stdout.contains("identical: 15003 step messages"),
        "{}",
        same.stdout
    );

    let live = run(
        Path::new(BIN),
        dir.path(),
        &["replay", "run.mcap", "--replace", "controller"],
    );
    assert!(live.status.success(), "{}{}", live.stdout, live.stderr);
    assert!(live.stdout.contains("identical: 5001"), "{}", live.stdout);

    // A controller redesigned for a faster decay rate: the same recorded inputs, other outputs.
    let text = fs::read_to_string(repo().join("scenarios/paper.toml")).unwrap();
    let changed = text.replacen("alpha = 10.0", "alpha = 12.0", 1);
    assert_ne!(changed, text);
    fs::write(dir.path().join("changed.toml"), changed).unwrap();
    let design = run(
        Path::new(BIN),
        dir.path(),
        &["design", "changed.toml", "--json", "changed.json"],
    );
    assert!(design.status.success(), "{}", design.stderr);
    let caught = run(
        Path::new(BIN),
        dir.path(),
        &[
            "replay",
            "run.mcap",
            "--replace",
            "controller",
            "--gains",
            "changed.json",
        ],
    );
    assert_eq!(
        caught.status.code(),
        Some(1),
        "{}{}",
        caught.stdout,
        caught.stderr
    );
    assert!(
        caught
            .stderr
            .contains("differs from the recording, first on /controller/out at step"),
        "{}",
        caught.stderr
    );
    assert!(
        caught.stdout.contains("recorded: ControllerOutput"),
        "{}",
        caught.stdout
    );
}

#[test]
fn the_plant_and_the_observer_replay_live_against_the_recording() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "run.mcap",
        &["--in-process"],
    );
    for role in ["plant", "observer"] {
        let o = run(
            Path::new(BIN),
            dir.path(),
            &["replay", "run.mcap", "--replace", role],
        );
        assert!(o.status.success(), "{role}: {}{}", o.stdout, o.stderr);
        assert!(o.stdout.contains("identical: 5001"), "{role}: {}", o.stdout);
    }
}

#[test]
fn csv_and_figures_come_back_out_of_a_recording() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "run.mcap",
        &["--in-process", "--csv", "run.csv"],
    );
    let e = run(
        Path::new(BIN),
        dir.path(),
        &["export", "run.mcap", "--csv", "back.csv"],
    );
    assert!(e.status.success(), "{}", e.stderr);
    let (a, b) = (
        fs::read(dir.path().join("run.csv")).unwrap(),
        fs::read(dir.path().join("back.csv")).unwrap(),
    );
    assert!(a == b, "the exported CSV differs from the run's");
    let p = run(
        Path::new(BIN),
        dir.path(),
        &["plot", "run.mcap", "--out", "figs"],
    );
    assert!(p.status.success(), "{}", p.stderr);
    let pngs: Vec<_> = fs::read_dir(dir.path().join("figs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    assert_eq!(pngs.len(), 6, "{pngs:?}");
    assert!(pngs.iter().all(|p| fs::metadata(p).unwrap().len() > 1000));
}

#[test]
fn a_file_that_is_not_a_recording_is_refused_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("junk.mcap"), b"not an mcap file").unwrap();
    for args in [
        &["replay", "junk.mcap"][..],
        &["export", "junk.mcap", "--csv", "out.csv"][..],
    ] {
        let o = run(Path::new(BIN), dir.path(), args);
        assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
        assert!(o.stderr.contains("junk.mcap"), "{}", o.stderr);
    }
    assert!(!dir.path().join("out.csv").exists());
}

#[test]
fn publish_waits_for_a_subscriber_and_delivers_every_step_message() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "r.mcap",
        &["--in-process"],
    );
    let endpoint = format!("tcp/127.0.0.1:{}", common::free_port());
    // The publisher starts first and waits; the tool joins later.
    let publisher = common::start(
        Path::new(BIN),
        dir.path(),
        "publish",
        &[
            "replay",
            "r.mcap",
            "--publish",
            "--speed",
            "0",
            "--run",
            "live",
            "--listen",
            &endpoint,
            "--timeout",
            "60",
        ],
    );
    let script = repo().join("tests/python/subscribe.py");
    let tool = common::start(
        &common::python(),
        dir.path(),
        "subscribe",
        &[
            script.to_str().unwrap(),
            "--run",
            "live",
            "--connect",
            &endpoint,
            "--expect",
            "15003",
        ],
    );
    let published = publisher.finish();
    assert!(published.status.success(), "{}", published.stderr);
    assert!(
        published.stdout.contains("published 15003"),
        "{}",
        published.stdout
    );
    let got = tool.finish();
    assert!(got.status.success(), "{}", got.stderr);
    let line = got.stdout.lines().last().unwrap_or_default();
    let report: serde_json::Value = serde_json::from_str(line).unwrap();
    // Every message, in order: the last one of each participant is the recording's last.
    let bytes = fs::read(dir.path().join("r.mcap")).unwrap();
    let mut last = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        last.insert(m.channel.topic.clone(), m.data.into_owned());
    }
    for role in ["plant", "observer", "controller"] {
        let key = format!("pac/live/{role}/out");
        assert_eq!(report["counts"][&key], 5001, "{key}: {report}");
        let hex: String = last[&format!("/{role}/out")]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(report["last"][&key], hex, "{key}");
    }
}
