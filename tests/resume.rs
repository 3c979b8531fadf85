//! Checkpoint and resume: a run recorded with `--checkpoint-every` continues from any of its
//! checkpoints, in-process or distributed, and the resumed run's messages from that step on are
//! the uninterrupted run's, byte for byte; the checkpoints themselves are the same bytes in both
//! modes. A step that is not a checkpoint, a recording without any and a broken file are
//! refused with exit 2.

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use common::{repo, run};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");
/// The paper scenario: h = 1 ms, 5000 steps.
const H_NS: u64 = 1_000_000;
const CHECKPOINTS: [&str; 3] = [
    "/checkpoint/plant",
    "/checkpoint/observer",
    "/checkpoint/controller",
];
/// Everything a run records per step (the handshake and the URDF are not per step).
const PER_STEP: [&str; 9] = [
    "/plant/out",
    "/observer/out",
    "/controller/out",
    "/checkpoint/plant",
    "/checkpoint/observer",
    "/checkpoint/controller",
    "/scene",
    "/tf",
    "/reference",
];

/// topic -> (log_time, data) in file order.
fn messages(path: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    out
}

/// The messages of `topic` at step `from` and later.
fn from_step(
    all: &BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    topic: &str,
    from: u64,
) -> Vec<(u64, Vec<u8>)> {
    all.get(topic)
        .map(|v| {
            v.iter()
                .filter(|(t, _)| *t >= from * H_NS)
                .cloned()
                .collect()
        })
        .unwrap_or_default()
}

fn paper() -> String {
    repo()
        .join("scenarios/paper.toml")
        .to_str()
        .unwrap()
        .to_string()
}

fn orchestrator(dir: &Path, args: &[&str]) -> common::Outcome {
    run(Path::new(BIN), dir, args)
}

/// Resumes `full` at step `k` (extra arguments `extra`) into `out` and checks that every per-step
/// channel of `out` is `full`'s from step k on, and nothing before k is there.
fn resume_matches(dir: &Path, full: &str, k: u64, out: &str, extra: &[&str]) {
    resume_matches_of(dir, full, 5000, k, out, extra)
}

/// [`resume_matches`] for a run of `steps` steps.
fn resume_matches_of(dir: &Path, full: &str, steps: u64, k: u64, out: &str, extra: &[&str]) {
    let step = k.to_string();
    let mut args = vec!["resume", full, "--from-step", &step, "--record", out];
    args.extend(extra);
    let o = orchestrator(dir, &args);
    assert!(o.status.success(), "{}{}", o.stdout, o.stderr);
    assert!(
        o.stdout
            .contains(&format!("resumed at step {k} of {steps}")),
        "{}",
        o.stdout
    );
    let (a, b) = (messages(&dir.join(full)), messages(&dir.join(out)));
    for topic in PER_STEP {
        let expected = from_step(&a, topic, k);
        assert!(
            !expected.is_empty(),
            "{topic}: nothing from step {k} in {full}"
        );
        let got = b.get(topic).cloned().unwrap_or_default();
        assert_eq!(
            got.len(),
            expected.len(),
            "{topic}: message count from step {k}"
        );
        assert!(
            got == expected,
            "{topic}: the resumed run differs from {full}"
        );
    }
    assert_eq!(b["/plant/out"].len() as u64, steps + 1 - k);
    let inspect = orchestrator(dir, &["inspect", out]);
    assert!(
        inspect.stdout.contains("metadata resume") && inspect.stdout.contains("complete, indexed"),
        "{}",
        inspect.stdout
    );
}

