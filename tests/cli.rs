//! End-to-end tests of the `orchestrator` binary: real processes, real files read back.

mod common;

use std::fs;
use std::path::Path;

use common::{listing, repo, Outcome};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

fn paper_text() -> String {
    fs::read_to_string(repo().join("scenarios/paper.toml")).unwrap()
}

fn orchestrator(dir: &Path, args: &[&str]) -> Outcome {
    common::run(Path::new(BIN), dir, args)
}

#[test]
fn in_process_run_writes_the_documented_csv() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let scenario = scenario.to_str().unwrap();
    let out = orchestrator(
        dir.path(),
        &["run", scenario, "--in-process", "--csv", "a.csv"],
    );
    assert!(out.status.success(), "{}", out.stderr);
    assert!(out.stdout.contains("Fm"), "{}", out.stdout);
    let text = fs::read_to_string(dir.path().join("a.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,s,k,y,u,z1,z2,z3,z4,zhat1,zhat2,zhat3,zhat4,w")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5001);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 14);
        assert_eq!(row[0], k as f64 * 0.001, "t is k·h at row {k}");
        assert_eq!(row[3], row[2] * row[5], "y = k·x1 at row {k}");
    }
    // Integral action: the mean over three whole spans (0.78 s each) from t = 2 s is y_d.
    let window = &rows[2000..2000 + 3 * 780];
    let mean = window.iter().map(|r| r[3]).sum::<f64>() / window.len() as f64;
    assert!((mean - 100.0).abs() < 0.05, "mean {mean}");
    // Same scenario, same binary: byte-identical file.
    let again = orchestrator(
        dir.path(),
        &["run", scenario, "--in-process", "--csv", "b.csv"],
    );
    assert!(again.status.success());
    assert_eq!(text, fs::read_to_string(dir.path().join("b.csv")).unwrap());
    // Every run is recorded (MCAP) unless told not to.
    assert_eq!(listing(dir.path()), vec!["a.csv", "b.csv", "recordings"]);
    let recordings = listing(&dir.path().join("recordings"));
    assert_eq!(recordings.len(), 2, "{recordings:?}");
    assert!(recordings
        .iter()
        .all(|r| r.starts_with("paper-") && r.ends_with(".mcap")));
}

