//! The `plant` binary's tools, run as a real process.

use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_plant");

fn paper() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/paper.toml")
        .to_string_lossy()
        .into_owned()
}

#[test]
fn model_prints_both_vertices() {
    let out = Command::new(BIN)
        .args(["model", &paper()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("k = 1800 N/m") && text.contains("k = 5400 N/m"),
        "{text}"
    );
}

#[test]
fn simulate_follows_the_recorded_force() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("u.csv");
    let rows: String = (0..200)
        .map(|k| format!("{},{}\n", k as f64 * 0.001, 100.0))
        .collect();
    std::fs::write(&input, format!("t,u\n{rows}")).unwrap();
    let out = Command::new(BIN)
        .args(["simulate", &paper(), "--input"])
        .arg(&input)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 201);
    for r in &rows {
        assert_eq!(r[3], r[2] * r[4], "y = k·x1");
    }
    // A constant push on the frame lifts the head.
    assert!(rows[200][4] > 0.0);
}

#[test]
fn bad_force_file_names_the_line_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("u.csv");
    std::fs::write(&input, "t,u\n0,1\n0.001,abc\n").unwrap();
    let out = Command::new(BIN)
        .args(["simulate", &paper(), "--input"])
        .arg(&input)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("u.csv:3"), "{err}");
}

#[test]
fn participant_without_an_orchestrator_gives_up_with_a_message() {
    let out = Command::new(BIN)
        .args([
            "--run",
            "nobody",
            "--connect",
            "tcp/127.0.0.1:9",
            "--timeout",
            "0.5",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("timed out") && err.contains("instantiation"),
        "{err}"
    );
}

#[test]
fn map_generate_is_reproducible_and_a_bad_map_is_refused_by_line() {
    let dir = tempfile::tempdir().unwrap();
    let generate = |out: &str, seed: &str| {
        let o = Command::new(BIN)
            .args(["map", "generate", "--spans", "6", "--span-length", "55..65"])
            .args(["--droppers", "9", "--seed", seed, out])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(dir.path().join(out)).unwrap()
    };
    assert_eq!(generate("a.toml", "7"), generate("b.toml", "7"));
    assert_ne!(generate("a.toml", "7"), generate("c.toml", "8"));
    let plot = Command::new(BIN)
        .args(["map", "plot", "a.toml", "k.png"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(std::fs::metadata(dir.path().join("k.png")).unwrap().len() > 1000);

    std::fs::write(dir.path().join("bad.csv"), "s,k\n0,3000\n1,3000\n1,2000\n").unwrap();
    let bad = Command::new(BIN)
        .args(["map", "plot", "bad.csv", "bad.png"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.csv:4"), "{err}");
    assert!(!dir.path().join("bad.png").exists());
}
