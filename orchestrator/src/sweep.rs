//! `orchestrator sweep`: a parameter grid (train speed × observer γ) run concurrently against
//! one set of participant services. Each row is a complete distributed run with its own run id
//! and its own design, so it equals the single run of that scenario at that speed. A lumped
//! scenario keeps its times (duration, window) and gets the grid point's constant speed in
//! place of any profile; a finite-element scenario of constant speed keeps its stretch of line
//! instead (its start, EN 50318's evaluated spans and its end, [`crate::compare::at_speed`]).

use std::path::Path;
use std::sync::{Arc, Mutex};

use protocol::Scenario;
use runtime::ZenohArgs;
use serde::Serialize;

use crate::plan::Watched;

use crate::distributed::{self, unique_suffix, Participants, SweepSessions};
use crate::summary::Summary;
use crate::{OrchestratorError, Prepared};

#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub speed_kmh: f64,
    pub gamma: f64,
    pub summary: Summary,
    pub steps_per_s: f64,
}

/// One result slot per grid point, filled by the worker that ran it.
type Slots = Arc<Mutex<Vec<Option<Result<SweepRow, OrchestratorError>>>>>;

pub fn parse_grid(text: &str, what: &str) -> Result<Vec<f64>, String> {
    let bad = |m: &str| format!("--{what} `{text}`: {m}");
    if let Some((range, step)) = text
        .rsplit_once(':')
        .filter(|_| text.matches(':').count() == 2)
    {
        let (a, b) = range
            .split_once(':')
            .ok_or_else(|| bad("expected a:b:step"))?;
        let (a, b, step): (f64, f64, f64) = (
            a.trim().parse().map_err(|_| bad("start is not a number"))?,
            b.trim().parse().map_err(|_| bad("end is not a number"))?,
            step.trim()
                .parse()
                .map_err(|_| bad("step is not a number"))?,
        );
        if !(step > 0.0 && b >= a) || (b - a) / step > 10_000.0 {
            return Err(bad("need step > 0, end >= start, at most 10 000 values"));
        }
        let n = ((b - a) / step + 1e-9).floor() as usize;
        return Ok((0..=n).map(|i| a + i as f64 * step).collect());
    }
    text.split(',')
        .map(|v| v.trim().parse().map_err(|_| bad("not a number")))
        .collect()
}

/// The scenario of one grid point: `base` (read from `path`) at `speed` km/h with observer
/// `gamma`.
pub fn grid_scenario(
    base: &Scenario,
    path: &Path,
    speed: f64,
    gamma: f64,
) -> Result<Scenario, OrchestratorError> {
    let fe = crate::fidelity(path, base)?.line().is_some();
    let mut s = if fe && base.constant_speed_mps().is_some() {
        // Over the same stretch of line: the FE line's start and evaluated spans.
        crate::compare::at_speed(base, path, speed)?
    } else {
        // A speed profile is replaced by the grid point's constant speed.
        let mut s = base.clone();
        s.train.speed_kmh = Some(speed);
        s.train.speed_profile = None;
        s.train.speed_points = None;
        s
    };
    s.observer.gamma = gamma;
    s.validate(path)?;
    Ok(s)
}

/// Runs every combination, at most `jobs` at a time, against services reachable through `args`.
pub fn run(
    path: &Path,
    base: &Scenario,
    speeds: &[f64],
    gammas: &[f64],
    jobs: usize,
    args: &ZenohArgs,
) -> Result<Vec<SweepRow>, OrchestratorError> {
    let cases = cases(path, base, speeds, gammas)?;
    run_cases(&cases, jobs, args).into_iter().collect()
}

/// The grid's scenarios (`base`, read from `path`), in speed-major order, each with its own
/// design: the base scenario's own design is not needed.
pub fn cases(
    path: &Path,
    base: &Scenario,
    speeds: &[f64],
    gammas: &[f64],
) -> Result<Vec<Prepared>, OrchestratorError> {
    let mut cases = Vec::new();
    for &speed in speeds {
        for &gamma in gammas {
            let s = grid_scenario(base, path, speed, gamma)?;
            let design = design::design(&s).map_err(|source| OrchestratorError::Design {
                scenario: path.to_path_buf(),
                source: Box::new(source),
            })?;
            cases.push(Prepared::solved(path, s, design));
        }
    }
    Ok(cases)
}

