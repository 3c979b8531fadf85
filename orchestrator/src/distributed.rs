//! The distributed run: plant, observer and controller as separate processes over Zenoh.
//!
//! The orchestrator starts the participants (or, with `--remote`, attaches to running ones),
//! waits for their liveliness, instantiates them with the scenario and the design, starts the
//! run and then only listens: each participant waits for the data of step k it needs (the data
//! carries the step), so the orchestrator is off the critical path. It assembles the rows from
//! the three output streams, which gives the same samples, summary and CSV as the in-process
//! engine, bit for bit.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use protocol::wire::{self, keys, pb, Instantiation, Role, PROTOCOL_VERSION};
use runtime::{expect_step, Link, RuntimeError, ZenohArgs};

use crate::csv::CsvWriter;
use crate::engine::{Gains, Sample};
use crate::summary::{Summary, SummaryBuilder};
use crate::{OrchestratorError, Prepared};

/// How to reach the participants.
#[derive(Debug, Clone)]
pub enum Participants {
    /// Start them as child processes on loopback; binaries are looked up in `bin_dir`.
    Local { bin_dir: PathBuf },
    /// Attach to participants started elsewhere, through these Zenoh settings.
    Remote(ZenohArgs),
}

/// Outcome of a distributed run.
#[derive(Debug, Clone)]
pub struct DistributedRun {
    pub summary: Summary,
    /// Host of each participant, from its Ready message.
    pub hosts: Vec<(Role, String)>,
    pub run_id: String,
}

/// The directory of the running executable (where cargo puts the sibling binaries).
pub fn default_bin_dir() -> PathBuf {
    std::env::var_os("PAC_BIN_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::current_exe()
                .ok()
                .and_then(|p| p.parent().map(Path::to_path_buf))
        })
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Child participants that are killed when the run ends early.
struct Children {
    children: Vec<(Role, Child)>,
}

impl Children {
    /// Waits for every child to exit after a normal end (bounded; stragglers are killed).
    fn finish(mut self, timeout: Duration) -> Vec<(Role, Option<i32>)> {
        let deadline = std::time::Instant::now() + timeout;
        let mut codes = Vec::new();
        for (role, child) in self.children.iter_mut() {
            let remaining = deadline.saturating_duration_since(std::time::Instant::now());
            let code = wait_timeout::ChildExt::wait_timeout(child, remaining)
                .ok()
                .flatten()
                .and_then(|s| s.code());
            if code.is_none() {
                let _ = child.kill();
                let _ = child.wait();
            }
            codes.push((*role, code));
        }
        self.children.clear();
        codes
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, child) in self.children.iter_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn free_port() -> Result<u16, OrchestratorError> {
    let listener =
        TcpListener::bind("127.0.0.1:0").map_err(|source| OrchestratorError::Output {
            path: PathBuf::from("tcp/127.0.0.1:0"),
            source,
        })?;
    listener
        .local_addr()
        .map(|a| a.port())
        .map_err(|source| OrchestratorError::Output {
            path: PathBuf::from("tcp/127.0.0.1:0"),
            source,
        })
}

fn spawn(
    bin_dir: &Path,
    role: Role,
    run: &str,
    connect: &str,
    listen: &str,
    timeout: f64,
) -> Result<Child, OrchestratorError> {
    let program = bin_dir.join(role.name());
    Command::new(&program)
        .args(["--run", run, "--connect", connect, "--listen", listen])
        .args(["--timeout", &timeout.to_string()])
        .stdin(Stdio::null())
        .spawn()
        .map_err(|source| OrchestratorError::Spawn { program, source })
}

/// Runs a prepared scenario distributed over Zenoh.
pub fn run(
    prepared: &Prepared,
    participants: &Participants,
    csv: Option<&Path>,
    mut progress: impl FnMut(u64),
) -> Result<DistributedRun, OrchestratorError> {
    let scenario = &prepared.scenario;
    let gains = Gains::of(&prepared.design, scenario);
    let mut writer = csv.map(CsvWriter::create).transpose()?;

    let (args, children) = match participants {
        Participants::Remote(args) => (args.clone(), None),
        Participants::Local { bin_dir } => {
            let run = format!("local-{}-{}", std::process::id(), unique_suffix());
            let ports = (0..4).map(|_| free_port()).collect::<Result<Vec<_>, _>>()?;
            let endpoint = |p: u16| format!("tcp/127.0.0.1:{p}");
            let args = ZenohArgs {
                run: run.clone(),
                listen: vec![endpoint(ports[0])],
                timeout: 30.0,
                ..ZenohArgs::default()
            };
            let mut children = Children {
                children: Vec::new(),
            };
            for (i, role) in Role::PARTICIPANTS.iter().enumerate() {
                let child = spawn(
                    bin_dir,
                    *role,
                    &run,
                    &endpoint(ports[0]),
                    &endpoint(ports[i + 1]),
                    args.timeout,
                )?;
                children.children.push((*role, child));
            }
            (args, Some(children))
        }
    };

    let mut link = Link::open(&args, Role::Orchestrator).map_err(OrchestratorError::Runtime)?;
    let run_id = link.run_id().to_string();
    let result = drive(
        &mut link,
        &run_id,
        prepared,
        &gains,
        &args,
        &mut writer,
        &mut progress,
    );
    match result {
        Ok((summary, hosts)) => {
            // Normal end: participants leave on TERMINATE.
            let _ = link.control(pb::control::Command::Terminate, "");
            if let Some(children) = children {
                for (role, code) in children.finish(Duration::from_secs(10)) {
                    if code != Some(0) {
                        tracing::warn!("{} exited with {code:?} after the run", role.name());
                    }
                }
            }
            link.close();
            if let Some(w) = writer {
                w.finish()?;
            }
            Ok(DistributedRun {
                summary,
                hosts,
                run_id,
            })
        }
        Err(e) => {
            let _ = link.control(pb::control::Command::Terminate, &e.to_string());
            drop(children);
            link.close();
            Err(OrchestratorError::Runtime(e))
        }
    }
}

fn unique_suffix() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0)
}

