//! The orchestrator's copies of the step outputs, off the loop's critical path.
//!
//! Per step, an output goes on its `out` key only to the participants that consume it (the
//! three hops of the loop, y_k to the controller and u_k to the observer). The orchestrator,
//! which records every output, gets its copies in batches ([`pb::OutputCopies`] on
//! `pac/<run>/<role>/copies`): at most [`COPY_BATCH`] steps, and never older than
//! [`COPY_LATENCY`] (a flusher thread sends a batch that waits longer, so a slow or stalled
//! participant's last outputs still reach the orchestrator within its step timeout). Each copy
//! is the output's bytes as they crossed `out`: the recording is the same.
//!
//! A participant killed mid-run takes its unsent batch with it. Its outputs of those steps
//! were received by the others, which retain the last [`RETAINED`] of each input; on
//! `COMMAND_SALVAGE` (the orchestrator noticed the loss) they send them, and the orchestrator
//! keeps every step that was computed (`Reorder` takes each step once, in order).

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use protocol::wire::{self, keys, pb, Rejection, Role};
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use crate::relay::StepOf;
use crate::tags::MessageKeys;
use crate::{zerr, Incoming, Link, RejectCounts, RuntimeError};

/// Most steps of one batch: the orchestrator wakes about once per this many steps.
pub const COPY_BATCH: usize = 64;

/// Longest a copy waits in an unsent batch (the flusher thread then sends it).
pub const COPY_LATENCY: Duration = Duration::from_millis(20);

/// Received outputs a participant keeps of each input, for a salvage: a killed peer's unsent
/// batch (< [`COPY_BATCH`]) plus the one it may have had in its send queue.
pub const RETAINED: usize = 2 * COPY_BATCH;

/// Puts on one key with the run's envelope (tagged in a secured run), from any thread.
struct Outbox {
    session: Session,
    key: String,
    run: String,
    version: u32,
    attachment: zenoh::bytes::ZBytes,
    keys: Option<Arc<MessageKeys>>,
}

impl Outbox {
    fn put(&self, payload: Vec<u8>) -> Result<(), RuntimeError> {
        let attachment = match &self.keys {
            Some(keys) => zenoh::bytes::ZBytes::from(crate::tagged_envelope(
                keys,
                self.version,
                &self.run,
                &self.key,
                "",
                &payload,
            )),
            None => self.attachment.clone(),
        };
        self.session
            .put(self.key.clone(), payload)
            .attachment(attachment)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr)
    }
}

/// What waits to be sent.
struct Pending {
    /// This role's outputs not sent yet, and when the first of them was added.
    own: Vec<Vec<u8>>,
    opened: Option<Instant>,
    /// The last [`RETAINED`] received outputs of each input role.
    retained: Vec<(Role, VecDeque<Vec<u8>>)>,
    salvage: bool,
    closing: bool,
    /// The flusher waits without a deadline (no batch open): a new batch must wake it.
    flusher_idle: bool,
}

struct Shared {
    pending: Mutex<Pending>,
    wake: Condvar,
    outbox: Outbox,
    role: Role,
    /// The rejections on the `out` keys this participant audits (reported with each batch).
    audited: RejectCounts,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Pending> {
        // A poisoned lock only means a panicking holder; the data is still whole.
        self.pending.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Sends the own batch (and, for a salvage, the retained outputs), under the lock so
    /// that batches leave in order.
    fn send(&self, p: &mut Pending, salvage: bool) -> Result<(), RuntimeError> {
        let mut copies: Vec<pb::StepCopy> = std::mem::take(&mut p.own)
            .into_iter()
            .map(|message| pb::StepCopy {
                role: self.role as i32,
                message,
                envelope: Vec::new(),
            })
            .collect();
        p.opened = None;
        if salvage {
            for (role, kept) in &p.retained {
                copies.extend(kept.iter().map(|m| pb::StepCopy {
                    role: *role as i32,
                    message: m.clone(),
                    envelope: Vec::new(),
                }));
            }
        }
        if copies.is_empty() && !salvage {
            return Ok(());
        }
        let batch = pb::OutputCopies {
            copies,
            rejected: self
                .audited
                .iter()
                .map(|c| c.load(Ordering::Relaxed))
                .collect(),
        };
        self.outbox.put(wire::encode(&batch))
    }
}

/// A participant's side: its batch, what it retains, and the flusher thread.
pub(crate) struct Copies {
    shared: Arc<Shared>,
    flusher: Option<JoinHandle<()>>,
}

impl Copies {
    fn start(shared: Shared) -> Copies {
        let shared = Arc::new(shared);
        let for_thread = shared.clone();
        let flusher = std::thread::Builder::new()
            .name("pac-copies".into())
            .spawn(move || flush_when_due(&for_thread))
            .ok();
        Copies { shared, flusher }
    }

