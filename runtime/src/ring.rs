//! The raw ring: the floor of a distributed step. Three processes forward a small message
//! around a ring (as plant → observer → controller → plant do once per step), on the same
//! transport settings as a run, with no computation.

use std::time::Instant;

use crate::{Link, RuntimeError, ZenohArgs};
use protocol::wire::Role;

/// Payload size of a ring message, bytes (about a PlantOutput).
pub const RING_PAYLOAD: usize = 64;

fn input(run: &str, index: usize) -> String {
    format!("pac/{run}/ring/in/{index}")
}

fn ready(run: &str, index: usize) -> String {
    format!("pac/{run}/ring/ready/{index}")
}

/// The key on which node 0 publishes the measured rate (8-byte little-endian f64, rounds/s).
pub fn result_key(run: &str) -> String {
    format!("pac/{run}/ring/result")
}

/// Runs ring node `index` of `nodes` for `warmup` + `rounds` rounds. Node 0 injects the message,
/// times the `rounds` after the warm-up, and publishes the rate.
pub fn node(
    args: &ZenohArgs,
    index: usize,
    nodes: usize,
    warmup: u64,
    rounds: u64,
) -> Result<(), RuntimeError> {
    let mut link = Link::open(args, Role::Unspecified)?;
    let run = args.run.clone();
    let (me, next) = (input(&run, index), input(&run, (index + 1) % nodes));
    link.subscribe(&me)?;
    link.watch_liveliness(&format!("pac/{run}/ring/ready/*"))?;
    link.declare_token(&ready(&run, index))?;
    let all: Vec<String> = (0..nodes).map(|i| ready(&run, i)).collect();
    let timeout = link.timeout;
    link.wait_tokens(&all, "the other ring nodes", timeout)?;
    let mut payload = vec![0u8; RING_PAYLOAD];
    let total = warmup + rounds;
    let mut start = Instant::now();
    for round in 0..total {
        if index == 0 {
            if round == warmup {
                start = Instant::now();
            }
            payload[..8].copy_from_slice(&round.to_le_bytes());
            link.put(&next, payload.clone())?;
            link.next(&me, "the ring message")?;
        } else {
            let bytes = link.next(&me, "the ring message")?;
            link.put(&next, bytes)?;
        }
    }
    if index == 0 {
        let rate = rounds as f64 / start.elapsed().as_secs_f64();
        link.put(&result_key(&run), rate.to_le_bytes().to_vec())?;
    }
    // Stay until the bench process has the result: it ends the ring by closing its session.
    let _ = link.wait_terminate();
    link.close();
    Ok(())
}
