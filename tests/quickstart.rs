//! README.md's quick start, run as written: its commands are read from the README itself, so
//! the test fails when the page shows a command that does not work. Short forms: the install
//! and build steps and `cargo test` are what runs this test; `view` is served with `--web` on
//! free ports (no display here) and asked for its page.

mod common;

use std::fs;
use std::io::{Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use common::{python, repo, start_with_env};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");
const ORCHESTRATOR: &str = "target/release/orchestrator";

/// The lines of the first ```sh block after `heading` in README.md.
fn sh_block_after(readme: &str, heading: &str) -> Vec<String> {
    let start = readme
        .find(heading)
        .unwrap_or_else(|| panic!("README.md has no {heading:?}"));
    readme[start..]
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .unwrap_or_else(|| panic!("no sh block after {heading:?}"))
        .lines()
        .map(str::to_string)
        .collect()
}

/// The arguments of an `orchestrator` command line (no quoting is used in the README's).
fn orchestrator_args(line: &str) -> Vec<String> {
    let rest = line
        .trim()
        .strip_prefix(ORCHESTRATOR)
        .unwrap_or_else(|| panic!("not an orchestrator command: {line}"));
    rest.split_whitespace().map(str::to_string).collect()
}

/// An HTTP GET of / on the port answers 200, within `limit` (the viewer takes a while to start).
fn answers_http(port: u16, limit: Duration) -> bool {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if let Ok(mut s) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            let _ = s.set_read_timeout(Some(Duration::from_secs(5)));
            if s.write_all(b"GET / HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")
                .is_ok()
            {
                let mut head = [0u8; 12];
                if s.read_exact(&mut head).is_ok() && head.starts_with(b"HTTP/1.") {
                    return &head[9..12] == b"200";
                }
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    false
}

#[test]
fn the_readme_quick_start_runs_as_written() {
    let readme = fs::read_to_string(repo().join("README.md")).unwrap();
    let setup = sh_block_after(&readme, "# pac-cosim");
    let quick = sh_block_after(&readme, "## Quick start");
    assert_eq!(
        setup.len(),
        2,
        "the two set-up commands at the top: {setup:?}"
    );
    assert_eq!(setup[1], "cargo test --release --workspace");
    assert_eq!(
        quick[..2],
        setup[..],
        "the quick start starts with the set-up commands"
    );
    assert_eq!(quick.len(), 3, "{quick:?}");

    // The main job, as written after its install and build steps, in a fresh directory that
    // has the repository's scenarios.
    let run = setup[0]
        .split(" && ")
        .last()
        .expect("the first command ends with the run");
    assert!(run.contains(" run "), "{run}");
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(repo().join("scenarios"), dir.path().join("scenarios")).unwrap();
    fs::create_dir(dir.path().join("recordings")).unwrap();
    let args = orchestrator_args(run);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = common::run(Path::new(BIN), dir.path(), &args);
    assert!(out.status.success(), "{run}: {}{}", out.stdout, out.stderr);
    assert!(out.stdout.contains("Fm"), "{}", out.stdout);
    let csv = fs::read_to_string(dir.path().join("recordings/paper.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5002, "header and rows k = 0..5000");
    let figures = fs::read_dir(dir.path().join("recordings/paper"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "png"))
        })
        .count();
    assert!(figures >= 1, "no figure in recordings/paper");
    // The recording, read by the mcap Python library rather than by this project's reader.
    let mcap = dir.path().join("recordings/paper.mcap");
    let count = std::process::Command::new(python())
        .args([
            "-c",
            "import sys\nfrom mcap.reader import make_reader\n\
             r = make_reader(open(sys.argv[1], 'rb'))\n\
             print(sum(1 for _ in r.iter_messages()))",
            mcap.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        count.status.success(),
        "{}",
        String::from_utf8_lossy(&count.stderr)
    );
    let messages: u64 = String::from_utf8_lossy(&count.stdout)
        .trim()
        .parse()
        .unwrap();
    assert!(messages > 15_000, "{messages} messages in the recording");

    // `view` of that recording, served to a browser instead of a window.
    let view = orchestrator_args(&quick[2]);
    assert_eq!(view.first().map(String::as_str), Some("view"), "{view:?}");
    let web = common::free_port();
    let grpc = common::free_port();
    let (web_s, grpc_s) = (web.to_string(), grpc.to_string());
    let mut args: Vec<&str> = view.iter().map(String::as_str).collect();
    args.extend(["--web", "--web-port", &web_s, "--grpc-port", &grpc_s]);
    let rerun = python().with_file_name("rerun");
    let viewer = start_with_env(
        Path::new(BIN),
        dir.path(),
        "view",
        &args,
        &[
            ("PAC_RERUN", rerun.to_str().unwrap()),
            ("HOME", dir.path().to_str().unwrap()),
        ],
    );
    let served = answers_http(web, Duration::from_secs(60));
    // SAFETY: kill(2) on our own child, still running (its Guard waits for it below).
    unsafe {
        libc::kill(viewer.child.id() as i32, libc::SIGTERM);
    }
    let stopped = viewer.finish();
    assert!(
        served,
        "the web viewer never answered: {}{}",
        stopped.stdout, stopped.stderr
    );
    assert!(
        stopped.status.success(),
        "{}{}",
        stopped.stdout,
        stopped.stderr
    );
}

/// The README's Python example, run as written by the package `scripts/install-deps` installed
/// into the project's environment, in a fresh directory that has the repository's scenarios.
#[test]
fn the_readme_python_example_runs_with_the_installed_package() {
    let readme = fs::read_to_string(repo().join("README.md")).unwrap();
    let start = readme
        .find("## From Python")
        .expect("README.md has no From Python");
    let code = readme[start..]
        .split("```python\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a python block after From Python");
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(repo().join("scenarios"), dir.path().join("scenarios")).unwrap();
    fs::create_dir(dir.path().join("recordings")).unwrap();
    let script = format!("{code}\nprint(len(table), summary['std'])\n");
    let out = std::process::Command::new(python())
        .args(["-c", &script])
        .current_dir(dir.path())
        // The installed package, not a build on the path.
        .env_remove("PYTHONPATH")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let rows: usize = stdout
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{stdout}"));
    assert_eq!(rows, 5001, "rows k = 0..5000");
    assert!(dir.path().join("recordings/gamma10.mcap").exists());
}
