//! `orchestrator view`: rerun's web viewer opened on a fresh recording in headless Chromium
//! shows the blueprint's contact-force plot with data; bad input is refused before rerun starts.
//! The browser test says SKIPPED, with the reason, where Chromium, Node.js or the Node packages
//! that scripts/install-deps installs are missing.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{python, repo, run, start_with_env};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

/// Chromium, node and target/node/node_modules, or the reason the browser test cannot run.
fn browser_tools() -> Result<(PathBuf, PathBuf), String> {
    let chromium = std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if !chromium.exists() {
        return Err(format!("{} is not installed", chromium.display()));
    }
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        return Err("node is not installed".into());
    }
    let modules = repo().join("target/node/node_modules");
    for package in ["playwright-core", "pngjs"] {
        if !modules.join(package).exists() {
            return Err(format!(
                "{} is missing (scripts/install-deps installs it)",
                modules.join(package).display()
            ));
        }
    }
    Ok((chromium, modules))
}

#[test]
fn the_web_viewer_opens_a_recording_on_the_contact_force_plot() {
    let (chromium, modules) = match browser_tools() {
        Ok(t) => t,
        Err(reason) => {
            println!("SKIPPED: {reason}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper.toml",
        "paper.mcap",
        &["--in-process"],
    );
    let (web, grpc) = (common::free_port(), common::free_port());
    let rerun = python().with_file_name("rerun");
    let view = start_with_env(
        Path::new(BIN),
        dir.path(),
        "view",
        &[
            "view",
            "paper.mcap",
            "--web",
            "--web-port",
            &web.to_string(),
            "--grpc-port",
            &grpc.to_string(),
        ],
        &[
            ("PAC_RERUN", rerun.to_str().unwrap()),
            ("HOME", dir.path().to_str().unwrap()),
        ],
    );
    let url =
        format!("http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy");
    let shot = dir.path().join("rerun-view.png");
    let browser = Command::new("node")
        .arg(repo().join("tests/browser/rerun_view.js"))
        .args([url.as_str(), shot.to_str().unwrap(), "240"])
        .env("NODE_PATH", &modules)
        .env("CHROMIUM", &chromium)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&browser.stdout).into_owned();
    let pid = view.child.id() as i32;
    // SAFETY: kill(2) on our own child, still running (its Guard waits for it below).
    unsafe {
        libc::kill(pid, libc::SIGTERM);
    }
    let stopped = view.finish();
    assert!(
        browser.status.success(),
        "the contact-force view showed no force line: {report}{}\nview: {}{}",
        String::from_utf8_lossy(&browser.stderr),
        stopped.stdout,
        stopped.stderr
    );
    let result: serde_json::Value = serde_json::from_str(report.trim()).unwrap();
    // Blank before the recording arrived, the force line once it did.
    assert_eq!(result["blank_red_pixels"], 0, "{report}");
    assert!(result["red_pixels"].as_u64().unwrap() > 300, "{report}");
    assert!(fs::metadata(&shot).unwrap().len() > 10_000);
    // The viewer stops with `view`, and nothing of it stays behind.
    assert!(
        stopped.status.success(),
        "{}{}",
        stopped.stdout,
        stopped.stderr
    );
    assert!(
        stopped.stdout.contains("viewer stopped"),
        "{}",
        stopped.stdout
    );
    assert!(
        common::processes_with(&format!("pac-view-{pid}-")).is_empty(),
        "rerun outlived `orchestrator view`"
    );
    if std::env::var_os("PAC_UPDATE_FIGURES").is_some() {
        let figures = repo().join("docs/figures");
        fs::create_dir_all(&figures).unwrap();
        fs::copy(&shot, figures.join("rerun-view.png")).unwrap();
    }
    eprintln!("browser: {report}");
}

#[test]
fn view_refuses_what_is_not_a_recording_and_says_how_to_get_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let missing = run(Path::new(BIN), dir.path(), &["view", "nothing.mcap"]);
    assert_eq!(missing.status.code(), Some(2), "{}", missing.stderr);
    assert!(
        missing.stderr.contains("nothing.mcap"),
        "{}",
        missing.stderr
    );
    fs::write(dir.path().join("table.mcap"), "t,y\n0,1\n").unwrap();
    let not_mcap = run(Path::new(BIN), dir.path(), &["view", "table.mcap"]);
    assert_eq!(not_mcap.status.code(), Some(2), "{}", not_mcap.stderr);
    assert!(
        not_mcap.stderr.contains("table.mcap: not an MCAP file"),
        "{}",
        not_mcap.stderr
    );
    common::record_run(BIN, dir.path(), "paper.toml", "r.mcap", &["--in-process"]);
    let no_rerun = run(
        Path::new(BIN),
        dir.path(),
        &["view", "r.mcap", "--rerun", "/nonexistent/rerun"],
    );
    assert_eq!(no_rerun.status.code(), Some(2), "{}", no_rerun.stderr);
    assert!(
        no_rerun.stderr.contains("pip install rerun-sdk==0.41.0"),
        "{}",
        no_rerun.stderr
    );
    // Nothing was written beside the recording.
    assert_eq!(common::listing(dir.path()), ["r.mcap", "table.mcap"]);
}
