//! The socket ring: the floor under the floor. Three processes pass a 64-byte message around a
//! ring of Unix-domain stream sockets, as the raw Zenoh ring does over Zenoh
//! (`runtime::ring`), with no transport library at all: what one round of three hops costs
//! on this machine in its present state. `orchestrator bench` reports it beside the Zenoh ring
//! and the distributed run, measured in the same invocation.

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::OrchestratorError;

/// Payload of a ring message, bytes (as the Zenoh ring's).
pub const PAYLOAD: usize = runtime::ring::RING_PAYLOAD;

/// Timed rounds of a measurement (after a tenth of that as warm-up): 0.5–3 s at the 16 000–
/// 100 000 rounds/s seen on this machine, long enough for its scheduling noise to average.
pub const ROUNDS: u64 = 50_000;

fn socket(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("ring-{index}.sock"))
}

fn io_error(dir: &Path, what: &str, source: std::io::Error) -> OrchestratorError {
    OrchestratorError::SocketRing {
        dir: dir.to_path_buf(),
        what: what.to_string(),
        source,
    }
}

/// Runs node `index` of `nodes` in `dir`: listens on its socket, connects to the next node's
/// (retrying until it exists, within `timeout`), then forwards `warmup` + `rounds` messages.
/// Node 0 injects them and returns the rate of the timed rounds (rounds/s); the others None.
pub fn node(
    dir: &Path,
    index: usize,
    nodes: usize,
    warmup: u64,
    rounds: u64,
    timeout: Duration,
) -> Result<Option<f64>, OrchestratorError> {
    let err = |what: &str, e| io_error(dir, what, e);
    let listener = UnixListener::bind(socket(dir, index)).map_err(|e| err("bind", e))?;
    let deadline = Instant::now() + timeout;
    let next_path = socket(dir, (index + 1) % nodes);
    let mut next = loop {
        match UnixStream::connect(&next_path) {
            Ok(s) => break s,
            Err(e) if Instant::now() >= deadline => return Err(err("connect", e)),
            // The next node has not bound its socket yet.
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    };
    let (mut prev, _) = listener.accept().map_err(|e| err("accept", e))?;
    for s in [&prev, &next] {
        s.set_read_timeout(Some(timeout))
            .map_err(|e| err("set a timeout", e))?;
    }
    let mut payload = [0u8; PAYLOAD];
    let mut start = Instant::now();
    for round in 0..warmup + rounds {
        if index == 0 {
            if round == warmup {
                start = Instant::now();
            }
            payload[..8].copy_from_slice(&round.to_le_bytes());
            next.write_all(&payload).map_err(|e| err("write", e))?;
            prev.read_exact(&mut payload).map_err(|e| err("read", e))?;
        } else {
            prev.read_exact(&mut payload).map_err(|e| err("read", e))?;
            next.write_all(&payload).map_err(|e| err("write", e))?;
        }
    }
    Ok((index == 0).then(|| rounds as f64 / start.elapsed().as_secs_f64()))
}

/// The socket ring through three processes (`orchestrator ring-node --socket DIR`), rounds
/// per second as node 0 prints it.
pub fn measure(
    bin: &Path,
    rounds: u64,
    timeout: f64,
    cpu: Option<usize>,
) -> Result<f64, OrchestratorError> {
    let dir = tempfile::tempdir().map_err(|source| OrchestratorError::Output {
        path: std::env::temp_dir(),
        source,
    })?;
    let spawn = |i: usize| {
        let mut command = std::process::Command::new(bin);
        if let Some(cpu) = cpu {
            runtime::affinity::pin_command(&mut command, cpu, true);
        }
        command
            .args(["ring-node", "--socket"])
            .arg(dir.path())
            .args(["--index", &i.to_string(), "--nodes", "3"])
            .args(["--rounds", &rounds.to_string()])
            .args(["--warmup", &(rounds / 10).to_string()])
            .args(["--timeout", &timeout.to_string()])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .map_err(|source| OrchestratorError::Spawn {
                program: bin.to_path_buf(),
                source,
            })
    };
    let mut children = Vec::new();
    for i in 0..3 {
        match spawn(i) {
            Ok(c) => children.push(c),
            Err(e) => {
                for mut c in children {
                    let _ = c.kill();
                    let _ = c.wait();
                }
                return Err(e);
            }
        }
    }
    let outputs: Vec<_> = children.into_iter().map(|c| c.wait_with_output()).collect();
    let mut rate = None;
    for (i, out) in outputs.into_iter().enumerate() {
        let out = out.map_err(|e| io_error(dir.path(), "wait for a node", e))?;
        if !out.status.success() {
            return Err(io_error(
                dir.path(),
                &format!("node {i}"),
                std::io::Error::other(format!("exited with {}", out.status)),
            ));
        }
        if i == 0 {
            rate = String::from_utf8_lossy(&out.stdout)
                .trim()
                .parse::<f64>()
                .ok();
        }
    }
    rate.ok_or_else(|| {
        io_error(
            dir.path(),
            "node 0",
            std::io::Error::other("printed no rate"),
        )
    })
}

#[cfg(test)]
#[path = "tests/socket_ring.rs"]
mod tests;
