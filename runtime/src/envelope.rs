//! The run's envelope on the receiving side: every subscription drops (and counts) what is not
//! the run's own traffic, and step messages that do not decode or are of another step.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use protocol::wire::{self, pb, Rejection};
use zenoh::Wait;

use crate::tags::MessageKeys;
use crate::{zerr, Incoming, Link, RejectCounts, RuntimeError};

/// The envelope check of a secured run: the run as [`wire::open_envelope`], then the tag this
/// role's keys expect from the sender the key names. A message without a valid tag is
/// `Unauthenticated` whatever its version says, so no forgery reaches the version handling.
fn open_tagged(
    keys: &MessageKeys,
    sample: &zenoh::sample::Sample,
    run: &str,
) -> Result<String, Rejection> {
    let attachment = sample.attachment().ok_or(Rejection::NoEnvelope)?.to_bytes();
    let e: pb::Envelope = wire::decode(&attachment).map_err(|_| Rejection::NoEnvelope)?;
    if e.run_id != run {
        return Err(Rejection::OtherRun);
    }
    let payload = sample.payload().to_bytes();
    if !keys.verify(sample.key_expr().as_str(), &e.to, &payload, &e.tags) {
        return Err(Rejection::Unauthenticated);
    }
    if e.protocol_version != wire::PROTOCOL_VERSION {
        return Err(Rejection::OtherVersion);
    }
    Ok(e.to)
}

/// The check of any run's message: its envelope, and in a secured run its tag.
fn open(
    keys: Option<&MessageKeys>,
    sample: &zenoh::sample::Sample,
    expected: &[u8],
    run: &str,
) -> Result<String, Rejection> {
    match keys {
        Some(keys) => open_tagged(keys, sample, run),
        None => {
            let attachment = sample.attachment().map(|a| a.to_bytes());
            wire::open_envelope(attachment.as_deref(), expected, run)
        }
    }
}

/// Keys of the handshake, whose messages carry the sender's protocol version themselves.
fn is_handshake(key: &str) -> bool {
    key.ends_with("/ready") || key.ends_with("/instantiate")
}

impl Link {
    /// How many messages this link dropped unread, by [`Rejection`] (in `Rejection::ALL` order).
    pub fn rejected(&self) -> [u64; Rejection::COUNT] {
        self.rejected.each_ref().map(|c| c.load(Ordering::Relaxed))
    }

    /// Counters another subscription may share (see [`Link::audit`]).
    pub fn count_rejection(&self, why: Rejection) {
        self.rejected[why.index()].fetch_add(1, Ordering::Relaxed);
    }

    /// The callback's view of an incoming sample: its envelope checked. None when dropped
    /// (counted in `counts`); else the session an Instantiate is addressed to if not this one.
    pub(crate) fn filter(
        &self,
        counts: RejectCounts,
    ) -> impl Fn(&zenoh::sample::Sample) -> Option<Option<String>> + Send + Sync + 'static {
        let (expected, run, me) = (self.envelope.clone(), self.run.clone(), self.id.clone());
        let keys = self.keys.clone();
        move |sample| {
            match open(keys.as_deref(), sample, &expected, &run) {
                Ok(to) => Some((!to.is_empty() && to != me).then_some(to)),
                // The handshake of a peer of another version is read: its message carries its
                // version, and the peer is refused by name instead of timing out unheard.
                Err(Rejection::OtherVersion) if is_handshake(sample.key_expr().as_str()) => {
                    Some(None)
                }
                Err(why) => {
                    counts[why.index()].fetch_add(1, Ordering::Relaxed);
                    None
                }
            }
        }
    }

    /// Subscribes to a key expression spanning runs (`pac/*/...`, a service's): a sample is
    /// delivered when its envelope is of this protocol version and names the run of its key.
    pub fn subscribe_any_run(&mut self, key: &str) -> Result<(), RuntimeError> {
        let tx = self.tx.clone();
        let (counts, keys) = (self.rejected.clone(), self.keys.clone());
        let sub = self
            .session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let run = key.split('/').nth(1).unwrap_or_default();
                let expected = wire::envelope(run, "");
                if let Err(why) = open(keys.as_deref(), &sample, &expected, run) {
                    counts[why.index()].fetch_add(1, Ordering::Relaxed);
                    return;
                }
                let _ = tx.send(Incoming::Data {
                    key: key.to_string(),
                    payload: sample.payload().to_bytes().into_owned(),
                    elsewhere: None,
                });
            })
            .wait()
            .map_err(zerr)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Counts, without delivering anything, the messages under each of `keys` that this link
    /// would drop: the orchestrator's view of rogue traffic on the keys of its run. Counted
    /// into the returned counters, apart from the link's own.
    pub fn audit(&mut self, keys: &[String]) -> Result<RejectCounts, RuntimeError> {
        let counts: RejectCounts = Arc::new(Default::default());
        for key in keys {
            let (expected, run, shared) = (self.envelope.clone(), self.run.clone(), counts.clone());
            let message_keys = self.keys.clone();
            let sub = self
                .session
                .declare_subscriber(key.to_string())
                .callback(move |sample| {
                    if let Err(why) = open(message_keys.as_deref(), &sample, &expected, &run) {
                        shared[why.index()].fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(zerr)?;
            self.subscribers.push(sub);
        }
        Ok(counts)
    }

    /// Decodes a step message and checks its step; a message that does not decode or is of
    /// another step is counted and dropped (None), so a forged or stale message cannot end a
    /// run. The sender's own messages arrive in order: the right one is still to come.
    pub fn accept_step<M: prost::Message + Default>(
        &self,
        bytes: &[u8],
        expected: u64,
        step_of: impl Fn(&M) -> u64,
    ) -> Option<M> {
        accept_counted(bytes, expected, step_of, &self.rejected)
    }

    /// Waits for the step-`expected` message on `key` (see [`Link::accept_step`]). A step
    /// message dropped is counted with the audit this participant reports; one taken is held
    /// for forwarding ([`crate::relay`]) and retained for a salvage when it keeps copies.
    pub fn next_step<M: prost::Message + Default>(
        &mut self,
        key: &str,
        what: &str,
        expected: u64,
        step_of: impl Fn(&M) -> u64,
    ) -> Result<M, RuntimeError> {
        let counts = match key.ends_with("/out") {
            true => self.audited.clone(),
            false => self.rejected.clone(),
        };
        loop {
            let bytes = self.next(key, what)?;
            let envelope = self
                .envelopes
                .get_mut(key)
                .and_then(std::collections::VecDeque::pop_front)
                .unwrap_or_default();
            if let Some(m) = accept_counted(&bytes, expected, &step_of, &counts) {
                if let (true, Some(from)) = (key.ends_with("/out"), wire::keys::role_in(key)) {
                    if let Some(copies) = &self.copies {
                        copies.retain(from, &bytes);
                    }
                    self.held.insert(
                        from,
                        crate::relay::Held {
                            step: expected,
                            message: bytes,
                            envelope,
                        },
                    );
                }
                return Ok(m);
            }
        }
    }
}

fn accept_counted<M: prost::Message + Default>(
    bytes: &[u8],
    expected: u64,
    step_of: impl Fn(&M) -> u64,
    counts: &RejectCounts,
) -> Option<M> {
    let why = match wire::decode::<M>(bytes) {
        Ok(m) if step_of(&m) == expected => return Some(m),
        Ok(_) => Rejection::UnexpectedStep,
        Err(_) => Rejection::Undecodable,
    };
    counts[why.index()].fetch_add(1, Ordering::Relaxed);
    None
}