#[test]
fn an_in_process_run_resumes_from_a_checkpoint_byte_for_byte() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = paper();
    let o = orchestrator(
        d,
        &[
            "run",
            &s,
            "--in-process",
            "--checkpoint-every",
            "1000",
            "--record",
            "full.mcap",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", o.stderr);
    let full = messages(&d.join("full.mcap"));
    for topic in CHECKPOINTS {
        let steps: Vec<u64> = full[topic].iter().map(|(t, _)| t / H_NS).collect();
        assert_eq!(steps, [1000, 2000, 3000, 4000], "{topic}");
    }
    // Checkpointing records more, never different: the step channels equal a plain run's.
    let o = orchestrator(
        d,
        &[
            "run",
            &s,
            "--in-process",
            "--record",
            "plain.mcap",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", o.stderr);
    let plain = messages(&d.join("plain.mcap"));
    for topic in ["/plant/out", "/observer/out", "/controller/out", "/scene"] {
        assert!(
            plain[topic] == full[topic],
            "{topic} changed by checkpointing"
        );
    }
    assert!(!plain.contains_key("/checkpoint/plant"));

    resume_matches(d, "full.mcap", 2000, "resumed.mcap", &[]);
    // The resumed recording is a recording of its own: it replays (from its first checkpoint).
    let replay = orchestrator(d, &["replay", "resumed.mcap"]);
    assert!(
        replay.status.success(),
        "{}{}",
        replay.stdout,
        replay.stderr
    );
    assert!(
        replay.stdout.contains("identical: 9003 step messages"),
        "{}",
        replay.stdout
    );
}

#[test]
fn a_distributed_run_checkpoints_as_in_process_and_resumes_byte_for_byte() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = paper();
    for (out, mode) in [("d.mcap", None), ("i.mcap", Some("--in-process"))] {
        let mut args = vec![
            "run",
            &s,
            "--checkpoint-every",
            "1500",
            "--record",
            out,
            "--quiet",
        ];
        args.extend(mode);
        let o = orchestrator(d, &args);
        assert!(o.status.success(), "{out}: {}", o.stderr);
    }
    let (dist, inproc) = (messages(&d.join("d.mcap")), messages(&d.join("i.mcap")));
    for topic in PER_STEP {
        assert!(
            dist[topic] == inproc[topic],
            "{topic} differs between the modes"
        );
    }
    assert_eq!(dist["/checkpoint/observer"].len(), 3);

    // Resumed in the recorded (distributed) mode, then forced in-process: the same bytes.
    resume_matches(d, "d.mcap", 3000, "rd.mcap", &[]);
    resume_matches(d, "d.mcap", 1500, "ri.mcap", &["--in-process"]);
    let mode = orchestrator(
        d,
        &[
            "resume",
            "d.mcap",
            "--from-step",
            "4500",
            "--record",
            "x.mcap",
        ],
    );
    assert!(
        mode.stdout.contains("distributed"),
        "{}{}",
        mode.stdout,
        mode.stderr
    );
}

#[test]
fn only_checkpoint_steps_of_a_readable_recording_resume() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = paper();
    let o = orchestrator(
        d,
        &[
            "run",
            &s,
            "--in-process",
            "--checkpoint-every",
            "1000",
            "--record",
            "c.mcap",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", o.stderr);
    let refused = |args: &[&str], needle: &str| {
        let o = orchestrator(d, args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}{}",
            o.stdout,
            o.stderr
        );
        assert!(o.stderr.contains(needle), "{args:?}: {}", o.stderr);
        assert!(!d.join("out.mcap").exists(), "{args:?} wrote a recording");
    };
    refused(
        &[
            "resume",
            "c.mcap",
            "--from-step",
            "1500",
            "--record",
            "out.mcap",
        ],
        "c.mcap: no checkpoint at step 1500; checkpoints at steps 1000, 2000, 3000, 4000",
    );
    let o = orchestrator(
        d,
        &[
            "run",
            &s,
            "--in-process",
            "--record",
            "none.mcap",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", o.stderr);
    refused(
        &[
            "resume",
            "none.mcap",
            "--from-step",
            "1000",
            "--record",
            "out.mcap",
        ],
        "none.mcap: no checkpoint at step 1000: the recording has none",
    );
    // A truncated file: what was readable holds no checkpoint (or not even the scenario).
    let bytes = fs::read(d.join("c.mcap")).unwrap();
    fs::write(d.join("cut.mcap"), &bytes[..bytes.len() / 20]).unwrap();
    refused(
        &[
            "resume",
            "cut.mcap",
            "--from-step",
            "1000",
            "--record",
            "out.mcap",
        ],
        "cut.mcap:",
    );
    fs::write(d.join("foreign.mcap"), b"not a recording at all").unwrap();
    refused(
        &[
            "resume",
            "foreign.mcap",
            "--from-step",
            "1000",
            "--record",
            "out.mcap",
        ],
        "foreign.mcap: no scenario metadata (not a pac recording?)",
    );
    refused(
        &[
            "resume",
            "missing.mcap",
            "--from-step",
            "1000",
            "--record",
            "out.mcap",
        ],
        "missing.mcap",
    );
}

#[test]
fn a_finite_element_plant_checkpoints_and_resumes_distributed() {
    // Its state (~116 KB) is more than the low-latency transport carries in one message: the
    // local run takes the queued transport for it, and the bytes stay the in-process ones.
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = repo().join("scenarios/fe-active-300kmh.toml");
    let s = s.to_str().unwrap();
    for (out, mode) in [("fe.mcap", None), ("fe-i.mcap", Some("--in-process"))] {
        let mut args = vec![
            "run",
            s,
            "--checkpoint-every",
            "1200",
            "--record",
            out,
            "--quiet",
        ];
        args.extend(mode);
        let o = orchestrator(d, &args);
        assert!(o.status.success(), "{out}: {}", o.stderr);
    }
    let (dist, inproc) = (messages(&d.join("fe.mcap")), messages(&d.join("fe-i.mcap")));
    for topic in PER_STEP {
        assert!(
            dist[topic] == inproc[topic],
            "{topic} differs between the modes"
        );
    }
    assert!(dist["/checkpoint/plant"][0].1.len() > 64 * 1024);
    resume_matches_of(d, "fe.mcap", 3600, 2400, "fe-r.mcap", &[]);
}
