//! Liveliness: the tokens that say who is up, subscribed and started, and the guard that
//! turns a guarded token's withdrawal into the loss of its participant.

use std::time::Duration;

use protocol::wire::{keys, Role};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::{zerr, Incoming, Link, RuntimeError, Session};

impl Link {
    /// Follows the liveliness tokens under a key expression (including those already present).
    pub fn watch_liveliness(&mut self, key: &str) -> Result<(), RuntimeError> {
        let session = self.session.clone();
        self.watch_liveliness_on(&session, key)
    }

    /// [`Link::watch_liveliness`] of the participant services' tokens: on the services'
    /// session if the link has one ([`Link::reach_services_on`]), else on its own.
    pub fn watch_services(&mut self, key: &str) -> Result<(), RuntimeError> {
        let session = self
            .services
            .clone()
            .unwrap_or_else(|| self.session.clone());
        self.watch_liveliness_on(&session, key)
    }

    fn watch_liveliness_on(&mut self, session: &Session, key: &str) -> Result<(), RuntimeError> {
        let tx = self.tx.clone();
        let sub = session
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

    /// Tokens that appeared since the last call, in order of arrival.
    pub fn take_fresh_tokens(&mut self) -> Vec<String> {
        std::mem::take(&mut self.fresh)
    }

    /// The present tokens matching `prefix` (e.g. every session claiming a role), first come
    /// first.
    pub fn live_under(&self, prefix: &str) -> Vec<String> {
        self.live_order
            .iter()
            .filter(|k| k.starts_with(prefix))
            .cloned()
            .collect()
    }

    /// As [`Link::wait_any`], but also returns (true) as soon as a session claims one of
    /// `unclaimed` roles, or a service of one of them appears (when the link watches
    /// `pac/services/**`): a participant a service has just started for the run, or a service
    /// the first Instantiate could not reach yet, is sent it again at once instead of after
    /// the retry interval.
    pub fn wait_any_or_claim(
        &mut self,
        keys: &[String],
        unclaimed: &[Role],
        timeout: Duration,
    ) -> Result<bool, RuntimeError> {
        let services = |link: &Link, r: &Role| {
            link.live_under(&format!("pac/services/{}/", r.name()))
                .len()
        };
        let seen: Vec<usize> = unclaimed.iter().map(|r| services(self, r)).collect();
        let has = |link: &Link| {
            keys.iter()
                .any(|k| link.pending.get(k).is_some_and(|q| !q.is_empty()))
                || unclaimed
                    .iter()
                    .zip(&seen)
                    .any(|(r, n)| !link.claims(*r).is_empty() || services(link, r) > *n)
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

    /// Whether a liveliness token is currently present.
    pub fn is_live(&self, key: &str) -> bool {
        self.live.contains(key)
    }
}