/// Each invalid scenario: exit 2, a message naming the file and the key, and nothing written.
#[test]
fn bad_scenarios_exit_2_name_the_key_and_write_nothing() {
    let paper = paper_text();
    let replace = |old: &str, new: &str| {
        assert!(paper.contains(old), "{old}");
        paper.replacen(old, new, 1)
    };
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "mass.toml",
            replace("m1 = 8.0", "m1 = 0.0"),
            "pantograph.m1",
        ),
        (
            "frame.toml",
            replace("m2 = 12.0", "m2 = -3.0"),
            "pantograph.m2",
        ),
        (
            "spring.toml",
            replace("k1 = 10000.0", "k1 = -1.0"),
            "pantograph.k1",
        ),
        (
            "stiffness.toml",
            replace("K0 = 3600.0", "K0 = 0.0"),
            "catenary.K0",
        ),
        (
            "variation.toml",
            replace("v = 0.5", "v = 1.2"),
            "catenary.v",
        ),
        (
            "region.toml",
            replace("alpha = 10.0", "alpha = 60.0"),
            "controller.alpha",
        ),
        (
            "gamma.toml",
            replace("gamma = 20.0", "gamma = -2.0"),
            "observer.gamma",
        ),
        (
            "step.toml",
            replace("step = 0.001", "step = -0.001"),
            "simulation.step",
        ),
        (
            "divide.toml",
            replace("step = 0.001", "step = 0.0007"),
            "simulation.duration",
        ),
        (
            "unknown.toml",
            replace("span = 65.0", "span = 65.0\nsag = 0.1"),
            "catenary.sag",
        ),
        (
            "type.toml",
            replace("duration = 5.0", "duration = \"5 s\""),
            "simulation.duration",
        ),
        (
            "missing-key.toml",
            replace("[train]\nspeed_kmh = 300.0", "[train]"),
            "train.speed_kmh",
        ),
    ];
    for (name, text, key) in cases {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(name), text).unwrap();
        let out = orchestrator(
            dir.path(),
            &["run", name, "--in-process", "--csv", "run.csv"],
        );
        assert_eq!(out.status.code(), Some(2), "{name}: {}", out.stderr);
        assert!(
            out.stderr.contains(name),
            "{name}: message lacks the file: {}",
            out.stderr
        );
        assert!(
            out.stderr.contains(key),
            "{name}: message lacks `{key}`: {}",
            out.stderr
        );
        assert_eq!(
            out.stderr.trim().lines().count(),
            1,
            "{name}: one message: {}",
            out.stderr
        );
        assert_eq!(
            listing(dir.path()),
            vec![name.to_string()],
            "{name}: wrote files"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let out = orchestrator(
        dir.path(),
        &["run", "absent.toml", "--in-process", "--csv", "x.csv"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stderr.contains("absent.toml"), "{}", out.stderr);
    assert!(listing(dir.path()).is_empty());
}

#[test]
fn infeasible_design_exits_2_with_the_lmi_vertex_and_bound_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let text = paper_text().replacen("beta = 50.0", "beta = 10.5", 1);
    fs::write(dir.path().join("fast.toml"), text).unwrap();
    let out = orchestrator(
        dir.path(),
        &["run", "fast.toml", "--in-process", "--csv", "r.csv"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("controller design"), "{}", out.stderr);
    assert!(out.stderr.contains("(10)"), "{}", out.stderr);
    assert!(out.stderr.contains("vertex"), "{}", out.stderr);
    assert!(out.stderr.contains("no alpha"), "{}", out.stderr);
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
    let out = orchestrator(dir.path(), &["design", "fast.toml", "--json", "d.json"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(listing(dir.path()), vec!["fast.toml"]);
}

#[test]
fn design_json_has_the_documented_fields() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let out = orchestrator(
        dir.path(),
        &["design", scenario.to_str().unwrap(), "--json", "d.json"],
    );
    assert!(out.status.success(), "{}", out.stderr);
    assert!(out.stdout.contains("K "), "{}", out.stdout);
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("d.json")).unwrap()).unwrap();
    let k = json["controller"]["K"].as_array().unwrap();
    assert_eq!(k.len(), 5);
    let (lo, hi) = (
        json["controller"]["grid_real_part"]["min"]
            .as_f64()
            .unwrap(),
        json["controller"]["grid_real_part"]["max"]
            .as_f64()
            .unwrap(),
    );
    assert!(lo >= -50.0 && hi <= -10.0, "[{lo}, {hi}]");
    for vertex in json["controller"]["vertex_eigenvalues"].as_array().unwrap() {
        for e in vertex.as_array().unwrap() {
            let re = e[0].as_f64().unwrap();
            assert!((-50.0..=-10.0).contains(&re), "{re}");
        }
    }
    assert_eq!(json["observer"]["form"], "paper");
    assert_eq!(json["observer"]["L"].as_array().unwrap().len(), 2);
    assert!(json["observer"]["grid_real_part"]["max"].as_f64().unwrap() <= -20.0);
    assert!(json["solve_ms"].as_f64().unwrap() > 0.0);
}

