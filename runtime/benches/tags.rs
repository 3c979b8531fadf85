//! The cost of a secured run's tags per step (`cargo bench -p runtime --bench tags`).
//!
//! One communication step of the paper scenario publishes three step messages (plant,
//! observer, controller outputs); each is tagged once for the four roles and checked by three
//! receivers (two participants and the recording orchestrator). This times that work, summed
//! over the four processes, against what an unsecured run does instead (encode nothing, compare
//! the envelope's bytes), and in the same run a loopback UDP round trip: the probe that tells a
//! fast machine state from a slow one, and the scale of one step's transport cost.

use std::net::UdpSocket;
use std::time::Instant;

use protocol::wire::{self, keys, pb, Role};
use runtime::tags::{MessageKeys, KEY_BYTES};

const ROLES: [Role; 4] = [
    Role::Plant,
    Role::Observer,
    Role::Controller,
    Role::Orchestrator,
];
const STEPS: usize = 20_000;
const REPETITIONS: usize = 7;

fn keys_of(role: Role) -> MessageKeys {
    let pair = |s: Role, r: Role| {
        let mut k = [0x5au8; KEY_BYTES];
        k[0] = s as u8;
        k[1] = r as u8;
        k
    };
    let send: Vec<_> = ROLES.iter().map(|r| (*r, pair(role, *r))).collect();
    let receive: Vec<_> = ROLES.iter().map(|r| (*r, pair(*r, role))).collect();
    MessageKeys::new(role, &send, &receive)
}

/// The three step messages of step k, as the participants encode them.
fn step_messages(run: &str, k: u64) -> [(String, Role, [Role; 3], Vec<u8>); 3] {
    let t = k as f64 * 1e-3;
    let plant = wire::encode(&pb::PlantOutput {
        step: k,
        t,
        position: 1.0,
        stiffness: 3500.0,
        force: 100.0,
        state: vec![0.01, 0.2, 0.02, 0.3],
        measurement: vec![100.0],
        actuator_force: Some(1.0),
    });
    let observer = wire::encode(&pb::ObserverOutput {
        step: k,
        t,
        estimate: vec![0.01, 0.2, 0.02, 0.3],
    });
    let controller = wire::encode(&pb::ControllerOutput {
        step: k,
        t,
        actuation: 1.5,
        integral: 0.1,
    });
    use Role::*;
    [
        (
            keys::output(run, Plant),
            Plant,
            [Observer, Controller, Orchestrator],
            plant,
        ),
        (
            keys::output(run, Observer),
            Observer,
            [Controller, Plant, Orchestrator],
            observer,
        ),
        (
            keys::output(run, Controller),
            Controller,
            [Plant, Observer, Orchestrator],
            controller,
        ),
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// µs per step of the secured envelope work (tag, encode, decode, verify), summed over the
/// processes.
fn secured(run: &str, all: &[MessageKeys]) -> f64 {
    let key_of = |r: Role| &all[ROLES.iter().position(|x| *x == r).unwrap_or_default()];
    let started = Instant::now();
    let mut accepted = 0usize;
    for k in 0..STEPS as u64 {
        for (key, sender, receivers, payload) in step_messages(run, k) {
            let envelope = wire::encode(&pb::Envelope {
                protocol_version: wire::PROTOCOL_VERSION,
                run_id: run.into(),
                to: String::new(),
                tags: key_of(sender).tag(&key, "", &payload),
            });
            for r in receivers {
                let e: pb::Envelope = wire::decode(&envelope).unwrap_or_default();
                if e.run_id == run && key_of(r).verify(&key, &e.to, &payload, &e.tags) {
                    accepted += 1;
                }
            }
        }
    }
    assert_eq!(accepted, 9 * STEPS, "a genuine message was refused");
    started.elapsed().as_secs_f64() * 1e6 / STEPS as f64
}

/// µs per step of the unsecured envelope work: the same messages, the envelope compared.
fn unsecured(run: &str) -> f64 {
    let expected = wire::envelope(run, "");
    let started = Instant::now();
    let mut accepted = 0usize;
    for k in 0..STEPS as u64 {
        for (_, _, receivers, payload) in step_messages(run, k) {
            let attachment = std::hint::black_box(expected.clone());
            for _ in receivers {
                if wire::open_envelope(Some(&attachment), &expected, run).is_ok() {
                    accepted += payload.len().min(1);
                }
            }
        }
    }
    assert_eq!(accepted, 9 * STEPS);
    started.elapsed().as_secs_f64() * 1e6 / STEPS as f64
}

/// µs per loopback UDP round trip (an echo thread), median of 2000.
fn udp_round_trip() -> std::io::Result<f64> {
    let echo = UdpSocket::bind("127.0.0.1:0")?;
    let address = echo.local_addr()?;
    let thread = std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        while let Ok((n, from)) = echo.recv_from(&mut buf) {
            if n == 1 && buf[0] == 0xff {
                break;
            }
            let _ = echo.send_to(&buf[..n], from);
        }
    });
    let socket = UdpSocket::bind("127.0.0.1:0")?;
    socket.connect(address)?;
    let mut buf = [0u8; 64];
    let mut times = Vec::new();
    for _ in 0..2000 {
        let t = Instant::now();
        socket.send(&[1u8; 32])?;
        socket.recv(&mut buf)?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    socket.send(&[0xff])?;
    let _ = thread.join();
    Ok(median(times))
}

fn main() -> std::io::Result<()> {
    let run = "bench";
    let all: Vec<MessageKeys> = ROLES.iter().map(|r| keys_of(*r)).collect();
    let probe_before = udp_round_trip()?;
    let secured_us = median((0..REPETITIONS).map(|_| secured(run, &all)).collect());
    let unsecured_us = median((0..REPETITIONS).map(|_| unsecured(run)).collect());
    let probe_after = udp_round_trip()?;
    println!(
        "per step (3 messages, 4 tags each, 9 checks; summed over the 4 processes), median of \
         {REPETITIONS} x {STEPS} steps:"
    );
    println!("  secured envelope work    {secured_us:8.2} us");
    println!("  unsecured envelope work  {unsecured_us:8.2} us");
    let cost = secured_us - unsecured_us;
    println!("  secured cost             {cost:8.2} us");
    // Both probes, not their mean: the machine's speed can change between them.
    for (when, probe) in [("before", probe_before), ("after", probe_after)] {
        println!(
            "  loopback UDP round trip {when:<6} {probe:8.2} us: secured cost / round trip {:.2}",
            cost / probe
        );
    }
    Ok(())
}