    /// Adds this role's output of a step; sends the batch when full or when `last`.
    pub(crate) fn push(&self, message: Vec<u8>, last: bool) -> Result<(), RuntimeError> {
        let mut p = self.shared.lock();
        p.own.push(message);
        if p.own.len() == 1 {
            p.opened = Some(Instant::now());
            if p.flusher_idle {
                self.shared.wake.notify_one();
            }
        }
        if last || p.own.len() >= COPY_BATCH {
            self.shared.send(&mut p, false)?;
        }
        Ok(())
    }

    /// Keeps a received output of `from` for a salvage.
    pub(crate) fn retain(&self, from: Role, message: &[u8]) {
        let mut p = self.shared.lock();
        if let Some((_, kept)) = p.retained.iter_mut().find(|(r, _)| *r == from) {
            if kept.len() == RETAINED {
                kept.pop_front();
            }
            kept.push_back(message.to_vec());
        }
    }

    /// Asks the flusher to send the batch and everything retained (`COMMAND_SALVAGE`).
    pub(crate) fn salvage(&self) {
        self.shared.lock().salvage = true;
        self.shared.wake.notify_one();
    }

    /// Sends the batch now (before a failure report: the orchestrator has every step before).
    pub(crate) fn flush(&self) {
        let mut p = self.shared.lock();
        if let Err(e) = self.shared.send(&mut p, false) {
            tracing::warn!("could not send the orchestrator's copies: {e}");
        }
    }
}

impl Drop for Copies {
    /// Sends what is left and stops the flusher.
    fn drop(&mut self) {
        self.shared.lock().closing = true;
        self.shared.wake.notify_one();
        if let Some(f) = self.flusher.take() {
            let _ = f.join();
        }
    }
}

/// The flusher thread: sends a batch older than [`COPY_LATENCY`], a salvage when asked, and
/// what is left at the end.
fn flush_when_due(shared: &Shared) {
    let mut p = shared.lock();
    loop {
        let result = if p.closing {
            let r = shared.send(&mut p, false);
            if let Err(e) = r {
                tracing::warn!("could not send the orchestrator's last copies: {e}");
            }
            return;
        } else if p.salvage {
            p.salvage = false;
            shared.send(&mut p, true)
        } else if let Some(opened) = p.opened {
            let due = opened + COPY_LATENCY;
            let now = Instant::now();
            if now >= due {
                shared.send(&mut p, false)
            } else {
                p.flusher_idle = false;
                p = shared
                    .wake
                    .wait_timeout(p, due - now)
                    .map(|(g, _)| g)
                    .unwrap_or_else(|e| e.into_inner().0);
                Ok(())
            }
        } else {
            p.flusher_idle = true;
            p = shared.wake.wait(p).unwrap_or_else(|e| e.into_inner());
            p.flusher_idle = false;
            Ok(())
        };
        if let Err(e) = result {
            tracing::warn!("could not send the orchestrator's copies: {e}");
        }
    }
}

/// The orchestrator's order of one role's copies: each step once, in order from the run's
/// first, however batches and salvages interleave.
struct Reorder {
    next: u64,
    held: BTreeMap<u64, Vec<u8>>,
}

impl Reorder {
    fn take(&mut self, step: u64, message: Vec<u8>, out: &mut Vec<Vec<u8>>) {
        if step < self.next {
            return;
        }
        self.held.entry(step).or_insert(message);
        while let Some(m) = self.held.remove(&self.next) {
            out.push(m);
            self.next += 1;
        }
    }
}

/// What the participants reported of the `out` keys they audit: the latest running counts of
/// each participant (in [`Role::PARTICIPANTS`] order).
pub type CopyAudit = Arc<Mutex<[[u64; Rejection::COUNT]; 3]>>;

/// The orchestrator's salvage switch: only after a loss may one participant's batch carry
/// another role's outputs.
pub type Salvaging = Arc<AtomicBool>;

fn participant_index(role: Role) -> Option<usize> {
    Role::PARTICIPANTS.iter().position(|r| *r == role)
}

impl Link {
    /// A participant keeps the orchestrator's copies of its outputs (published with
    /// [`Link::put_step`]) and retains what it receives of `inputs`, for a salvage.
    pub(crate) fn keep_copies(&mut self, inputs: &[Role]) {
        let outbox = Outbox {
            session: self.session.clone(),
            key: keys::copies(&self.run, self.role),
            run: self.run.clone(),
            version: self.version,
            attachment: self.attachment.clone(),
            keys: self.keys.clone(),
        };
        self.copies = Some(Copies::start(Shared {
            pending: Mutex::new(Pending {
                own: Vec::with_capacity(COPY_BATCH),
                opened: None,
                retained: inputs.iter().map(|r| (*r, VecDeque::new())).collect(),
                salvage: false,
                closing: false,
                flusher_idle: false,
            }),
            wake: Condvar::new(),
            outbox,
            role: self.role,
            audited: self.audited.clone(),
        }));
    }

