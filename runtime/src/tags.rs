//! Authentication tags of a secured run (docs/SECURITY.md): every message carries, beside its
//! payload, one HMAC-SHA-256 tag per receiving role, keyed by the sender -> receiver pair. A
//! receiver checks the tag addressed to it before it uses the message, so a peer that holds one
//! role's credentials (and so that role's pair keys) cannot produce a message another role
//! takes from a third: the observer's keys do not make actuator commands the plant accepts.
//!
//! The keys come from the `<role>-keys.toml` file `orchestrator certs` writes, named in the
//! role's Zenoh configuration under `metadata/pac/message_keys`. Unsecured runs have no keys:
//! their envelope and its bytes are unchanged.

use std::path::{Path, PathBuf};

use protocol::wire::{self, pb, Role};
use ring::hmac;
use serde::Deserialize;

use crate::RuntimeError;

/// Where a Zenoh configuration names the message keys file.
pub const CONFIG_KEY: &str = "metadata/pac/message_keys";

/// The four roles that send and receive, in the order of their wire value.
const ROLES: [Role; 4] = [
    Role::Plant,
    Role::Observer,
    Role::Controller,
    Role::Orchestrator,
];

/// One role's pair keys: what it tags its messages with (by receiver) and what it checks the
/// messages it receives with (by sender). A role is its own receiver too: Zenoh delivers a
/// session's own puts to its subscriptions (the orchestrator's audit, a participant's failures).
pub struct MessageKeys {
    role: Role,
    send: Vec<(Role, hmac::Key)>,
    receive: Vec<(Role, hmac::Key)>,
}

impl std::fmt::Debug for MessageKeys {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never the keys themselves.
        f.debug_struct("MessageKeys")
            .field("role", &self.role.name())
            .finish_non_exhaustive()
    }
}

/// The file as written: `role = "plant"`, then `[send]` and `[receive]`, each role name = 64
/// hex digits (32 bytes).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeysFile {
    role: String,
    send: std::collections::BTreeMap<String, String>,
    receive: std::collections::BTreeMap<String, String>,
}

/// Bytes of one pair key.
pub const KEY_BYTES: usize = 32;

fn role_named(name: &str) -> Option<Role> {
    ROLES.into_iter().find(|r| r.name() == name)
}

impl MessageKeys {
    /// Keys of `role` from raw pair keys (as `orchestrator certs` makes them).
    pub fn new(
        role: Role,
        send: &[(Role, [u8; KEY_BYTES])],
        receive: &[(Role, [u8; KEY_BYTES])],
    ) -> MessageKeys {
        let key = |(r, k): &(Role, [u8; KEY_BYTES])| (*r, hmac::Key::new(hmac::HMAC_SHA256, k));
        MessageKeys {
            role,
            send: send.iter().map(key).collect(),
            receive: receive.iter().map(key).collect(),
        }
    }

    /// Reads the keys file of `role`; every error names the file and what is wrong in it.
    pub fn load(path: &Path, role: Role) -> Result<MessageKeys, RuntimeError> {
        let bad = |message: String| RuntimeError::Keys {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let file: KeysFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if file.role != role.name() {
            return Err(bad(format!(
                "role: `{}`, but this process is the {}: give each process its own role's file",
                file.role,
                role.name()
            )));
        }
        let table = |name: &str, entries: &std::collections::BTreeMap<String, String>| {
            let mut out = Vec::new();
            for (peer, hex_key) in entries {
                let peer_role = role_named(peer).ok_or_else(|| {
                    bad(format!(
                        "{name}.{peer}: not a role (allowed: plant, observer, controller, \
                         orchestrator)"
                    ))
                })?;
                let bytes: [u8; KEY_BYTES] = hex::decode(hex_key)
                    .ok()
                    .and_then(|b| b.try_into().ok())
                    .ok_or_else(|| {
                        bad(format!(
                            "{name}.{peer}: allowed is {} hex digits ({KEY_BYTES} bytes)",
                            2 * KEY_BYTES
                        ))
                    })?;
                out.push((peer_role, bytes));
            }
            if out.len() != ROLES.len() {
                return Err(bad(format!(
                    "[{name}]: needs a key for each of plant, observer, controller, orchestrator"
                )));
            }
            Ok(out)
        };
        let send = table("send", &file.send)?;
        let receive = table("receive", &file.receive)?;
        Ok(MessageKeys::new(role, &send, &receive))
    }

    /// The keys file a Zenoh configuration file names, if any (the configuration of a secured
    /// run), read for `role`.
    pub fn from_config(
        config: &zenoh::Config,
        config_path: &Path,
        role: Role,
    ) -> Result<Option<MessageKeys>, RuntimeError> {
        let Ok(json) = config.get_json("metadata") else {
            return Ok(None);
        };
        let value: serde_json::Value =
            serde_json::from_str(&json).map_err(|e| RuntimeError::Config {
                path: config_path.to_path_buf(),
                message: format!("metadata: {e}"),
            })?;
        let Some(named) = value.pointer("/pac/message_keys") else {
            return Ok(None);
        };
        let path = named
            .as_str()
            .map(PathBuf::from)
            .ok_or_else(|| RuntimeError::Config {
                path: config_path.to_path_buf(),
                message: format!("{CONFIG_KEY}: allowed is a file path (a string), got {named}"),
            })?;
        MessageKeys::load(&path, role).map(Some)
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The tags of one outgoing message, one per receiving role.
    pub fn tag(&self, key: &str, to: &str, payload: &[u8]) -> Vec<pb::Tag> {
        let input = wire::tag_input(key, to, payload);
        self.send
            .iter()
            .map(|(receiver, k)| pb::Tag {
                receiver: *receiver as i32,
                mac: hmac::sign(k, &input).as_ref().to_vec(),
            })
            .collect()
    }

    /// Whether an incoming message carries a valid tag for this role from the sender its key
    /// names (constant-time comparison).
    pub fn verify(&self, key: &str, to: &str, payload: &[u8], tags: &[pb::Tag]) -> bool {
        let Some(sender) = wire::sender_of(key) else {
            return false;
        };
        let Some((_, k)) = self.receive.iter().find(|(r, _)| *r == sender) else {
            return false;
        };
        let mine = self.role as i32;
        let Some(tag) = tags.iter().find(|t| t.receiver == mine) else {
            return false;
        };
        hmac::verify(k, &wire::tag_input(key, to, payload), &tag.mac).is_ok()
    }
}
