//! The variant plant: spatial stiffness maps chosen per scenario, recorded with the run, and
//! compared with a passive pantograph.

mod common;

use std::fs;
use std::path::Path;

use common::{listing, repo, run};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

#[test]
fn a_spatial_recording_carries_its_map_and_replays_without_the_file() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "spatial-speed-ramp.toml",
        "r.mcap",
        &["--in-process"],
    );
    let bytes = fs::read(dir.path().join("r.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let names: Vec<String> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.clone())
        .collect();
    assert!(
        names.contains(&"maps/line-20-spans.toml".to_string()),
        "{names:?}"
    );
    let map = summary
        .attachment_indexes
        .iter()
        .find(|a| a.name == "maps/line-20-spans.toml")
        .unwrap();
    let attached = mcap::read::attachment(&bytes, map).unwrap();
    assert_eq!(
        &attached.data[..],
        &fs::read(repo().join("scenarios/maps/line-20-spans.toml")).unwrap()[..]
    );
    // Elsewhere, without the map file: the recorded scenario is the whole truth of the run.
    let elsewhere = tempfile::tempdir().unwrap();
    fs::copy(dir.path().join("r.mcap"), elsewhere.path().join("r.mcap")).unwrap();
    let replay = run(Path::new(BIN), elsewhere.path(), &["replay", "r.mcap"]);
    assert!(
        replay.status.success(),
        "{}{}",
        replay.stdout,
        replay.stderr
    );
    assert!(
        replay.stdout.contains("identical: 30003 step messages"),
        "{}",
        replay.stdout
    );
}

#[test]
fn a_bad_map_is_refused_with_its_file_and_line_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(repo().join("scenarios/spatial-300kmh.toml")).unwrap();
    fs::write(
        dir.path().join("s.toml"),
        text.replace("maps/line-20-spans.toml", "bad.csv"),
    )
    .unwrap();
    fs::write(
        dir.path().join("bad.csv"),
        "s,k\n0.0,3000\n0.5,-1\n1.0,3000\n",
    )
    .unwrap();
    let o = run(
        Path::new(BIN),
        dir.path(),
        &["run", "s.toml", "--record", "r.mcap", "--csv", "r.csv"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
    assert!(o.stderr.contains("bad.csv:3"), "{}", o.stderr);
    assert_eq!(listing(dir.path()), ["bad.csv", "s.toml"]);
}

#[test]
fn the_controller_beats_the_passive_pantograph_on_every_fidelity() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios: Vec<String> = [
        "paper.toml",
        "spatial-300kmh.toml",
        "spatial-300kmh-unilateral.toml",
    ]
    .iter()
    .map(|s| {
        repo()
            .join("scenarios")
            .join(s)
            .to_string_lossy()
            .into_owned()
    })
    .collect();
    let mut args = vec!["compare", "--json", "rows.json"];
    args.extend(scenarios.iter().map(String::as_str));
    let o = run(Path::new(BIN), dir.path(), &args);
    assert!(o.status.success(), "{}", o.stderr);
    assert_eq!(o.stdout.lines().count(), 2 + 6, "{}", o.stdout);
    let rows: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("rows.json")).unwrap()).unwrap();
    for row in rows.as_array().unwrap() {
        let (c, p) = (&row["controlled"], &row["passive"]);
        let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
        assert!(f(c, "std") < 0.6 * f(p, "std"), "{row}");
        assert!((f(c, "mean") - 100.0).abs() < 1.0, "{row}");
        assert_eq!(f(c, "contact_loss_percent"), 0.0, "{row}");
    }
    // Unilateral contact: the passive head leaves the wire, the force never goes below 0.
    let unilateral = &rows[2]["passive"];
    assert!(unilateral["contact_loss_percent"].as_f64().unwrap() > 0.0);
    assert_eq!(unilateral["min"].as_f64().unwrap(), 0.0);
}
