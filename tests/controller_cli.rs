//! The `controller` binary, run as a real process.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_controller");

#[test]
fn gains_reads_a_design_report() {
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("d.json");
    std::fs::write(
        &design,
        r#"{"controller": {"K": [1.5, 2, 3, 4, -5]},
            "observer": {"form": "normalized", "L": [0.25, 2, 3, 4]}}"#,
    )
    .unwrap();
    let out = Command::new(BIN)
        .arg("gains")
        .arg(&design)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let expected = if "controller" == "controller" {
        "1.5e0"
    } else {
        "2.5e-1"
    };
    assert!(text.contains(expected), "{text}");
    std::fs::write(&design, "{}").unwrap();
    let out = Command::new(BIN)
        .arg("gains")
        .arg(&design)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("d.json"));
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
