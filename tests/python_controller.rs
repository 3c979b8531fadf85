//! Another language on the same wire: the Python controller (tests/python/controller.py, on
//! PyPI's eclipse-zenoh and protobuf, installed by scripts/install-deps into target/py) replaces
//! the Rust controller in a distributed paper run; its u matches the Rust run to 1e-9 relative.

mod common;

use std::fs;
use std::path::Path;

use common::{free_port, participants, python, repo, run, start};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn python_controller_runs_the_paper_scenario() {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo().join("scenarios/paper.toml");
    let s = scenario.to_str().unwrap();
    let schema = run(Path::new(BIN), dir.path(), &["schema", "--out", "pac.desc"]);
    assert!(schema.status.success(), "{}", schema.stderr);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let orchestrator = start(
        Path::new(BIN),
        dir.path(),
        "orchestrator",
        &[
            "run",
            s,
            "--remote",
            "--run",
            "py",
            "--listen",
            &endpoint,
            "--csv",
            "py.csv",
            "--timeout",
            "60",
        ],
    );
    let rust = participants(
        BIN,
        dir.path(),
        &["plant", "observer"],
        &["--run", "py", "--connect", &endpoint, "--timeout", "60"],
    );
    let script = repo().join("tests/python/controller.py");
    let controller = start(
        &python,
        dir.path(),
        "python",
        &[
            script.to_str().unwrap(),
            "--run",
            "py",
            "--connect",
            &endpoint,
            "--descriptor",
            "pac.desc",
            "--timeout",
            "60",
        ],
    );
    let out = orchestrator.finish();
    assert!(out.status.success(), "orchestrator: {}", out.stderr);
    let py = controller.finish();
    assert!(
        py.status.success(),
        "python controller: {}{}",
        py.stdout,
        py.stderr
    );
    for p in rust {
        let o = p.finish();
        assert!(o.status.success(), "{}", o.stderr);
    }
    let reference = run(
        Path::new(BIN),
        dir.path(),
        &["run", s, "--in-process", "--csv", "rust.csv"],
    );
    assert!(reference.status.success());
    let (a, b) = (
        fs::read_to_string(dir.path().join("py.csv")).unwrap(),
        fs::read_to_string(dir.path().join("rust.csv")).unwrap(),
    );
    let (u_py, u_rust) = (column(&a, "u"), column(&b, "u"));
    assert_eq!(u_py.len(), 5001);
    let scale = u_rust.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (k, (p, r)) in u_py.iter().zip(&u_rust).enumerate() {
        let rel = (p - r).abs() / r.abs().max(1e-3 * scale);
        assert!(
            rel <= 1e-9,
            "u at step {k}: python {p}, rust {r} (relative {rel:e})"
        );
    }
}
