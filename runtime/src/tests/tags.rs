//! Authentication tags: what a role's keys can and cannot produce, the keys file's errors, and
//! a secured Link on loopback that drops a forged message and takes the genuine one.

use std::path::{Path, PathBuf};
use std::time::Duration;

use protocol::wire::{self, keys, pb, Rejection, Role};
use zenoh::Wait;

use crate::tags::{MessageKeys, KEY_BYTES};
use crate::{Link, RuntimeError, ZenohArgs};

const ROLES: [Role; 4] = [
    Role::Plant,
    Role::Observer,
    Role::Controller,
    Role::Orchestrator,
];

/// A distinct key for each ordered pair (sender, receiver).
fn pair_key(sender: Role, receiver: Role) -> [u8; KEY_BYTES] {
    let mut k = [0u8; KEY_BYTES];
    k[0] = sender as u8;
    k[1] = receiver as u8;
    k[2] = 0xa5;
    k
}

fn keys_of(role: Role) -> MessageKeys {
    let send: Vec<_> = ROLES.iter().map(|r| (*r, pair_key(role, *r))).collect();
    let receive: Vec<_> = ROLES.iter().map(|r| (*r, pair_key(*r, role))).collect();
    MessageKeys::new(role, &send, &receive)
}

#[test]
fn a_tag_is_taken_only_from_its_sender_for_its_receiver_over_the_same_bytes() {
    let (controller, plant, observer) = (
        keys_of(Role::Controller),
        keys_of(Role::Plant),
        keys_of(Role::Observer),
    );
    let key = keys::output("r1", Role::Controller);
    let payload = b"u at step 7".to_vec();
    let tags = controller.tag(&key, "", &payload);
    assert_eq!(tags.len(), 4);
    assert!(plant.verify(&key, "", &payload, &tags));
    assert!(observer.verify(&key, "", &payload, &tags));
    // Another payload, key (another run or role), or addressee under the same tags.
    assert!(!plant.verify(&key, "", b"u at step 8", &tags));
    assert!(!plant.verify(&keys::output("r2", Role::Controller), "", &payload, &tags));
    assert!(!plant.verify(&key, "someone", &payload, &tags));
    // The observer's keys cannot make a controller -> plant tag: its tags for the plant are
    // keyed observer -> plant, and the plant checks a controller key with controller -> plant.
    let forged = observer.tag(&key, "", &payload);
    assert!(!plant.verify(&key, "", &payload, &forged));
    // Nor can the observer pass its own tag (for the observer) off as the plant's.
    let relabelled: Vec<pb::Tag> = tags
        .iter()
        .filter(|t| t.receiver == Role::Observer as i32)
        .map(|t| pb::Tag {
            receiver: Role::Plant as i32,
            mac: t.mac.clone(),
        })
        .collect();
    assert!(!plant.verify(&key, "", &payload, &relabelled));
    // No tags, a truncated tag, a key that names no sender.
    assert!(!plant.verify(&key, "", &payload, &[]));
    let mut short = tags.clone();
    for t in &mut short {
        t.mac.truncate(16);
    }
    assert!(!plant.verify(&key, "", &payload, &short));
    assert!(!plant.verify("pac/r1/ring/0", "", &payload, &tags));
    // The orchestrator's messages: control and an Instantiate addressed to one session.
    let orchestrator = keys_of(Role::Orchestrator);
    let instantiate = keys::instantiate("r1", Role::Plant);
    let tags = orchestrator.tag(&instantiate, "zid1", b"scenario");
    assert!(plant.verify(&instantiate, "zid1", b"scenario", &tags));
    assert!(!plant.verify(&instantiate, "zid2", b"scenario", &tags));
    let forged = plant.tag(&instantiate, "zid1", b"scenario");
    assert!(!observer.verify(&instantiate, "zid1", b"scenario", &forged));
}

fn write_keys(dir: &Path, role: Role, edit: impl Fn(String) -> String) -> PathBuf {
    let mut text = format!("role = \"{}\"\n[send]\n", role.name());
    for r in ROLES {
        text.push_str(&format!(
            "{} = \"{}\"\n",
            r.name(),
            hex::encode(pair_key(role, r))
        ));
    }
    text.push_str("[receive]\n");
    for r in ROLES {
        text.push_str(&format!(
            "{} = \"{}\"\n",
            r.name(),
            hex::encode(pair_key(r, role))
        ));
    }
    let path = dir.join(format!("{}-keys.toml", role.name()));
    std::fs::write(&path, edit(text)).unwrap();
    path
}

