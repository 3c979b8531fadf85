//! [`Link`]: one Zenoh session bound to a run id and a role, and the inbox its callbacks fill.
//! Its handshake, liveliness, copies, relays and envelopes extend it in their own modules.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::atomic::AtomicU64;
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use protocol::wire::{self, keys, pb, Rejection, Role};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::error::zerr;
use crate::{copies, relay, tags, RuntimeError, Session, ZenohArgs};

/// How much longer than the orchestrator a participant waits for a step's input.
pub const PARTICIPANT_TIMEOUT_MARGIN: Duration = Duration::from_secs(2);

/// Counts of dropped messages, by [`Rejection`] (shared with the session's callbacks).
pub type RejectCounts = Arc<[AtomicU64; Rejection::COUNT]>;

/// What the session's callbacks hand to the owner.
pub(crate) enum Incoming {
    Data {
        key: String,
        payload: Vec<u8>,
        /// The session an Instantiate is addressed to, when that is another one.
        elsewhere: Option<String>,
    },
    Liveliness {
        key: String,
        alive: bool,
    },
    /// Data delivered in bulk: the orchestrator's copies split back into step messages
    /// ([`Link::subscribe_copies`]).
    Batch(Vec<(String, Vec<u8>)>),
    /// The items of a step bundle ([`relay`]): key, message, producer's envelope (secured
    /// runs; empty otherwise).
    Relayed(Vec<(String, Vec<u8>, Vec<u8>)>),
}

/// Opens a Zenoh router (see [`crate::router_config`]); it routes for its clients while the returned
/// session is open.
pub fn open_router(config: zenoh::Config) -> Result<Session, RuntimeError> {
    zenoh::open(config).wait().map_err(zerr)
}

/// A Zenoh session bound to a run and a role.
pub struct Link {
    pub(crate) session: Session,
    /// Whether closing the link closes the session ([`Link::on_session`]: not).
    pub(crate) owns_session: bool,
    /// The services' session, when the run goes over a session that only its own
    /// participants join ([`Link::reach_services_on`]): unaddressed Instantiates also go
    /// there, and the services' tokens are watched there.
    pub(crate) services: Option<Session>,
    pub(crate) run: String,
    pub(crate) role: Role,
    pub(crate) timeout: Duration,
    /// The timeout of each wait once stepping (see [`Link::start_stepping`]).
    pub(crate) step_timeout: Duration,
    pub(crate) stepping: bool,
    pub(crate) version: u32,
    /// This session's Zenoh id.
    pub(crate) id: String,
    /// `envelope(run, "")`: the attachment of this run's messages.
    pub(crate) envelope: Vec<u8>,
    /// The same bytes as Zenoh holds them: cloning shares them, so a put allocates nothing more.
    pub(crate) attachment: zenoh::bytes::ZBytes,
    pub(crate) rejected: RejectCounts,
    /// A secured run's pair keys: every put is tagged, every message received checked.
    pub(crate) keys: Option<Arc<tags::MessageKeys>>,
    /// Fault injection: the step at which this process kills itself, or stalls (s).
    pub(crate) kill_at: Option<u64>,
    pub(crate) stall_at: Option<(u64, f64)>,
    pub(crate) tx: mpsc::Sender<Incoming>,
    pub(crate) rx: mpsc::Receiver<Incoming>,
    pub(crate) pending: HashMap<String, VecDeque<Vec<u8>>>,
    pub(crate) live: HashSet<String>,
    /// Liveliness tokens in order of arrival (the first claim of a role wins).
    pub(crate) live_order: Vec<String>,
    /// Tokens that appeared since the last [`Link::take_fresh_tokens`].
    pub(crate) fresh: Vec<String>,
    pub(crate) guarded: HashSet<String>,
    pub(crate) subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    /// A participant's copies of its outputs for the orchestrator ([`copies`]).
    pub(crate) copies: Option<copies::Copies>,
    /// Rejections of the step traffic this participant receives or audits (reported in its
    /// copies: the orchestrator does not see that traffic).
    pub(crate) audited: RejectCounts,
    /// The producers' envelopes of relayed messages still in `pending` (secured runs), and
    /// the last step message taken of each producer (what a forwarder forwards).
    pub(crate) envelopes: HashMap<String, VecDeque<Vec<u8>>>,
    pub(crate) held: HashMap<Role, relay::Held>,
    pub(crate) liveliness_subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    pub(crate) tokens: Vec<zenoh::liveliness::LivelinessToken>,
}

/// Opens a session of these settings on its own, for [`Link::on_session`] (several runs of one
/// process over one session: a sweep's orchestrator).
pub fn open_session(args: &ZenohArgs) -> Result<Session, RuntimeError> {
    zenoh::open(args.config()?).wait().map_err(zerr)
}

