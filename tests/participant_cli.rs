//! The `observer` and `controller` binaries (one command line, `runtime::cli`), run as real
//! processes.

use std::path::PathBuf;
use std::process::Command;

/// The participant binaries of the crate running this file, with the figure `gains` prints
/// from the report below: the observer's L_1 = 0.25, the controller's K_1 = 1.5. The file is
/// a test of both crates (Cargo builds a crate's binary only for its own integration tests),
/// each testing its own binary.
fn participants() -> Vec<(PathBuf, &'static str)> {
    let mut v = Vec::new();
    if let Some(bin) = option_env!("CARGO_BIN_EXE_observer") {
        v.push((PathBuf::from(bin), "2.5e-1"));
    }
    if let Some(bin) = option_env!("CARGO_BIN_EXE_controller") {
        v.push((PathBuf::from(bin), "1.5e0"));
    }
    assert!(
        !v.is_empty(),
        "run as a test of the observer or controller crate"
    );
    v
}

#[test]
fn gains_reads_a_design_report() {
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("d.json");
    for (bin, expected) in participants() {
        std::fs::write(
            &design,
            r#"{"controller": {"K": [1.5, 2, 3, 4, -5]},
                "observer": {"form": "normalized", "L": [0.25, 2, 3, 4]}}"#,
        )
        .unwrap();
        let out = Command::new(&bin)
            .arg("gains")
            .arg(&design)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{}: {err}", bin.display());
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(expected), "{}: {text}", bin.display());
        std::fs::write(&design, "{}").unwrap();
        let out = Command::new(&bin)
            .arg("gains")
            .arg(&design)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", bin.display());
        assert!(String::from_utf8_lossy(&out.stderr).contains("d.json"));
    }
}

#[test]
fn participant_without_an_orchestrator_gives_up_with_a_message() {
    for (bin, _) in participants() {
        let out = Command::new(&bin)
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
        assert_eq!(out.status.code(), Some(1), "{}", bin.display());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("timed out") && err.contains("instantiation"),
            "{}: {err}",
            bin.display()
        );
        // The error names the role it is.
        let name = bin.file_name().unwrap().to_string_lossy().into_owned();
        assert!(err.starts_with(&format!("{name}:")), "{err}");
    }
}

/// `--help` names the binary and its role.
#[test]
fn help_names_the_participant() {
    for (bin, _) in participants() {
        let out = Command::new(&bin).arg("--help").output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stdout);
        let name = bin.file_name().unwrap().to_string_lossy().into_owned();
        assert!(text.contains(&format!("The {name} participant")), "{text}");
    }
}