#[test]
fn a_bad_keys_file_is_refused_naming_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_keys(dir.path(), Role::Plant, |t| t);
    assert!(MessageKeys::load(&good, Role::Plant).is_ok());
    let refused = |path: &Path, role: Role, expect: &str| match MessageKeys::load(path, role) {
        Err(e @ RuntimeError::Keys { .. }) => {
            let text = e.to_string();
            assert!(text.contains(&path.display().to_string()), "{text}");
            assert!(text.contains(expect), "{text}");
            assert_eq!(crate::exit_code(&e), 2);
        }
        other => panic!("{}: {other:?}", path.display()),
    };
    refused(&good, Role::Observer, "role");
    let short = write_keys(dir.path(), Role::Plant, |t| t.replacen("\"0", "\"", 1));
    refused(&short, Role::Plant, "64 hex digits");
    let unknown = write_keys(dir.path(), Role::Plant, |t| {
        t.replacen("observer =", "rogue =", 1)
    });
    refused(&unknown, Role::Plant, "send.rogue: not a role");
    let missing = write_keys(dir.path(), Role::Plant, |t| {
        t.lines()
            .filter(|l| !l.starts_with("controller"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    refused(&missing, Role::Plant, "needs a key for each");
    refused(&dir.path().join("absent.toml"), Role::Plant, "No such file");
}

/// A loopback session configuration naming a keys file, as `orchestrator certs` writes it.
fn secured_args(dir: &Path, role: Role, run: &str, port: u16, dial: bool) -> ZenohArgs {
    let keys = write_keys(dir, role, |t| t);
    let config = dir.join(format!("{}.json5", role.name()));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let (listen, connect) = if dial {
        (Vec::new(), vec![endpoint])
    } else {
        (vec![endpoint], Vec::new())
    };
    std::fs::write(
        &config,
        serde_json::json!({
            "mode": "peer",
            "scouting": { "multicast": { "enabled": false } },
            "metadata": { "pac": { "message_keys": keys } },
        })
        .to_string(),
    )
    .unwrap();
    ZenohArgs {
        run: run.into(),
        zenoh_config: Some(config),
        listen,
        connect,
        timeout: 10.0,
        ..ZenohArgs::default()
    }
}

pub(super) fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap()
}

#[test]
fn a_secured_link_drops_a_forged_actuator_command_and_takes_the_genuine_one() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let run = "secured";
    let mut plant = Link::open(
        &secured_args(dir.path(), Role::Plant, run, port, false),
        Role::Plant,
    )
    .unwrap();
    assert!(plant.is_secured());
    let key = keys::output(run, Role::Controller);
    let observed = keys::output(run, Role::Observer);
    plant.subscribe(&key).unwrap();
    plant.subscribe(&observed).unwrap();
    let mut controller = Link::open(
        &secured_args(dir.path(), Role::Controller, run, port, true),
        Role::Controller,
    )
    .unwrap();
    // A peer with the observer's keys, publishing on the controller's key.
    let mut observer = Link::open(
        &secured_args(dir.path(), Role::Observer, run, port, true),
        Role::Observer,
    )
    .unwrap();
    for link in [&controller, &observer] {
        link.wait_subscriber(&key, Duration::from_secs(10)).unwrap();
    }
    observer
        .wait_subscriber(&observed, Duration::from_secs(10))
        .unwrap();
    // Forged: the observer's own tags; an unsecured envelope; a genuine envelope copied onto
    // another payload. Then the genuine message.
    observer
        .put(&key, b"forged by the observer".to_vec())
        .unwrap();
    let session = observer.session().clone();
    session
        .put(key.clone(), b"no tags".to_vec())
        .attachment(wire::envelope(run, ""))
        .express(true)
        .wait()
        .unwrap();
    let genuine = b"u = 12 N".to_vec();
    let copied = wire::encode(&pb::Envelope {
        protocol_version: wire::PROTOCOL_VERSION,
        run_id: run.into(),
        to: String::new(),
        tags: keys_of(Role::Controller).tag(&key, "", &genuine),
    });
    session
        .put(key.clone(), b"u = 9999 N".to_vec())
        .attachment(copied)
        .express(true)
        .wait()
        .unwrap();
    // The observer's own output, genuine: it arrives after the three forgeries of its session.
    observer.put(&observed, b"estimate".to_vec()).unwrap();
    controller.put(&key, genuine.clone()).unwrap();
    assert_eq!(plant.next(&key, "the actuator command").unwrap(), genuine);
    assert_eq!(plant.next(&observed, "the estimate").unwrap(), b"estimate");
    assert_eq!(plant.rejected()[Rejection::Unauthenticated.index()], 3);
    assert_eq!(
        plant.try_next(&key).unwrap(),
        None,
        "a forgery was delivered"
    );
    for link in [plant, controller, observer] {
        link.close();
    }
}
