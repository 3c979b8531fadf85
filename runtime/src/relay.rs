//! The step messages around the loop: each participant sends one [`pb::StepBundle`] per step
//! to its successor (`protocol::schedule::successor`: plant → observer → controller → plant),
//! holding its own output and what it forwards of others (`schedule::forwards`: the plant
//! forwards u_k−1 to the observer, the observer y_k to the controller). A step is three
//! deliveries, as the raw ring; without forwarding y_k and u_k would each go to two processes.
//!
//! A receiver splits a bundle back into the step messages, as if each had arrived on its
//! producer's `out` key, so the host's waits are by producer whatever the route. In a secured
//! run each item carries its producer's envelope (tags for every receiver over the producer's
//! `out` key), forwarded unchanged, and every receiver checks the producer's tag: a forwarder
//! cannot make another role's message.
//!
//! The `out` keys carry no step traffic in a run; each is audited by the role that receives
//! its producer's bundles (`schedule::auditor_of`), which counts foreign messages there.

use std::sync::atomic::Ordering;

use protocol::wire::{self, keys, pb, Rejection, Role};
use zenoh::Wait;

use crate::tags::MessageKeys;
use crate::{zerr, Incoming, Link, RuntimeError};

/// The step of a step message: field 1 of PlantOutput, ObserverOutput and ControllerOutput.
#[derive(Clone, PartialEq, prost::Message)]
pub(crate) struct StepOf {
    #[prost(uint64, tag = "1")]
    pub step: u64,
}

/// A received step message as it can be forwarded: its step, bytes and producer's envelope.
#[derive(Debug, Clone)]
pub(crate) struct Held {
    pub step: u64,
    pub message: Vec<u8>,
    pub envelope: Vec<u8>,
}

/// A secured item's producer tag, checked against the producer's `out` key.
fn item_authentic(keys: &MessageKeys, run: &str, key: &str, item: &pb::StepCopy) -> bool {
    let Ok(e) = wire::decode::<pb::Envelope>(&item.envelope) else {
        return false;
    };
    e.run_id == run
        && e.protocol_version == wire::PROTOCOL_VERSION
        && keys.verify(key, "", &item.message, &e.tags)
}

/// An unsecured bundle of step messages (the orchestrator standing in for recorded roles in a
/// replay).
pub fn bundle(items: Vec<(Role, Vec<u8>)>) -> Vec<u8> {
    wire::encode(&pb::StepBundle {
        items: items
            .into_iter()
            .map(|(role, message)| pb::StepCopy {
                role: role as i32,
                message,
                envelope: Vec::new(),
            })
            .collect(),
    })
}

impl Link {
    /// Subscribes to `from`'s step bundles: their items land on their producers' `out` keys.
    /// What is dropped there is counted with the audit this participant reports.
    pub fn subscribe_relay(&mut self, from: Role) -> Result<(), RuntimeError> {
        let (tx, run) = (self.tx.clone(), self.run.clone());
        let counts = self.audited.clone();
        let filter = self.filter(counts.clone());
        let message_keys = self.keys.clone();
        let sub = self
            .session
            .declare_subscriber(keys::step(&run, from))
            .callback(move |sample| {
                if filter(&sample).is_none() {
                    return;
                }
                let count = |why: Rejection| counts[why.index()].fetch_add(1, Ordering::Relaxed);
                let Ok(b) = wire::decode::<pb::StepBundle>(&sample.payload().to_bytes()) else {
                    count(Rejection::Undecodable);
                    return;
                };
                let mut items = Vec::with_capacity(b.items.len());
                for item in b.items {
                    let Some(role) = Role::try_from(item.role)
                        .ok()
                        .filter(|r| Role::PARTICIPANTS.contains(r))
                    else {
                        count(Rejection::Undecodable);
                        continue;
                    };
                    let key = keys::output(&run, role);
                    if let Some(k) = message_keys.as_deref() {
                        if !item_authentic(k, &run, &key, &item) {
                            count(Rejection::Unauthenticated);
                            continue;
                        }
                    }
                    items.push((key, item.message, item.envelope));
                }
                let _ = tx.send(Incoming::Relayed(items));
            })
            .wait()
            .map_err(zerr)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Audits `key` (another role's `out` key, which carries no step traffic in a run): counts
    /// what arrives there, by why it is not the run's, without delivering anything.
    pub fn audit_out(&mut self, key: &str) -> Result<(), RuntimeError> {
        let counts = self.audited.clone();
        let filter = self.filter(counts.clone());
        let sub = self
            .session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                if filter(&sample).is_none() {
                    return;
                }
                let why = match wire::decode::<StepOf>(&sample.payload().to_bytes()) {
                    Ok(_) => Rejection::UnexpectedStep,
                    Err(_) => Rejection::Undecodable,
                };
                counts[why.index()].fetch_add(1, Ordering::Relaxed);
            })
            .wait()
            .map_err(zerr)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Sends this participant's output of a step to its successor, with the received outputs
    /// it forwards (`forwarded`: producer and step), and adds it to the orchestrator's copies;
    /// `last` (the run's last step) sends the copies' batch.
    pub fn put_bundle(
        &mut self,
        payload: Vec<u8>,
        forwarded: &[(Role, u64)],
        last: bool,
    ) -> Result<(), RuntimeError> {
        let own_key = keys::output(&self.run, self.role);
        let envelope = match &self.keys {
            Some(k) => self.tagged_envelope(k, &own_key, "", &payload),
            None => Vec::new(),
        };
        let mut items = vec![pb::StepCopy {
            role: self.role as i32,
            message: payload.clone(),
            envelope,
        }];
        for (from, step) in forwarded {
            let held = self
                .held
                .get(from)
                .filter(|h| h.step == *step)
                .ok_or_else(|| {
                    RuntimeError::Wire(wire::WireError::Invalid {
                        message: "StepBundle",
                        reason: format!(
                            "the schedule forwards the {}'s output of step {step}, not received",
                            from.name()
                        ),
                    })
                })?;
            items.push(pb::StepCopy {
                role: *from as i32,
                message: held.message.clone(),
                envelope: held.envelope.clone(),
            });
        }
        let key = keys::step(&self.run, self.role);
        self.put(&key, wire::encode(&pb::StepBundle { items }))?;
        match self.copies.as_ref() {
            Some(copies) => copies.push(payload, last),
            None => Ok(()),
        }
    }
}
