//! The participant's side of the handshake: announce, instantiation, Ready, start, terminate.

use std::time::{Duration, Instant};

use protocol::wire::{self, keys, pb, Instantiation, Role};

use crate::{host_name, Link, RuntimeError};

impl Link {
    /// Announces a participant: its liveliness token and the instantiation subscription.
    pub fn announce(&mut self) -> Result<(), RuntimeError> {
        let run = self.run.clone();
        self.subscribe(&keys::instantiate(&run, self.role))?;
        self.watch_liveliness(&keys::subscribed_any(&run))?;
        let id = self.id.clone();
        self.declare_token(&keys::alive(&run, self.role, &id))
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
            self.await_refusal_read();
            return Err(RuntimeError::Version {
                role: Role::Orchestrator,
                us: self.role,
                theirs: message.protocol_version,
                ours: self.version,
            });
        }
        match Instantiation::from_message(&message) {
            Ok(i) => Ok(i),
            Err(e) => {
                self.send_ready(&e.to_string())?;
                self.await_refusal_read();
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

    /// After answering a refusal, stays until the orchestrator has read it and left (its
    /// token gone; at most 5 s): leaving at once, the session's close could overtake the
    /// answer, and the orchestrator would report a participant that left instead of why.
    fn await_refusal_read(&mut self) {
        let key = keys::subscribed(&self.run, Role::Orchestrator);
        let limit = self.timeout.min(Duration::from_secs(5));
        let _ = self.wait_until("the orchestrator to read the refusal", limit, |link| {
            Ok(!link.live.contains(&key))
        });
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
                    self.start_stepping();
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
                    role: Role::Orchestrator,
                }) => return Ok(()),
                Err(e) => return Err(e),
                Ok(_) => {}
            }
        }
    }

    /// Answers the instantiation with a refusal (a Ready carrying `reason`, which the
    /// orchestrator reports by name) and returns the error this participant exits with.
    pub fn refuse(&mut self, reason: &str) -> RuntimeError {
        if let Err(e) = self.send_ready(reason) {
            tracing::warn!("could not send the refusal: {e}");
        }
        RuntimeError::Refused {
            role: self.role,
            reason: reason.to_string(),
        }
    }

    /// Publishes this participant's state at communication point `step` (its snapshot
    /// values); called only at the run's checkpoints, so a run without them pays nothing.
    pub fn publish_checkpoint(&mut self, step: u64, state: &[f64]) -> Result<(), RuntimeError> {
        let c = pb::Checkpoint {
            step,
            role: self.role as i32,
            state: wire::state_bytes(state),
        };
        let key = keys::checkpoint(&self.run, self.role);
        self.put(&key, wire::encode(&c))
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

    /// The present sessions claiming `role` (their `alive` token keys), first come first.
    pub fn claims(&self, role: Role) -> Vec<String> {
        let prefix = keys::alive_role(&self.run, role);
        self.live_under(prefix.trim_end_matches('*'))
    }

    /// Waits until every role in `roles` is claimed by some session.
    pub fn wait_claims(&mut self, roles: &[Role], timeout: Duration) -> Result<(), RuntimeError> {
        let result = self.wait_until("the participants' liveliness", timeout, |link| {
            Ok(roles.iter().all(|r| !link.claims(*r).is_empty()))
        });
        if let Err(RuntimeError::Timeout { what, seconds }) = result {
            let missing: Vec<&str> = roles
                .iter()
                .filter(|r| self.claims(**r).is_empty())
                .map(|r| r.name())
                .collect();
            return Err(RuntimeError::Timeout {
                what: format!("{what}; missing: {}", missing.join(", ")),
                seconds,
            });
        }
        result
    }
}