/// Runs `cases`, at most `jobs` at a time, against the services (each with a run id of its
/// own); one outcome per case, in order.
pub fn run_cases(
    cases: &[Prepared],
    jobs: usize,
    args: &ZenohArgs,
) -> Vec<Result<SweepRow, OrchestratorError>> {
    run_cases_watched(cases, jobs, args, &Watched::default())
}

/// [`run_cases`], counting the cases finished into `watched` and stopping when it asks.
pub fn run_cases_watched(
    cases: &[Prepared],
    jobs: usize,
    args: &ZenohArgs,
    watched: &Watched,
) -> Vec<Result<SweepRow, OrchestratorError>> {
    // One session for every run of the sweep: a run of its own session pays for opening it,
    // for the services' gossip to find it before its Instantiate gets through, and for closing
    // it, next to runs of a few hundred ms (docs/decisions/010-zenoh-runtime-threads.md).
    let shared = ZenohArgs {
        open_before_scouted: true,
        ..runtime::run_args(args, "sweep", &[])
    };
    let session = match runtime::open_session(&shared) {
        Ok(session) => session,
        Err(e) => {
            let message = e.to_string();
            return cases
                .iter()
                .map(|_| {
                    Err(OrchestratorError::Runtime(runtime::RuntimeError::Session {
                        message: message.clone(),
                    }))
                })
                .collect();
        }
    };
    // Each job's runs meet at a rendezvous of their own if every service can host them there.
    let rendezvous = takes_rendezvous(args)
        && runtime::service::services_take_rendezvous(&session, SERVICES_WAIT);
    let queue = Arc::new(Mutex::new((0..cases.len()).collect::<Vec<_>>()));
    let results: Slots = Arc::new(Mutex::new((0..cases.len()).map(|_| None).collect()));
    let stamp = unique_suffix();
    std::thread::scope(|scope| {
        for slot in 0..jobs.clamp(1, cases.len().max(1)) {
            let (queue, results, cases, session) =
                (queue.clone(), results.clone(), &cases, &session);
            scope.spawn(move || {
                let job = rendezvous.then(|| job_rendezvous(args)).flatten();
                let sessions = SweepSessions {
                    services: session.clone(),
                    rendezvous: job.as_ref().map(|(s, _)| s.clone()),
                };
                let endpoints = job.as_ref().map(|(_, e)| e.clone()).unwrap_or_default();
                while let Some(i) = queue.lock().ok().and_then(|mut q| q.pop()) {
                    if watched.stop.requested() {
                        break;
                    }
                    let case = &cases[i];
                    let run = format!("sweep-{stamp}-{i}");
                    // The run's link is on the sweep's sessions, so nothing here opens one.
                    let a = ZenohArgs {
                        // This job's runs share a CPU on each service host (`runtime::affinity`).
                        loop_slot: u32::try_from(slot).ok(),
                        rendezvous: endpoints.clone(),
                        ..runtime::run_args(args, &run, &[])
                    };
                    let (speed_kmh, gamma) = (
                        case.scenario.constant_speed_mps().map_or(0.0, |v| v * 3.6),
                        case.scenario.observer.gamma,
                    );
                    let participants = Participants::Services(a, Some(sessions.clone()));
                    let plan = crate::plan::Plan {
                        stop: Some(watched.stop.clone()),
                        ..crate::plan::Plan::default()
                    };
                    let outcome =
                        distributed::run_planned(case, &participants, &plan, None, None, |_| {})
                            .map(|r| SweepRow {
                                speed_kmh,
                                gamma,
                                summary: r.summary,
                                steps_per_s: case.scenario.steps() as f64 / r.stepping_seconds,
                            })
                            .map_err(|source| OrchestratorError::SweepPoint {
                                speed_kmh,
                                gamma,
                                run,
                                source: Box::new(source),
                            });
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(outcome);
                    }
                    watched.finish_one();
                }
                if let Some((job, _)) = job {
                    runtime::close_session(job);
                }
            });
        }
    });
    runtime::close_session(session);
    let results = Arc::try_unwrap(results)
        .ok()
        .and_then(|m| m.into_inner().ok())
        .unwrap_or_default();
    results
        .into_iter()
        .zip(cases)
        .map(|(r, case)| {
            r.unwrap_or_else(|| {
                if watched.stop.requested() {
                    return Err(OrchestratorError::Interrupted { step: 0 });
                }
                Err(OrchestratorError::Csv {
                    path: case.path.clone(),
                    line: 0,
                    message: "a sweep case did not run".into(),
                })
            })
        })
        .collect()
}