#[test]
fn plot_draws_the_figures_from_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper-200kmh.toml");
    let scenario = scenario.to_str().unwrap();
    let out = orchestrator(
        dir.path(),
        &[
            "run",
            scenario,
            "--in-process",
            "--csv",
            "r.csv",
            "--plot",
            "fig",
        ],
    );
    assert!(out.status.success(), "{}", out.stderr);
    let figures = listing(&dir.path().join("fig"));
    assert_eq!(
        figures,
        vec![
            "contact_force.png",
            "u.png",
            "x1.png",
            "x1dot.png",
            "x2.png",
            "x2dot.png"
        ]
    );
    for f in figures {
        let bytes = fs::read(dir.path().join("fig").join(&f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{f} is not a PNG");
        assert!(bytes.len() > 10_000, "{f} is nearly empty");
    }
    let out = orchestrator(
        dir.path(),
        &["plot", "r.csv", "--target", "100", "--out", "again"],
    );
    assert!(out.status.success(), "{}", out.stderr);
    assert_eq!(listing(&dir.path().join("again")).len(), 6);
    fs::write(dir.path().join("bad.csv"), "t,y\n0,1\n").unwrap();
    let out = orchestrator(dir.path(), &["plot", "bad.csv", "--out", "never"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stderr.contains("bad.csv"), "{}", out.stderr);
    assert!(!dir.path().join("never").exists());
}

#[test]
fn bench_reports_its_json_keys() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let out = orchestrator(
        dir.path(),
        &[
            "bench",
            "--in-process",
            "--scenario",
            scenario.to_str().unwrap(),
            "--repetitions",
            "3",
            "--realtime-scenario",
            scenario.to_str().unwrap(),
            "--json",
            "b.json",
        ],
    );
    assert!(out.status.success(), "{}", out.stderr);
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("b.json")).unwrap()).unwrap();
    assert!(json["in_process_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(json["design_ms"].as_f64().unwrap() > 0.0);
    // The whole run: 5 s simulated, timed from outside, so at least the wall time of a run.
    let whole = &json["whole_run"];
    assert_eq!(whole["simulated_seconds"].as_f64(), Some(5.0));
    let seconds = whole["seconds"].as_f64().unwrap();
    assert!(seconds > 0.0, "{whole}");
    assert_eq!(whole["real_time_factor"].as_f64(), Some(5.0 / seconds));
    assert!(
        fs::read_dir(dir.path())
            .unwrap()
            .all(|e| e.unwrap().file_name() != "recordings"),
        "the timed runs record nothing"
    );
}

/// The bench's socket ring as `orchestrator bench` starts it: three `ring-node --socket`
/// processes pass the message round; node 0 prints a positive rate, the others nothing.
#[test]
fn the_socket_ring_runs_through_three_processes() {
    let dir = tempfile::tempdir().unwrap();
    let sockets = dir.path().to_str().unwrap().to_string();
    let nodes: Vec<_> = (0..3)
        .map(|i| {
            let index = i.to_string();
            let args = [
                "ring-node",
                "--socket",
                &sockets,
                "--index",
                &index,
                "--nodes",
                "3",
                "--rounds",
                "500",
                "--warmup",
                "50",
                "--timeout",
                "20",
            ];
            common::start(Path::new(BIN), dir.path(), &format!("node{i}"), &args)
        })
        .collect();
    for (i, node) in nodes.into_iter().enumerate() {
        let out = node.finish();
        assert!(out.status.success(), "node {i}: {}", out.stderr);
        if i == 0 {
            let rate: f64 = out.stdout.trim().parse().unwrap();
            assert!(rate > 0.0 && rate.is_finite(), "{rate}");
        } else {
            assert!(out.stdout.trim().is_empty(), "{}", out.stdout);
        }
    }
}

#[test]
fn docs_cli_md_is_current_and_names_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let out = orchestrator(dir.path(), &["cli-reference", "--out", "CLI.md"]);
    assert!(out.status.success(), "{}", out.stderr);
    let generated = fs::read_to_string(dir.path().join("CLI.md")).unwrap();
    let committed = fs::read_to_string(repo().join("docs/CLI.md")).unwrap();
    assert!(
        generated == committed,
        "docs/CLI.md is stale: regenerate it with `target/release/orchestrator cli-reference --out docs/CLI.md`"
    );
    // Independently of the generator: every command `--help` lists has its section.
    let help = orchestrator(dir.path(), &["--help"]);
    assert!(help.status.success(), "{}", help.stderr);
    let commands: Vec<&str> = help
        .stdout
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert!(commands.len() >= 15, "{commands:?}");
    for c in commands {
        let heading = format!("## `orchestrator {c}`");
        assert!(committed.contains(&heading), "docs/CLI.md lacks {heading}");
    }
}