    /// Sends the unsent copies now.
    pub(crate) fn flush_copies(&self) {
        if let Some(c) = &self.copies {
            c.flush();
        }
    }

    /// The orchestrator's subscription to the copies of run `run` from step `start`: each
    /// batch is split back into the per-step messages, delivered in step order on the `out`
    /// keys as if received there. Returns what the participants report of the keys they
    /// audit, and the switch that admits salvaged copies.
    pub fn subscribe_copies(&mut self, start: u64) -> Result<(CopyAudit, Salvaging), RuntimeError> {
        let audit: CopyAudit = Arc::new(Mutex::new([[0; Rejection::COUNT]; 3]));
        let salvaging: Salvaging = Arc::new(AtomicBool::new(false));
        let run = self.run.clone();
        let outputs: Vec<String> = Role::PARTICIPANTS
            .iter()
            .map(|r| keys::output(&run, *r))
            .collect();
        let orders = Mutex::new(Role::PARTICIPANTS.map(|_| Reorder {
            next: start,
            held: BTreeMap::new(),
        }));
        let (tx, counts) = (self.tx.clone(), self.rejected.clone());
        let filter = self.filter(counts.clone());
        let (shared_audit, switch) = (audit.clone(), salvaging.clone());
        let sub = self
            .session
            .declare_subscriber(format!("pac/{run}/*/copies"))
            .callback(move |sample| {
                if filter(&sample).is_none() {
                    return;
                }
                let sender = keys::role_in(sample.key_expr().as_str()).and_then(participant_index);
                let Some(sender) = sender else { return };
                let Ok(batch) = wire::decode::<pb::OutputCopies>(&sample.payload().to_bytes())
                else {
                    counts[Rejection::Undecodable.index()].fetch_add(1, Ordering::Relaxed);
                    return;
                };
                if let Ok(mut a) = shared_audit.lock() {
                    for (seen, reported) in a[sender].iter_mut().zip(&batch.rejected) {
                        *seen = (*seen).max(*reported);
                    }
                }
                let salvaging = switch.load(Ordering::Relaxed);
                let Ok(mut orders) = orders.lock() else {
                    return;
                };
                let mut items = Vec::new();
                for copy in batch.copies {
                    let Some(role) = Role::try_from(copy.role).ok().and_then(participant_index)
                    else {
                        continue;
                    };
                    if role != sender && !salvaging {
                        continue;
                    }
                    let Ok(step) = wire::decode::<StepOf>(&copy.message) else {
                        counts[Rejection::Undecodable.index()].fetch_add(1, Ordering::Relaxed);
                        continue;
                    };
                    let mut ready = Vec::new();
                    orders[role].take(step.step, copy.message, &mut ready);
                    items.extend(ready.into_iter().map(|m| (outputs[role].clone(), m)));
                }
                if !items.is_empty() {
                    let _ = tx.send(Incoming::Batch(items));
                }
            })
            .wait()
            .map_err(zerr)?;
        self.subscribers.push(sub);
        Ok((audit, salvaging))
    }

    /// After a participant's loss: admits salvaged copies and asks the survivors for them.
    pub fn salvage(&mut self, salvaging: &Salvaging) -> Result<(), RuntimeError> {
        salvaging.store(true, Ordering::Relaxed);
        self.control(pb::control::Command::Salvage, "")
    }
}

#[cfg(test)]
mod reorder_tests {
    use super::Reorder;

    #[test]
    fn each_step_is_taken_once_in_order_however_batches_interleave() {
        let mut r = Reorder {
            next: 10,
            held: Default::default(),
        };
        let mut out = Vec::new();
        // A salvage (12..14) ahead of the regular batch (10..13), a stale copy (9), a repeat.
        for s in [12u64, 13, 14, 9, 10, 11, 12, 13, 11] {
            r.take(s, vec![s as u8], &mut out);
        }
        assert_eq!(out, vec![vec![10], vec![11], vec![12], vec![13], vec![14]]);
        assert_eq!(r.next, 15);
        assert!(r.held.is_empty());
    }
}