/// How long a sweep waits for a service of each role to tell whether they take a rendezvous.
const SERVICES_WAIT: std::time::Duration = std::time::Duration::from_secs(3);

/// Whether the sweep's own settings allow a rendezvous: a plain peer, as the services that
/// take one, with the services' hub to listen towards.
fn takes_rendezvous(args: &ZenohArgs) -> bool {
    runtime::service::takes_rendezvous(args) && !args.connect.is_empty()
}

/// A session of one job's runs only, and where it listens. In peer mode every session that
/// gossip names is dialled, so without it each hosted participant joins the full mesh of the
/// services, the sweep's session and every run's participants, and each new session's links
/// cut into the runs stepping on the other CPUs (docs/decisions/010-zenoh-runtime-threads.md).
/// At the rendezvous a run's three participants meet each other and their orchestrator, as a
/// spawned run's do. None if no address towards the services' hub is found or the session
/// cannot open: the job's runs then go over the sweep's session.
fn job_rendezvous(args: &ZenohArgs) -> Option<(runtime::Session, Vec<String>)> {
    let ip = args.connect.iter().find_map(|e| local_ip_towards(e))?;
    let port = std::net::TcpListener::bind((ip, 0))
        .and_then(|l| l.local_addr())
        .ok()?
        .port();
    let endpoint = format!("tcp/{}", std::net::SocketAddr::new(ip, port));
    let job = ZenohArgs {
        run: "sweep-job".into(),
        listen: vec![endpoint.clone()],
        connect: Vec::new(),
        ..args.clone()
    };
    match runtime::open_session(&job) {
        Ok(session) => Some((session, vec![endpoint])),
        Err(e) => {
            tracing::debug!("no rendezvous at {endpoint}: {e}");
            None
        }
    }
}

/// The local address from which this host reaches a Zenoh endpoint (`tcp/HOST:PORT`): the
/// loopback address for a loopback endpoint, else the source address the routing table picks
/// (a UDP socket's connect sends nothing).
fn local_ip_towards(endpoint: &str) -> Option<std::net::IpAddr> {
    use std::net::{ToSocketAddrs, UdpSocket};
    let address = endpoint.strip_prefix("tcp/")?;
    let address = address.split(['?', '#']).next()?;
    let target = address.to_socket_addrs().ok()?.next()?;
    if target.ip().is_loopback() {
        return Some(target.ip());
    }
    let unspecified: std::net::SocketAddr = if target.is_ipv4() {
        ([0, 0, 0, 0], 0).into()
    } else {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    };
    let socket = UdpSocket::bind(unspecified).ok()?;
    socket.connect(target).ok()?;
    socket.local_addr().ok().map(|a| a.ip())
}

/// The sweep as a table.
pub fn table(rows: &[SweepRow]) -> String {
    let mut s = format!(
        "{:>9} {:>7} {:>10} {:>9} {:>10} {:>10} {:>7} {:>9}\n",
        "speed", "gamma", "Fm (N)", "sigma", "max (N)", "min (N)", "loss %", "steps/s"
    );
    for r in rows {
        let m = &r.summary;
        s.push_str(&format!(
            "{:>9.1} {:>7.2} {:>10.4} {:>9.4} {:>10.4} {:>10.4} {:>7.2} {:>9.0}\n",
            r.speed_kmh,
            r.gamma,
            m.mean,
            m.std,
            m.max,
            m.min,
            m.contact_loss_percent,
            r.steps_per_s
        ));
    }
    s
}
