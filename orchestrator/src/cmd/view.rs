//! `orchestrator view RUN.mcap`: rerun opened on a recording with the paper's figures laid out
//! (the blueprint `recordings/rerun-blueprint.rbl`, made by `scripts/rerun-blueprint.py`).
//!
//! rerun applies a blueprint only to recordings of its application id, and names a recording
//! opened from an MCAP after the file; so the recording is converted first (`rerun mcap convert
//! --application-id pac-cosim`, simulation time as a duration timeline) into a temporary
//! directory that is removed when rerun exits.

use std::process::{Command, Stdio};

use super::prelude::*;

/// The blueprint, built in so that `view` works from any directory.
const BLUEPRINT: &[u8] = include_bytes!("../../../recordings/rerun-blueprint.rbl");
const APPLICATION_ID: &str = "pac-cosim";
/// The rerun release the blueprint is made with (its format changes between releases).
const RERUN_VERSION: &str = "0.41";
/// How long the viewer has to stop on SIGTERM before it is killed.
const STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(5);
const INSTALL: &str = "install it with `pip install rerun-sdk==0.41.0` (or pass --rerun PATH)";

#[derive(clap::Args)]
pub struct Args {
    pub recording: PathBuf,
    /// Serve the web viewer (open the printed address in a browser) instead of a window.
    #[arg(long)]
    pub web: bool,
    /// Address the web viewer and its data server listen on (with --web).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
    /// Port of the web viewer (with --web).
    #[arg(long, default_value_t = 9090)]
    pub web_port: u16,
    /// Port of rerun's data server the web viewer reads from (with --web).
    #[arg(long, default_value_t = 9876)]
    pub grpc_port: u16,
    /// The rerun executable (default: `rerun` on PATH, or $PAC_RERUN).
    #[arg(long, value_name = "PATH")]
    pub rerun: Option<PathBuf>,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    check_mcap(&args.recording)?;
    let rerun = args
        .rerun
        .clone()
        .or_else(|| std::env::var_os("PAC_RERUN").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("rerun"));
    let viewer = |message: String| OrchestratorError::Viewer {
        program: rerun.clone(),
        message,
    };
    let version = Command::new(&rerun)
        .arg("--version")
        .output()
        .map_err(|e| viewer(format!("cannot start it ({e}): {INSTALL}")))?;
    let version = String::from_utf8_lossy(&version.stdout).trim().to_string();
    if !version.contains(&format!(" {RERUN_VERSION}.")) {
        eprintln!(
            "warning: {} is `{version}`; the blueprint is made for rerun {RERUN_VERSION} and may not apply",
            rerun.display()
        );
    }
    // Removed on drop, when rerun has exited.
    let dir = tempfile::Builder::new()
        .prefix(&format!("pac-view-{}-", std::process::id()))
        .tempdir()
        .map_err(|source| OrchestratorError::Output {
            path: std::env::temp_dir(),
            source,
        })?;
    let blueprint = dir.path().join("pac-cosim.rbl");
    write(&blueprint, BLUEPRINT)?;
    let stem = args
        .recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    let rrd = dir.path().join(format!("{stem}.rrd"));
    let converted = Command::new(&rerun)
        .args(["mcap", "convert"])
        .arg(&args.recording)
        .args([
            "--application-id",
            APPLICATION_ID,
            "--timeline-type",
            "duration",
            "-o",
        ])
        .arg(&rrd)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| viewer(format!("cannot start it ({e})")))?;
    if !converted.status.success() {
        return Err(viewer(format!(
            "converting {} failed ({}): {}",
            args.recording.display(),
            converted.status,
            String::from_utf8_lossy(&converted.stderr).trim()
        )));
    }
    let mut command = Command::new(&rerun);
    command.arg(&rrd).arg(&blueprint).stdin(Stdio::null());
    if args.web {
        command
            .args(["--web-viewer", "--bind", &args.bind])
            .args(["--web-viewer-port", &args.web_port.to_string()])
            .args(["--port", &args.grpc_port.to_string()]);
        let host = if args.bind == "0.0.0.0" {
            "localhost"
        } else {
            &args.bind
        };
        println!(
            "{}: open http://{host}:{}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A{}%2Fproxy (Ctrl-C stops the viewer)",
            args.recording.display(),
            args.web_port,
            args.grpc_port
        );
    }
    let status =
        run_until_signalled(command).map_err(|e| viewer(format!("cannot start it ({e})")))?;
    match status {
        Outcome::Exited(s) if s.success() => Ok(()),
        Outcome::Exited(s) => Err(viewer(format!("exited with {s}"))),
        Outcome::Stopped(signal) => {
            println!("viewer stopped (signal {signal})");
            Ok(())
        }
    }
}

/// The file is an MCAP file (its magic), or a clear error naming it.
fn check_mcap(path: &Path) -> Result<(), OrchestratorError> {
    use std::io::Read;
    let mut magic = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .map_err(|source| OrchestratorError::Input {
            path: path.to_path_buf(),
            source,
        })?;
    if &magic != b"\x89MCAP0\r\n" {
        return Err(OrchestratorError::Recording {
            path: path.to_path_buf(),
            message: "not an MCAP file (no MCAP magic at its start)".into(),
        });
    }
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), OrchestratorError> {
    std::fs::write(path, bytes).map_err(|source| OrchestratorError::Output {
        path: path.to_path_buf(),
        source,
    })
}

enum Outcome {
    Exited(std::process::ExitStatus),
    Stopped(i32),
}

/// Runs `command` in a process group of its own until it exits, or until this process is
/// asked to stop (SIGINT, SIGTERM, SIGHUP): then the whole group is stopped too. rerun from
/// pip is a Python wrapper around the viewer binary, and stopping only the wrapper would leave
/// the viewer (and its ports) behind.
fn run_until_signalled(mut command: Command) -> std::io::Result<Outcome> {
    use signal_hook::consts::{SIGCHLD, SIGHUP, SIGINT, SIGTERM};
    use std::os::unix::process::CommandExt;
    // Registered before the child starts, so neither its exit nor a stop request is missed.
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP, SIGCHLD])?;
    let mut child = command.process_group(0).spawn()?;
    let group = child.id() as i32;
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(Outcome::Exited(status));
        }
        // Blocks until a signal arrives; SIGCHLD alone means: look at the child again.
        let Some(signal) = signals.wait().find(|s| *s != SIGCHLD) else {
            continue;
        };
        // SAFETY: signals our own child's process group (its leader not yet reaped).
        unsafe {
            libc::killpg(group, libc::SIGTERM);
        }
        if wait_timeout::ChildExt::wait_timeout(&mut child, STOP_GRACE)?.is_none() {
            // SAFETY: as above.
            unsafe {
                libc::killpg(group, libc::SIGKILL);
            }
            child.wait()?;
        }
        return Ok(Outcome::Stopped(signal));
    }
}
