//! Participant runtime over Zenoh, shared by the plant, observer, controller and orchestrator.
//!
//! A [`Link`] is one Zenoh session bound to a run id and a role. Everything it receives (step
//! outputs, control, instantiation, liveliness) lands in one channel that the owner drains with
//! blocking receives, so a participant's step loop is a straight sequence of "wait for the input
//! of step k, compute, publish". The step itself travels in the data: the orchestrator is not on
//! the critical path of a step.
//!
//! Handshake: a participant declares `pac/<run>/alive/<role>`; the orchestrator sees all three,
//! sends each its `Instantiate`; the participant checks the protocol version, builds its unit,
//! declares its step subscriptions and the token `pac/<run>/subscribed/<role>`, waits until every
//! consumer of its outputs has declared theirs (so no step message can be lost to a subscription
//! still in flight), then answers `Ready`. `Control::START` begins the run.

mod args;
pub mod process;
pub mod ring;
pub mod service;
#[cfg(test)]
mod tests;

pub use args::{default_listen, ZenohArgs};
pub use process::{configure_process, exit_code, finish};
pub use service::{run_args, serve};

use std::collections::{HashMap, HashSet, VecDeque};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use protocol::wire::{self, keys, pb, Instantiation, Role};
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// Errors of the participant runtime.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{}: invalid Zenoh configuration: {message}", path.display())]
    Config { path: PathBuf, message: String },
    #[error("timed out after {seconds} s waiting for {what}")]
    Timeout { what: String, seconds: f64 },
    #[error("{role} speaks protocol version {theirs}, this {us} speaks {ours}: refused")]
    Version {
        role: &'static str,
        us: &'static str,
        theirs: u32,
        ours: u32,
    },
    #[error("{role} refused to run: {reason}")]
    Refused { role: &'static str, reason: String },
    #[error("run terminated by the orchestrator: {reason}")]
    Terminated { reason: String },
    #[error("{role} failed at step {step}: {message}")]
    Failure {
        role: &'static str,
        step: u64,
        message: String,
    },
    #[error("{role} left the run")]
    Lost { role: &'static str },
    #[error("wire: {0}")]
    Wire(#[from] wire::WireError),
    #[error(transparent)]
    Step(#[from] protocol::StepError),
    #[error("{role} sent step {got} on {key}, expected step {expected}")]
    OutOfOrder {
        role: &'static str,
        key: String,
        expected: u64,
        got: u64,
    },
}

fn zerr(e: impl std::fmt::Display) -> RuntimeError {
    RuntimeError::Zenoh(e.to_string())
}

/// A bulk subscription's unfinished batch and its sample count.
type BulkBuffer = std::sync::Arc<std::sync::Mutex<(Vec<(String, Vec<u8>)>, u64)>>;

/// What the session's callbacks hand to the owner.
enum Incoming {
    Data {
        key: String,
        payload: Vec<u8>,
    },
    Liveliness {
        key: String,
        alive: bool,
    },
    /// Data delivered in bulk (see [`Link::subscribe_bulk`]).
    Batch(Vec<(String, Vec<u8>)>),
}

/// A Zenoh session bound to a run and a role.
pub struct Link {
    session: Session,
    run: String,
    role: Role,
    timeout: Duration,
    version: u32,
    /// Fault injection: the step at which this process kills itself.
    kill_at: Option<u64>,
    tx: mpsc::Sender<Incoming>,
    rx: mpsc::Receiver<Incoming>,
    pending: HashMap<String, VecDeque<Vec<u8>>>,
    live: HashSet<String>,
    guarded: HashSet<String>,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    /// The partial batches of bulk subscriptions (see [`Link::flush_bulk`]).
    bulk: Vec<BulkBuffer>,
    liveliness_subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    tokens: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Link {
    /// Opens the session and subscribes to the run's control and failure keys.
    pub fn open(args: &ZenohArgs, role: Role) -> Result<Link, RuntimeError> {
        let session = zenoh::open(args.config()?).wait().map_err(zerr)?;
        let (tx, rx) = mpsc::channel();
        let mut link = Link {
            session,
            run: args.run.clone(),
            role,
            timeout: args.timeout(),
            version: args.protocol_version,
            kill_at: args.kill_self_at_step,
            tx,
            rx,
            pending: HashMap::new(),
            live: HashSet::new(),
            guarded: HashSet::new(),
            subscribers: Vec::new(),
            bulk: Vec::new(),
            liveliness_subscribers: Vec::new(),
            tokens: Vec::new(),
        };
        let run = link.run.clone();
        link.subscribe(&keys::control(&run))?;
        link.subscribe(&keys::failure_any(&run))?;
        Ok(link)
    }

    pub fn run_id(&self) -> &str {
        &self.run
    }

    pub fn role(&self) -> Role {
        self.role
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Subscribes to a key expression; its samples land in the link's inbox.
    pub fn subscribe(&mut self, key: &str) -> Result<(), RuntimeError> {
        let tx = self.tx.clone();
        let sub = self
            .session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                let _ = tx.send(Incoming::Data {
                    key: sample.key_expr().as_str().to_string(),
                    payload: sample.payload().to_bytes().into_owned(),
                });
            })
            .wait()
            .map_err(zerr)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Subscribes to keys whose samples are handed over in batches of `every` (and the rest once
    /// `total` samples have arrived): for a listener off the critical path, such as the
    /// orchestrator, this saves a thread wake-up per message while the participants step.
    pub fn subscribe_bulk(
        &mut self,
        keys: &[String],
        every: usize,
        total: u64,
    ) -> Result<(), RuntimeError> {
        let shared: BulkBuffer = std::sync::Arc::new(std::sync::Mutex::new((Vec::new(), 0u64)));
        self.bulk.push(shared.clone());
        for key in keys {
            let (tx, shared) = (self.tx.clone(), shared.clone());
            let sub = self
                .session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let Ok(mut guard) = shared.lock() else { return };
                    let (batch, count) = &mut *guard;
                    batch.push((
                        sample.key_expr().as_str().to_string(),
                        sample.payload().to_bytes().into_owned(),
                    ));
                    *count += 1;
                    if batch.len() >= every || *count >= total {
                        let _ = tx.send(Incoming::Batch(std::mem::take(batch)));
                    }
                })
                .wait()
                .map_err(zerr)?;
            self.subscribers.push(sub);
        }
        Ok(())
    }

    /// Moves what bulk subscriptions hold in unfinished batches into the buffers: when a run
    /// fails, the orchestrator still gets every message that reached it.
    /// Waits up to `grace` for messages still in flight (the survivors' last outputs), then
    /// flushes; see [`Link::flush_bulk`].
    pub fn drain_for(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.rx.recv_timeout(left) {
                Ok(Incoming::Data { key, payload }) => {
                    self.pending.entry(key).or_default().push_back(payload)
                }
                Ok(Incoming::Batch(items)) => {
                    for (key, payload) in items {
                        self.pending.entry(key).or_default().push_back(payload);
                    }
                }
                Ok(Incoming::Liveliness { .. }) => {}
                Err(_) => break,
            }
        }
        self.flush_bulk();
    }

    pub fn flush_bulk(&mut self) {
        while let Ok(item) = self.rx.try_recv() {
            // Failures and losses were already reported; only the data matters now.
            if let Incoming::Data { key, payload } = item {
                self.pending.entry(key).or_default().push_back(payload);
            } else if let Incoming::Batch(items) = item {
                for (key, payload) in items {
                    self.pending.entry(key).or_default().push_back(payload);
                }
            }
        }
        for shared in &self.bulk {
            if let Ok(mut guard) = shared.lock() {
                for (key, payload) in std::mem::take(&mut guard.0) {
                    self.pending.entry(key).or_default().push_back(payload);
                }
            }
        }
    }

    /// Takes a buffered message on `key` without receiving anything new.
    pub fn take_pending(&mut self, key: &str) -> Option<Vec<u8>> {
        self.pending.get_mut(key).and_then(VecDeque::pop_front)
    }

    /// Follows the liveliness tokens under a key expression (including those already present).
    pub fn watch_liveliness(&mut self, key: &str) -> Result<(), RuntimeError> {
        let tx = self.tx.clone();
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(key.to_string())
            .history(true)
            .callback(move |sample| {
                let _ = tx.send(Incoming::Liveliness {
                    key: sample.key_expr().as_str().to_string(),
                    alive: sample.kind() == SampleKind::Put,
                });
            })
            .wait()
            .map_err(zerr)?;
        self.liveliness_subscribers.push(sub);
        Ok(())
    }

    /// Declares a liveliness token held as long as the link lives.
    pub fn declare_token(&mut self, key: &str) -> Result<(), RuntimeError> {
        let token = self
            .session
            .liveliness()
            .declare_token(key.to_string())
            .wait()
            .map_err(zerr)?;
        self.tokens.push(token);
        Ok(())
    }

    /// Publishes bytes on a key: reliable, blocking on congestion, express (no batching delay).
    /// Plain session puts, not declared publishers: a declared publisher maps its key to an id
    /// on one transport, and while gossiping peers replace a duplicate transport that mapping
    /// can be missing on the surviving one ("unknown expr_id") and the message is dropped.
    pub fn put(&mut self, key: &str, payload: Vec<u8>) -> Result<(), RuntimeError> {
        self.session
            .put(key.to_string(), payload)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(zerr)
    }

    /// Moves one incoming item into the buffers; control and failures become errors.
    fn absorb(&mut self, item: Incoming) -> Result<(), RuntimeError> {
        match item {
            Incoming::Liveliness { key, alive } => {
                if alive {
                    self.live.insert(key);
                } else {
                    self.live.remove(&key);
                    if self.guarded.contains(&key) {
                        return Err(RuntimeError::Lost {
                            role: keys::role_in(&key).map_or("a participant", Role::name),
                        });
                    }
                }
            }
            Incoming::Batch(items) => {
                for (key, payload) in items {
                    self.absorb(Incoming::Data { key, payload })?;
                }
            }
            Incoming::Data { key, payload } => {
                if key == keys::control(&self.run) {
                    let c: pb::Control = wire::decode(&payload)?;
                    if c.command() == pb::control::Command::Terminate {
                        return Err(RuntimeError::Terminated { reason: c.reason });
                    }
                }
                if key.ends_with("/failure") {
                    let f: pb::Failure = wire::decode(&payload)?;
                    return Err(RuntimeError::Failure {
                        role: f.role().name(),
                        step: f.step,
                        message: f.message,
                    });
                }
                self.pending.entry(key).or_default().push_back(payload);
            }
        }
        Ok(())
    }

    /// Blocks until `ready(self)` holds, absorbing incoming items; `what` names the wait.
    fn wait_until(
        &mut self,
        what: &str,
        timeout: Duration,
        mut ready: impl FnMut(&mut Link) -> Result<bool, RuntimeError>,
    ) -> Result<(), RuntimeError> {
        let deadline = Instant::now() + timeout;
        loop {
            if ready(self)? {
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(RuntimeError::Timeout {
                    what: what.to_string(),
                    seconds: timeout.as_secs_f64(),
                });
            }
            match self.rx.recv_timeout(deadline - now) {
                Ok(item) => self.absorb(item)?,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(RuntimeError::Zenoh("session closed".into()))
                }
            }
        }
    }

    /// Takes the next message buffered on `key`, waiting for it.
    pub fn next(&mut self, key: &str, what: &str) -> Result<Vec<u8>, RuntimeError> {
        let timeout = self.timeout;
        let mut out = None;
        self.wait_until(what, timeout, |link| {
            out = link.pending.get_mut(key).and_then(VecDeque::pop_front);
            Ok(out.is_some())
        })?;
        out.ok_or_else(|| RuntimeError::Zenoh(format!("no message on {key}")))
    }

    /// Takes the next message on `key` if one has already arrived (absorbing what is queued).
    pub fn try_next(&mut self, key: &str) -> Result<Option<Vec<u8>>, RuntimeError> {
        while let Ok(item) = self.rx.try_recv() {
            self.absorb(item)?;
        }
        Ok(self.pending.get_mut(key).and_then(VecDeque::pop_front))
    }

    /// Waits for the next message on `key` for up to `timeout`; None on timeout.
    pub fn next_within(
        &mut self,
        key: &str,
        timeout: Duration,
    ) -> Result<Option<Vec<u8>>, RuntimeError> {
        let mut out = None;
        match self.wait_until(key, timeout, |link| {
            out = link.pending.get_mut(key).and_then(VecDeque::pop_front);
            Ok(out.is_some())
        }) {
            Ok(()) => Ok(out),
            Err(RuntimeError::Timeout { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Waits up to `timeout` until a message is buffered on any of `keys` (not taking it);
    /// returns whether one is.
    pub fn wait_any(&mut self, keys: &[String], timeout: Duration) -> Result<bool, RuntimeError> {
        let has = |link: &Link| {
            keys.iter()
                .any(|k| link.pending.get(k).is_some_and(|q| !q.is_empty()))
        };
        match self.wait_until("messages", timeout, |link| Ok(has(link))) {
            Ok(()) => Ok(true),
            Err(RuntimeError::Timeout { .. }) => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// Waits until liveliness tokens `keys` are all present.
    pub fn wait_tokens(
        &mut self,
        tokens: &[String],
        what: &str,
        timeout: Duration,
    ) -> Result<(), RuntimeError> {
        let result = self.wait_until(what, timeout, |link| {
            Ok(tokens.iter().all(|k| link.live.contains(k)))
        });
        if let Err(RuntimeError::Timeout { seconds, .. }) = result {
            let missing: Vec<String> = tokens
                .iter()
                .filter(|k| !self.live.contains(*k))
                .map(|k| keys::role_in(k).map_or(k.clone(), |r| r.name().to_string()))
                .collect();
            return Err(RuntimeError::Timeout {
                what: format!("{what}; missing: {}", missing.join(", ")),
                seconds,
            });
        }
        result
    }

    /// From now on, the disappearance of any of these tokens aborts the current wait.
    pub fn guard(&mut self, keys: &[String]) {
        self.guarded.extend(keys.iter().cloned());
    }

    /// A handle that other threads use to report a local failure into this link's waits
    /// (e.g. a child process that exited).
    pub fn failure_reporter(&self, role: Role) -> FailureReporter {
        FailureReporter {
            tx: self.tx.clone(),
            key: keys::failure(&self.run, role),
            role,
        }
    }

    /// Called by a participant as it starts step k: the fault-injection point of the tests
    /// (`--kill-self-at-step`), a no-op otherwise.
    pub fn step_reached(&self, k: u64) {
        if self.kill_at == Some(k) {
            // SAFETY: raise(3) on this process; SIGKILL cannot be caught, so nothing after
            // this runs: exactly the crash the others must survive.
            unsafe {
                libc::raise(libc::SIGKILL);
            }
        }
    }

    /// Waits until some subscriber matches `key` (a viewer or tool that wants the data).
    pub fn wait_subscriber(&self, key: &str, timeout: Duration) -> Result<(), RuntimeError> {
        let publisher = self
            .session
            .declare_publisher(key.to_string())
            .wait()
            .map_err(zerr)?;
        let listener = publisher.matching_listener().wait().map_err(zerr)?;
        if publisher.matching_status().wait().map_err(zerr)?.matching() {
            return Ok(());
        }
        let deadline = Instant::now() + timeout;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match listener.recv_timeout(left) {
                Ok(Some(status)) if status.matching() => return Ok(()),
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => break,
            }
        }
        Err(RuntimeError::Timeout {
            what: format!("a subscriber of {key}"),
            seconds: timeout.as_secs_f64(),
        })
    }

    /// Whether a liveliness token is currently present.
    pub fn is_live(&self, key: &str) -> bool {
        self.live.contains(key)
    }

    // ---- participant side ----

    /// Announces a participant: its liveliness token and the instantiation subscription.
    pub fn announce(&mut self) -> Result<(), RuntimeError> {
        let run = self.run.clone();
        self.subscribe(&keys::instantiate(&run, self.role))?;
        self.watch_liveliness(&keys::subscribed_any(&run))?;
        self.declare_token(&keys::alive(&run, self.role))
    }

    /// Waits for the instantiation; a wrong protocol version is answered and refused.
    pub fn instantiation(&mut self) -> Result<Instantiation, RuntimeError> {
        let key = keys::instantiate(&self.run, self.role);
        let bytes = self.next(&key, "the orchestrator's instantiation")?;
        let message: pb::Instantiate = wire::decode(&bytes)?;
        if message.protocol_version != self.version {
            let error = format!(
                "{} speaks protocol version {}, the orchestrator {}",
                self.role.name(),
                self.version,
                message.protocol_version
            );
            self.send_ready(&error)?;
            return Err(RuntimeError::Version {
                role: "orchestrator",
                us: self.role.name(),
                theirs: message.protocol_version,
                ours: self.version,
            });
        }
        match Instantiation::from_message(&message) {
            Ok(i) => Ok(i),
            Err(e) => {
                self.send_ready(&e.to_string())?;
                Err(e.into())
            }
        }
    }

    /// Declares this role's step subscriptions as done and waits until every consumer of its
    /// outputs has done the same, then answers Ready.
    pub fn ready(&mut self, consumers: &[Role]) -> Result<(), RuntimeError> {
        let run = self.run.clone();
        self.declare_token(&keys::subscribed(&run, self.role))?;
        let wanted: Vec<String> = consumers
            .iter()
            .map(|r| keys::subscribed(&run, *r))
            .collect();
        let timeout = self.timeout;
        self.wait_tokens(
            &wanted,
            "the consumers of this participant's outputs",
            timeout,
        )?;
        // From here on a vanished orchestrator (killed, machine gone) ends the run at once
        // instead of at the next timeout.
        self.guard(&[keys::subscribed(&run, Role::Orchestrator)]);
        self.send_ready("")
    }

    fn send_ready(&mut self, error: &str) -> Result<(), RuntimeError> {
        let ready = pb::Ready {
            role: self.role as i32,
            protocol_version: self.version,
            host: host_name(),
            error: error.to_string(),
        };
        let key = keys::ready(&self.run, self.role);
        self.put(&key, wire::encode(&ready))
    }

    /// Waits for Control::START. A repeated Instantiate means the orchestrator missed our
    /// Ready: answer it again.
    pub fn wait_start(&mut self) -> Result<(), RuntimeError> {
        let control = keys::control(&self.run);
        let instantiate = keys::instantiate(&self.run, self.role);
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if !self.wait_any(&[control.clone(), instantiate.clone()], left)? {
                return Err(RuntimeError::Timeout {
                    what: "the orchestrator's start".into(),
                    seconds: self.timeout.as_secs_f64(),
                });
            }
            if let Some(bytes) = self.try_next(&control)? {
                let c: pb::Control = wire::decode(&bytes)?;
                if c.command() == pb::control::Command::Start {
                    return Ok(());
                }
            }
            if self.try_next(&instantiate)?.is_some() {
                self.send_ready("")?;
            }
        }
    }

    /// Waits for Control::TERMINATE (the normal end of a run).
    pub fn wait_terminate(&mut self) -> Result<(), RuntimeError> {
        let key = keys::control(&self.run);
        loop {
            match self.next(&key, "the orchestrator's terminate") {
                Err(RuntimeError::Terminated { .. }) => return Ok(()),
                // All steps are done; an orchestrator that closed before its Terminate arrived
                // ended the run all the same.
                Err(RuntimeError::Lost {
                    role: "orchestrator",
                }) => return Ok(()),
                Err(e) => return Err(e),
                Ok(_) => {}
            }
        }
    }

    /// Tells everybody this participant failed at a step.
    pub fn report_failure(&mut self, step: u64, message: &str) {
        let f = pb::Failure {
            role: self.role as i32,
            step,
            message: message.to_string(),
        };
        let key = keys::failure(&self.run, self.role);
        if let Err(e) = self.put(&key, wire::encode(&f)) {
            tracing::warn!("could not report the failure: {e}");
        }
    }

    // ---- orchestrator side ----

    /// Sends a control command to the run.
    pub fn control(
        &mut self,
        command: pb::control::Command,
        reason: &str,
    ) -> Result<(), RuntimeError> {
        let c = pb::Control {
            command: command as i32,
            reason: reason.to_string(),
        };
        let key = keys::control(&self.run);
        self.put(&key, wire::encode(&c))
    }

    /// Closes the session (tokens and declarations go with it).
    pub fn close(self) {
        let Link { session, .. } = self;
        let _ = session.close().wait();
    }
}

/// Reports a failure of `role` into a link's inbox from another thread.
#[derive(Clone)]
pub struct FailureReporter {
    tx: mpsc::Sender<Incoming>,
    key: String,
    role: Role,
}

impl FailureReporter {
    pub fn report(&self, step: u64, message: &str) {
        let f = pb::Failure {
            role: self.role as i32,
            step,
            message: message.to_string(),
        };
        let _ = self.tx.send(Incoming::Data {
            key: self.key.clone(),
            payload: wire::encode(&f),
        });
    }
}

/// This machine's host name (for the Ready message and recordings).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_else(|_| "unknown".to_string())
}

/// Decodes a step message and checks that it is the expected step.
pub fn expect_step<M: prost::Message + Default>(
    bytes: &[u8],
    role: Role,
    key: &str,
    expected: u64,
    step_of: impl Fn(&M) -> u64,
) -> Result<M, RuntimeError> {
    let m: M = wire::decode(bytes)?;
    let got = step_of(&m);
    if got != expected {
        return Err(RuntimeError::OutOfOrder {
            role: role.name(),
            key: key.to_string(),
            expected,
            got,
        });
    }
    Ok(m)
}
