//! Helpers shared by the end-to-end tests: bounded child processes that die with the test.

#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use wait_timeout::ChildExt;

pub const TIMEOUT: Duration = Duration::from_secs(120);

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A sibling binary of the one under test (cargo builds all workspace binaries there).
pub fn sibling(bin: &str, name: &str) -> PathBuf {
    let path = Path::new(bin).with_file_name(name);
    assert!(
        path.exists(),
        "{} is missing: build the workspace first (cargo test --workspace builds it)",
        path.display()
    );
    path
}

/// A child process that is killed if the test ends before it does.
pub struct Guard {
    pub child: Child,
    out: PathBuf,
    err: PathBuf,
}

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub struct Outcome {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

/// Starts `program args` in `dir`, output to files named after `tag`.
pub fn start(program: &Path, dir: &Path, tag: &str, args: &[&str]) -> Guard {
    start_with_env(program, dir, tag, args, &[])
}

/// [`start`] with extra environment variables for the child.
pub fn start_with_env(
    program: &Path,
    dir: &Path,
    tag: &str,
    args: &[&str],
    env: &[(&str, &str)],
) -> Guard {
    let (out, err) = (
        dir.join(format!(".{tag}.out")),
        dir.join(format!(".{tag}.err")),
    );
    let child = Command::new(program)
        .args(args)
        .envs(env.iter().copied())
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(fs::File::create(&out).unwrap())
        .stderr(fs::File::create(&err).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("start {}: {e}", program.display()));
    Guard { child, out, err }
}

impl Guard {
    /// Waits (bounded) for the process and collects its output.
    pub fn finish(mut self) -> Outcome {
        let status = self
            .child
            .wait_timeout(TIMEOUT)
            .unwrap()
            .unwrap_or_else(|| panic!("process did not finish in {TIMEOUT:?}"));
        let read = |p: &Path| {
            let s = fs::read_to_string(p).unwrap_or_default();
            let _ = fs::remove_file(p);
            s
        };
        Outcome {
            status,
            stdout: read(&self.out),
            stderr: read(&self.err),
        }
    }
}

/// Runs a program to completion (bounded).
pub fn run(program: &Path, dir: &Path, args: &[&str]) -> Outcome {
    start(program, dir, "run", args).finish()
}

pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        // Our own process logs (.<tag>.out/.err) are not the program's output.
        .filter(|n| !(n.starts_with('.') && (n.ends_with(".out") || n.ends_with(".err"))))
        .collect();
    v.sort();
    v
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Serialises the tests of one binary that start several processes: on a 2-core machine,
/// parallel distributed runs only compete for the cores and stretch every timeout.
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The Python of the venv that scripts/install-deps creates (or PAC_PYTHON).
pub fn python() -> PathBuf {
    let p = std::env::var_os("PAC_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/py/bin/python"));
    assert!(
        p.exists(),
        "{} is missing: run scripts/install-deps (it creates the venv the Python tests use)",
        p.display()
    );
    p
}

/// Starts the participant binaries `roles` (siblings of `bin`) with the same arguments.
pub fn participants(bin: &str, dir: &Path, roles: &[&str], args: &[&str]) -> Vec<Guard> {
    roles
        .iter()
        .map(|role| start(&sibling(bin, role), dir, role, args))
        .collect()
}

/// The processes whose command line contains `needle`.
pub fn processes_with(needle: &str) -> Vec<i32> {
    fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<i32>().ok())
        .filter(|pid| {
            fs::read(format!("/proc/{pid}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).contains(needle))
                .unwrap_or(false)
        })
        .collect()
}

/// Waits until process `pid` (not our child) exits, through a pidfd; false after `timeout`.
pub fn await_exit(pid: i32, timeout: std::time::Duration) -> bool {
    // SAFETY: plain syscalls on a pid and the fd they return.
    unsafe {
        let fd = libc::syscall(libc::SYS_pidfd_open, pid, 0) as i32;
        if fd < 0 {
            return true; // already gone
        }
        let mut p = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let n = libc::poll(&mut p, 1, timeout.as_millis() as i32);
        libc::close(fd);
        n == 1
    }
}

/// Runs a shipped scenario with `bin` (the orchestrator), recording to `out` in `dir`; the run
/// must succeed.
pub fn record_run(bin: &str, dir: &Path, scenario: &str, out: &str, extra: &[&str]) {
    let s = repo().join("scenarios").join(scenario);
    let mut args = vec!["run", s.to_str().unwrap(), "--record", out, "--quiet"];
    args.extend(extra);
    let o = run(Path::new(bin), dir, &args);
    assert!(o.status.success(), "{scenario}: {}", o.stderr);
}

/// A shipped 300 km/h FE scenario cut to 1 s (83 m from the first interior support), its
/// catenary file by absolute path.
pub fn short_fe_scenario(dir: &Path, shipped: &str) -> PathBuf {
    let text = fs::read_to_string(repo().join("scenarios").join(shipped)).unwrap();
    let catenary = repo().join("scenarios/en50318/catenary.toml");
    let text = text
        .replace(
            "fe = \"en50318/catenary.toml\"",
            &format!("fe = {:?}", catenary.to_string_lossy()),
        )
        .replace("duration = 3.6", "duration = 1.0")
        .replace("evaluate_from = 2.16", "evaluate_from = 0.5");
    assert!(text.contains("duration = 1.0") && text.contains("evaluate_from = 0.5"));
    let path = dir.join(shipped);
    fs::write(&path, text).unwrap();
    path
}

/// The paper scenario cut to 0.5 s (500 steps, evaluated from 0.2 s), written to
/// `dir/short.toml`: a study's short runs (the soak and sweep tests).
pub fn short_paper(dir: &Path) -> PathBuf {
    let paper = fs::read_to_string(repo().join("scenarios/paper.toml")).unwrap();
    let text = paper
        .replacen("duration = 5.0 ", "duration = 0.5 ", 1)
        .replacen("evaluate_from = 2.0 ", "evaluate_from = 0.2 ", 1);
    assert!(text.contains("duration = 0.5 ") && text.contains("evaluate_from = 0.2 "));
    let path = dir.join("short.toml");
    fs::write(&path, text).unwrap();
    path
}