type Rows<'a> = &'a mut Option<CsvWriter>;

fn drive(
    link: &mut Link,
    run: &str,
    prepared: &Prepared,
    gains: &Gains,
    args: &ZenohArgs,
    writer: Rows<'_>,
    progress: &mut impl FnMut(u64),
) -> Result<(Summary, Vec<(Role, String)>), RuntimeError> {
    let scenario = &prepared.scenario;
    let timeout = args.timeout();
    // Subscriptions first: outputs, readiness, liveliness.
    let outputs: Vec<String> = Role::PARTICIPANTS
        .iter()
        .map(|r| keys::output(run, *r))
        .collect();
    for key in &outputs {
        link.subscribe(key)?;
    }
    link.subscribe(&keys::ready_any(run))?;
    link.watch_liveliness(&keys::alive_any(run))?;
    link.watch_liveliness(&keys::subscribed_any(run))?;
    let alive: Vec<String> = Role::PARTICIPANTS
        .iter()
        .map(|r| keys::alive(run, *r))
        .collect();
    link.wait_tokens(&alive, "the participants' liveliness", timeout)?;
    link.guard(&alive);

    // Instantiate: the design is solved once, here.
    let instantiation = Instantiation {
        run_id: run.to_string(),
        scenario: scenario.clone(),
        k_min: gains.polytope.k_min,
        k_max: gains.polytope.k_max,
        controller: gains.controller,
        observer: gains.observer,
        observer_substeps: gains.observer_substeps,
    };
    let message = wire::encode(&instantiation.to_message());
    link.declare_token(&keys::subscribed(run, Role::Orchestrator))?;
    for role in Role::PARTICIPANTS {
        link.put(&keys::instantiate(run, role), message.clone())?;
    }
    let mut hosts = Vec::new();
    for role in Role::PARTICIPANTS {
        let key = keys::ready(run, role);
        let bytes = link.next(&key, &format!("{}'s Ready", role.name()))?;
        let ready: pb::Ready = wire::decode(&bytes)?;
        if ready.protocol_version != PROTOCOL_VERSION {
            return Err(RuntimeError::Version {
                role: role.name(),
                us: "orchestrator",
                theirs: ready.protocol_version,
                ours: PROTOCOL_VERSION,
            });
        }
        if !ready.error.is_empty() {
            return Err(RuntimeError::Refused {
                role: role.name(),
                reason: ready.error,
            });
        }
        hosts.push((role, ready.host));
    }

    link.control(pb::control::Command::Start, "")?;
    let mut summary = SummaryBuilder::new(scenario);
    let (n, h) = (scenario.steps(), scenario.simulation.step);
    for k in 0..=n {
        let bytes = link.next(&outputs[0], "the plant's outputs")?;
        let p: pb::PlantOutput = expect_step(
            &bytes,
            Role::Plant,
            &outputs[0],
            k,
            |m: &pb::PlantOutput| m.step,
        )?;
        let bytes = link.next(&outputs[1], "the observer's outputs")?;
        let o: pb::ObserverOutput = expect_step(
            &bytes,
            Role::Observer,
            &outputs[1],
            k,
            |m: &pb::ObserverOutput| m.step,
        )?;
        let bytes = link.next(&outputs[2], "the controller's outputs")?;
        let c: pb::ControllerOutput = expect_step(
            &bytes,
            Role::Controller,
            &outputs[2],
            k,
            |m: &pb::ControllerOutput| m.step,
        )?;
        let sample = Sample {
            step: k,
            t: k as f64 * h,
            s: p.position,
            k: p.stiffness,
            y: p.force,
            u: c.actuation,
            z: four(&p.state, "PlantOutput.state")?,
            zhat: four(&o.estimate, "ObserverOutput.estimate")?,
            w: c.integral,
        };
        summary.add(&sample);
        if let Some(w) = writer.as_mut() {
            w.write(&sample)
                .map_err(|e| RuntimeError::Zenoh(e.to_string()))?;
        }
        if k % 1024 == 0 {
            progress(k);
        }
    }
    Ok((summary.finish(), hosts))
}

fn four(v: &[f64], what: &'static str) -> Result<[f64; 4], RuntimeError> {
    v.try_into().map_err(|_| {
        RuntimeError::Wire(wire::WireError::Invalid {
            message: what,
            reason: format!("{} values, expected 4", v.len()),
        })
    })
}