/// Closes a session of [`open_session`].
pub fn close_session(session: Session) {
    let _ = session.close().wait();
}

impl Link {
    /// Opens the session and subscribes to the run's control and failure keys.
    pub fn open(args: &ZenohArgs, role: Role) -> Result<Link, RuntimeError> {
        let session = open_session(args)?;
        Link::bind(session, true, args, role)
    }

    /// A link of run `args.run` over a session opened elsewhere ([`open_session`]): closing
    /// the link undeclares what it declared and leaves the session open. A run then costs no
    /// session of its own (no Zenoh session to open, gossip to, and close per run).
    pub fn on_session(
        session: &Session,
        args: &ZenohArgs,
        role: Role,
    ) -> Result<Link, RuntimeError> {
        Link::bind(session.clone(), false, args, role)
    }

    /// Reaches the participant services through `services` as well: a run whose own session
    /// (this link's) only its participants join, where the services would not hear it. Its
    /// unaddressed Instantiates go out on both ([`Link::put_unaddressed`]) and the services'
    /// tokens are watched there ([`Link::watch_services`]).
    pub fn reach_services_on(&mut self, services: &Session) {
        self.services = Some(services.clone());
    }

    pub(crate) fn bind(
        session: Session,
        owns_session: bool,
        args: &ZenohArgs,
        role: Role,
    ) -> Result<Link, RuntimeError> {
        let keys = match &args.zenoh_config {
            Some(path) => {
                tags::MessageKeys::from_config(&args.config()?, path, role)?.map(Arc::new)
            }
            None => None,
        };
        let (tx, rx) = mpsc::channel();
        let envelope = if args.protocol_version == wire::PROTOCOL_VERSION {
            wire::envelope(&args.run, "")
        } else {
            // Fault injection (--protocol-version): speak as a peer of that version would.
            wire::encode(&pb::Envelope {
                protocol_version: args.protocol_version,
                run_id: args.run.clone(),
                to: String::new(),
                tags: Vec::new(),
            })
        };
        let id = session.zid().to_string();
        let mut link = Link {
            session,
            owns_session,
            services: None,
            run: args.run.clone(),
            role,
            timeout: args.timeout(),
            step_timeout: args.step_timeout(),
            stepping: false,
            version: args.protocol_version,
            id,
            attachment: zenoh::bytes::ZBytes::from(envelope.clone()),
            envelope,
            rejected: Arc::new(Default::default()),
            keys,
            kill_at: args.kill_self_at_step,
            stall_at: args.stall_at_step,
            tx,
            rx,
            pending: HashMap::new(),
            live: HashSet::new(),
            live_order: Vec::new(),
            fresh: Vec::new(),
            guarded: HashSet::new(),
            subscribers: Vec::new(),
            copies: None,
            audited: Arc::new(Default::default()),
            envelopes: HashMap::new(),
            held: HashMap::new(),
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

    /// This session's Zenoh id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// From now on each wait uses the step timeout (`--step-timeout`) instead of `--timeout`.
    pub fn start_stepping(&mut self) {
        self.stepping = true;
    }

    pub fn role(&self) -> Role {
        self.role
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Subscribes to a key expression; its samples land in the link's inbox.
    pub fn subscribe(&mut self, key: &str) -> Result<(), RuntimeError> {
        let filter = self.filter(self.rejected.clone());
        self.subscribe_filtered(key, filter)
    }

    pub(crate) fn subscribe_filtered(
        &mut self,
        key: &str,
        filter: impl Fn(&zenoh::sample::Sample) -> Option<Option<String>> + Send + Sync + 'static,
    ) -> Result<(), RuntimeError> {
        let tx = self.tx.clone();
        let sub = self
            .session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                let Some(elsewhere) = filter(&sample) else {
                    return;
                };
                let _ = tx.send(Incoming::Data {
                    key: sample.key_expr().as_str().to_string(),
                    payload: sample.payload().to_bytes().into_owned(),
                    elsewhere,
                });
            })
            .wait()
            .map_err(zerr)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Moves what is still in flight into the buffers: when a run fails, the orchestrator
    /// still gets every message that reached it. Waits up to `grace` for messages still on
    /// the way (the survivors' last outputs and salvaged copies), then takes what is queued.
    pub fn drain_for(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.rx.recv_timeout(left) {
                Ok(item) => self.buffer_data(item),
                Err(_) => break,
            }
        }
        while let Ok(item) = self.rx.try_recv() {
            self.buffer_data(item);
        }
    }

    /// Buffers an item's data; failures and losses were already reported.
    pub(crate) fn buffer_data(&mut self, item: Incoming) {
        match item {
            Incoming::Data { key, payload, .. } => {
                self.pending.entry(key).or_default().push_back(payload)
            }
            Incoming::Batch(items) => {
                for (key, payload) in items {
                    self.pending.entry(key).or_default().push_back(payload);
                }
            }
            Incoming::Relayed(items) => {
                for (key, payload, _) in items {
                    self.pending.entry(key).or_default().push_back(payload);
                }
            }
            Incoming::Liveliness { .. } => {}
        }
    }

    /// Drops what is buffered on `key` (messages a reader does not use).
    pub fn discard_pending(&mut self, key: &str) {
        if let Some(q) = self.pending.get_mut(key) {
            q.clear();
        }
    }

    /// Takes a buffered message on `key` without receiving anything new.
    pub fn take_pending(&mut self, key: &str) -> Option<Vec<u8>> {
        self.pending.get_mut(key).and_then(VecDeque::pop_front)
    }

    /// Publishes bytes on a key: reliable, blocking on congestion, express (no batching delay).
    /// Plain session puts, not declared publishers: a declared publisher maps its key to an id
    /// on one transport, and while gossiping peers replace a duplicate transport that mapping
    /// can be missing on the surviving one ("unknown expr_id") and the message is dropped.
    pub fn put(&mut self, key: &str, payload: Vec<u8>) -> Result<(), RuntimeError> {
        self.put_on(&self.session, key, payload)
    }

    pub(crate) fn put_on(
        &self,
        session: &Session,
        key: &str,
        payload: Vec<u8>,
    ) -> Result<(), RuntimeError> {
        let attachment = match &self.keys {
            Some(keys) => zenoh::bytes::ZBytes::from(self.tagged_envelope(keys, key, "", &payload)),
            None => self.attachment.clone(),
        };
        Self::send(session, key, payload, attachment)
    }

    /// One reliable, blocking, express put with its envelope.
    fn send(
        session: &Session,
        key: &str,
        payload: Vec<u8>,
        attachment: impl Into<zenoh::bytes::ZBytes>,
    ) -> Result<(), RuntimeError> {
        session
            .put(key.to_string(), payload)
            .attachment(attachment)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(zerr)
    }

    /// Publishes an unaddressed Instantiate: on this link's session and, if the services are
    /// reached through another ([`Link::reach_services_on`]), there too.
    pub fn put_unaddressed(&mut self, key: &str, payload: Vec<u8>) -> Result<(), RuntimeError> {
        if let Some(services) = &self.services {
            self.put_on(services, key, payload.clone())?;
        }
        self.put(key, payload)
    }

    /// Publishes bytes addressed to one session (its id in the envelope): an Instantiate.
    pub fn put_to(&mut self, key: &str, payload: Vec<u8>, to: &str) -> Result<(), RuntimeError> {
        let attachment = match &self.keys {
            Some(keys) => self.tagged_envelope(keys, key, to, &payload),
            None => wire::envelope(&self.run, to),
        };
        Self::send(&self.session, key, payload, attachment)
    }

    /// The envelope of a secured run's message: this run and version, `to`, and a tag for
    /// each receiving role.
    pub(crate) fn tagged_envelope(
        &self,
        keys: &tags::MessageKeys,
        key: &str,
        to: &str,
        payload: &[u8],
    ) -> Vec<u8> {
        tagged_envelope(keys, self.version, &self.run, key, to, payload)
    }

    /// Whether this run is secured (its messages tagged and checked).
    pub fn is_secured(&self) -> bool {
        self.keys.is_some()
    }

    /// Moves one incoming item into the buffers; control and failures become errors.
    pub(crate) fn absorb(&mut self, item: Incoming) -> Result<(), RuntimeError> {
        match item {
            Incoming::Liveliness { key, alive } => {
                if alive {
                    if self.live.insert(key.clone()) {
                        self.live_order.push(key.clone());
                        self.fresh.push(key);
                    }
                } else {
                    self.live.remove(&key);
                    self.live_order.retain(|k| *k != key);
                    if self.guarded.contains(&key) {
                        return Err(RuntimeError::Lost {
                            role: keys::role_in(&key).unwrap_or(Role::Unspecified),
                        });
                    }
                }
            }
            Incoming::Batch(items) => {
                for (key, payload) in items {
                    self.absorb(Incoming::Data {
                        key,
                        payload,
                        elsewhere: None,
                    })?;
                }
            }
            Incoming::Relayed(items) => {
                for (key, payload, envelope) in items {
                    if !envelope.is_empty() {
                        self.envelopes
                            .entry(key.clone())
                            .or_default()
                            .push_back(envelope);
                    }
                    self.pending.entry(key).or_default().push_back(payload);
                }
            }
            Incoming::Data {
                elsewhere: Some(by),
                ..
            } => {
                return Err(RuntimeError::RoleTaken {
                    role: self.role,
                    run: self.run.clone(),
                    by,
                });
            }
            Incoming::Data { key, payload, .. } => {
                // Garbage under the run's envelope (a peer that copied it) is dropped and
                // counted, not taken for a lifecycle event.
                if key == keys::control(&self.run) {
                    let Ok(c) = wire::decode::<pb::Control>(&payload) else {
                        self.count_rejection(Rejection::Undecodable);
                        return Ok(());
                    };
                    match c.command() {
                        pb::control::Command::Terminate => {
                            return Err(RuntimeError::Terminated { reason: c.reason })
                        }
                        pb::control::Command::Salvage => {
                            if let Some(copies) = &self.copies {
                                copies.salvage();
                            }
                            return Ok(());
                        }
                        _ => {}
                    }
                }
                if key.ends_with("/failure") {
                    let Ok(f) = wire::decode::<pb::Failure>(&payload) else {
                        self.count_rejection(Rejection::Undecodable);
                        return Ok(());
                    };
                    return Err(RuntimeError::Failure {
                        role: f.role(),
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
    pub(crate) fn wait_until(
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
                    return Err(RuntimeError::SessionClosed)
                }
            }
        }
    }

    /// Takes the next message buffered on `key`, waiting for it.
    pub fn next(&mut self, key: &str, what: &str) -> Result<Vec<u8>, RuntimeError> {
        let timeout = self.wait_timeout();
        let mut out = None;
        self.wait_until(what, timeout, |link| {
            out = link.pending.get_mut(key).and_then(VecDeque::pop_front);
            Ok(out.is_some())
        })?;
        out.ok_or_else(|| RuntimeError::NoMessage {
            key: key.to_string(),
        })
    }

    /// The timeout of one wait: `--step-timeout` once stepping, else `--timeout`.
    pub fn wait_timeout(&self) -> Duration {
        if self.stepping && self.role == Role::Orchestrator {
            self.step_timeout
        } else if self.stepping {
            // The orchestrator times out first and names the participant that is late;
            // the others then leave on its Terminate instead of blaming their neighbour.
            self.step_timeout + PARTICIPANT_TIMEOUT_MARGIN
        } else {
            self.timeout
        }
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
        if let Some((at, seconds)) = self.stall_at {
            if at == k {
                // A slow participant (`--stall-at-step`): the others must wait or time out.
                std::thread::sleep(Duration::from_secs_f64(seconds));
            }
        }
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
        let ignored = self.rejected();
        if ignored.iter().any(|n| *n > 0) {
            let parts: Vec<String> = Rejection::ALL
                .iter()
                .zip(ignored)
                .filter(|(_, n)| *n > 0)
                .map(|(why, n)| format!("{n} {}", why.name()))
                .collect();
            tracing::warn!(
                "{} ignored messages in run {}: {}",
                self.role.name(),
                self.run,
                parts.join(", ")
            );
        }
        let Link {
            session,
            owns_session,
            copies,
            subscribers,
            liveliness_subscribers,
            tokens,
            ..
        } = self;
        // The last copies leave before the session closes.
        drop(copies);
        if owns_session {
            let _ = session.close().wait();
        } else {
            // The session stays open for the process's other runs: only this run's
            // declarations go.
            for s in subscribers.into_iter().chain(liveliness_subscribers) {
                let _ = s.undeclare().wait();
            }
            for t in tokens {
                let _ = t.undeclare().wait();
            }
        }
    }

    /// Closes the session, waiting at most `limit`: over a cut link Zenoh's close waits up to
    /// 10 s for the peers to acknowledge, which a failed run must not add to its exit. The
    /// close goes on in the background; the process's exit ends it.
    pub fn close_within(self, limit: Duration) {
        let (done, finished) = mpsc::channel();
        std::thread::spawn(move || {
            self.close();
            let _ = done.send(());
        });
        let _ = finished.recv_timeout(limit);
    }
}

/// Reports a failure of `role` into a link's inbox from another thread.
#[derive(Clone)]
pub struct FailureReporter {
    pub(crate) tx: mpsc::Sender<Incoming>,
    pub(crate) key: String,
    pub(crate) role: Role,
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
            elsewhere: None,
        });
    }
}

/// The envelope of a secured run's message on `key`: run, version, `to`, and a tag for each
/// receiving role (shared by [`Link`], the copies' flusher thread and the step bundles).
pub(crate) fn tagged_envelope(
    keys: &tags::MessageKeys,
    version: u32,
    run: &str,
    key: &str,
    to: &str,
    payload: &[u8],
) -> Vec<u8> {
    wire::encode(&pb::Envelope {
        protocol_version: version,
        run_id: run.to_string(),
        to: to.to_string(),
        tags: keys.tag(key, to, payload),
    })
}
