//! Peers that do not belong: foreign traffic on a run's keys is dropped and counted in the
//! summary, a second participant for a role already taken is refused by name, and in both
//! cases the run's recording equals an undisturbed run's.

mod common;

use std::fs;
use std::path::Path;

use common::{free_port, participants, repo, run, start};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

/// The paper scenario made longer, so that the rogue is heard while the run steps.
fn long_scenario(dir: &Path) {
    let text = fs::read_to_string(repo().join("scenarios/paper.toml"))
        .unwrap()
        .replacen("duration = 5.0", "duration = 10.0", 1);
    fs::write(dir.join("long.toml"), text).unwrap();
}

fn summary_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("s.json")).unwrap()).unwrap()
}

/// `orchestrator replay` re-runs the recorded scenario in its recorded mode (undisturbed) and
/// compares every step message with the recording.
fn replays_identically(dir: &Path) {
    let o = run(Path::new(BIN), dir, &["replay", "r.mcap"]);
    assert!(o.status.success(), "{}\n{}", o.stdout, o.stderr);
    assert!(
        o.stdout.contains("identical: 30003 step messages"),
        "{}",
        o.stdout
    );
}

#[test]
fn foreign_traffic_on_the_runs_keys_is_ignored_counted_and_leaves_the_recording_unchanged() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    long_scenario(dir.path());
    let schema = run(Path::new(BIN), dir.path(), &["schema", "--out", "pac.desc"]);
    assert!(schema.status.success(), "{}", schema.stderr);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let orchestrator = start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run",
            "long.toml",
            "--remote",
            "--run",
            "rogue",
            "--listen",
            &endpoint,
            "--record",
            "r.mcap",
            "--summary-json",
            "s.json",
            "--quiet",
        ],
    );
    let stepped = participants(
        BIN,
        dir.path(),
        &["plant", "observer", "controller"],
        &["--run", "rogue", "--connect", &endpoint],
    );
    let keys = [
        "pac/rogue/plant/out",
        "pac/rogue/controller/out",
        "pac/rogue/control",
        "pac/rogue/observer/instantiate",
    ];
    let script = repo().join("tests/python/rogue.py");
    let mut args = vec![
        script.to_str().unwrap(),
        "--run",
        "rogue",
        "--connect",
        &endpoint,
        "--descriptor",
        "pac.desc",
        "--keys",
    ];
    args.extend(keys);
    args.push("--bad-keys");
    args.extend(&keys[..3]);
    let rogue = start(&common::python(), dir.path(), "rogue", &args).finish();
    assert!(rogue.status.success(), "rogue: {}", rogue.stderr);
    let sent: serde_json::Value = serde_json::from_str(rogue.stdout.trim()).unwrap();
    assert_eq!(sent["garbage"], 4, "{}", rogue.stdout);

    let out = orchestrator.finish();
    assert!(out.status.success(), "{}", out.stderr);
    for p in stepped {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    // Counted by the orchestrator: 4 keys × (no envelope, protocol 1, other run), and the
    // 3 copied-envelope garbage messages on keys it decodes.
    let s = summary_json(dir.path());
    assert_eq!(
        s["ignored_messages"],
        serde_json::json!([4, 4, 4, 3, 0, 0]),
        "{s}"
    );
    replays_identically(dir.path());
}

#[test]
fn a_second_participant_for_a_taken_role_is_refused_by_name() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    long_scenario(dir.path());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = ["--run", "twice", "--connect", &endpoint];
    // Both controllers are up before the orchestrator looks: the first claim wins.
    let controller = common::sibling(BIN, "controller");
    let mut stepped: Vec<_> = ["controller-a", "controller-b"]
        .iter()
        .map(|tag| start(&controller, dir.path(), tag, &args))
        .collect();
    stepped.extend(participants(BIN, dir.path(), &["plant", "observer"], &args));
    let orchestrator = start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run",
            "long.toml",
            "--remote",
            "--run",
            "twice",
            "--listen",
            &endpoint,
            "--record",
            "r.mcap",
            "--summary-json",
            "s.json",
            "--quiet",
        ],
    );
    let out = orchestrator.finish();
    assert!(out.status.success(), "{}", out.stderr);
    let outcomes: Vec<_> = stepped.into_iter().map(|p| p.finish()).collect();
    let refused: Vec<_> = outcomes
        .iter()
        .filter(|o| o.status.code() == Some(2))
        .collect();
    assert_eq!(refused.len(), 1, "exactly one refused");
    assert!(
        refused[0]
            .stderr
            .contains("role controller of run twice is already taken by participant"),
        "{}",
        refused[0].stderr
    );
    assert_eq!(
        outcomes.iter().filter(|o| o.status.success()).count(),
        3,
        "the holders finish the run"
    );
    let s = summary_json(dir.path());
    let names = s["refused_participants"].as_array().unwrap();
    assert_eq!(names.len(), 1, "{s}");
    assert!(
        names[0]
            .as_str()
            .unwrap()
            .starts_with("controller (session "),
        "{s}"
    );
    replays_identically(dir.path());
}
