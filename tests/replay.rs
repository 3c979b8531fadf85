//! Replay: a fresh recording re-runs byte for byte; one participant runs live against the
//! others' recorded messages and is compared with the recording; CSV and figures come back out
//! of a recording.

mod common;

use std::fs;
use std::path::Path;

use common::{repo, run};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

#[test]
fn a_fresh_recording_replays_byte_for_byte_and_a_changed_controller_is_caught() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(BIN, dir.path(), "paper.toml", "run.mcap", &[]);

    let same = run(Path::new(BIN), dir.path(), &["replay", "run.mcap"]);
    assert!(same.status.success(), "{}{}", same.stdout, same.stderr);
    assert!(
        same.stdout.contains("identical: 15003 step messages"),
        "{}",
        same.stdout
    );

    let live = run(
        Path::new(BIN),
        dir.path(),
        &["replay", "run.mcap", "--replace", "controller"],
    );
    assert!(live.status.success(), "{}{}", live.stdout, live.stderr);
    assert!(live.stdout.contains("identical: 5001"), "{}", live.stdout);

    // A controller redesigned for a faster decay rate: the same recorded inputs, other outputs.
    let text = fs::read_to_string(repo().join("scenarios/paper.toml")).unwrap();
    let changed = text.replacen("alpha = 10.0", "alpha = 12.0", 1);
    assert_ne!(changed, text);
    fs::write(dir.path().join("changed.toml"), changed).unwrap();
    let design = run(
        Path::new(BIN),
        dir.path(),
        &["design", "changed.toml", "--json", "changed.json"],
    );
    assert!(design.status.success(), "{}", design.stderr);
    let caught = run(
        Path::new(BIN),
        dir.path(),
        &[
            "replay",
            "run.mcap",
            "--replace",
            "controller",
            "--gains",
            "changed.json",
        ],
    );
    assert_eq!(
        caught.status.code(),
        Some(1),
        "{}{}",
        caught.stdout,
        caught.stderr
    );
    assert!(
        caught
            .stderr
            .contains("differs from the recording, first on /controller/out at step"),
        "{}",
        caught.stderr
    );
    assert!(
        caught.stdout.contains("recorded: ControllerOutput"),
        "{}",
        caught.stdout
    );
}

#[test]
fn the_plant_and_the_observer_replay_live_against_the_recording() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "run.mcap",
        &["--in-process"],
    );
    for role in ["plant", "observer"] {
        let o = run(
            Path::new(BIN),
            dir.path(),
            &["replay", "run.mcap", "--replace", role],
        );
        assert!(o.status.success(), "{role}: {}{}", o.stdout, o.stderr);
        assert!(o.stdout.contains("identical: 5001"), "{role}: {}", o.stdout);
    }
}

#[test]
fn csv_and_figures_come_back_out_of_a_recording() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "run.mcap",
        &["--in-process", "--csv", "run.csv"],
    );
    let e = run(
        Path::new(BIN),
        dir.path(),
        &["export", "run.mcap", "--csv", "back.csv"],
    );
    assert!(e.status.success(), "{}", e.stderr);
    let (a, b) = (
        fs::read(dir.path().join("run.csv")).unwrap(),
        fs::read(dir.path().join("back.csv")).unwrap(),
    );
    assert!(a == b, "the exported CSV differs from the run's");
    let p = run(
        Path::new(BIN),
        dir.path(),
        &["plot", "run.mcap", "--out", "figs"],
    );
    assert!(p.status.success(), "{}", p.stderr);
    let pngs: Vec<_> = fs::read_dir(dir.path().join("figs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    assert_eq!(pngs.len(), 6, "{pngs:?}");
    assert!(pngs.iter().all(|p| fs::metadata(p).unwrap().len() > 1000));
}

#[test]
fn a_file_that_is_not_a_recording_is_refused_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("junk.mcap"), b"not an mcap file").unwrap();
    for args in [
        &["replay", "junk.mcap"][..],
        &["export", "junk.mcap", "--csv", "out.csv"][..],
    ] {
        let o = run(Path::new(BIN), dir.path(), args);
        assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
        assert!(o.stderr.contains("junk.mcap"), "{}", o.stderr);
    }
    assert!(!dir.path().join("out.csv").exists());
}

#[test]
fn publish_waits_for_a_subscriber_and_delivers_every_step_message() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    common::record_run(
        BIN,
        dir.path(),
        "paper-200kmh.toml",
        "r.mcap",
        &["--in-process"],
    );
    let endpoint = format!("tcp/127.0.0.1:{}", common::free_port());
    // The publisher starts first and waits; the tool joins later.
    let publisher = common::start(
        Path::new(BIN),
        dir.path(),
        "publish",
        &[
            "replay",
            "r.mcap",
            "--publish",
            "--speed",
            "0",
            "--run",
            "live",
            "--listen",
            &endpoint,
            "--timeout",
            "60",
        ],
    );
    let script = repo().join("tests/python/subscribe.py");
    let tool = common::start(
        &common::python(),
        dir.path(),
        "subscribe",
        &[
            script.to_str().unwrap(),
            "--run",
            "live",
            "--connect",
            &endpoint,
            "--expect",
            "15003",
        ],
    );
    let published = publisher.finish();
    assert!(published.status.success(), "{}", published.stderr);
    assert!(
        published.stdout.contains("published 15003"),
        "{}",
        published.stdout
    );
    let got = tool.finish();
    assert!(got.status.success(), "{}", got.stderr);
    let line = got.stdout.lines().last().unwrap_or_default();
    let report: serde_json::Value = serde_json::from_str(line).unwrap();
    // Every message, in order: the last one of each participant is the recording's last.
    let bytes = fs::read(dir.path().join("r.mcap")).unwrap();
    let mut last = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        last.insert(m.channel.topic.clone(), m.data.into_owned());
    }
    for role in ["plant", "observer", "controller"] {
        let key = format!("pac/live/{role}/out");
        assert_eq!(report["counts"][&key], 5001, "{key}: {report}");
        let hex: String = last[&format!("/{role}/out")]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(report["last"][&key], hex, "{key}");
    }
}

/// The metadata record `name` of an MCAP file, read with the mcap crate.
fn metadata(path: &Path, name: &str) -> std::collections::BTreeMap<String, String> {
    let bytes = fs::read(path).unwrap();
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Metadata(m) = record.unwrap() {
            if m.name == name {
                return m.metadata;
            }
        }
    }
    panic!("{}: no `{name}` metadata", path.display());
}

/// The controller gains K (and K_actuator) of a design report.
fn gains_k(design_json: &str) -> Vec<f64> {
    let v: serde_json::Value = serde_json::from_str(design_json).unwrap();
    let c = &v["controller"];
    let mut k: Vec<f64> = c["K"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    k.extend(c["K_actuator"].as_f64());
    k
}

fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn a_recording_replays_identically_on_another_blas_kernel_and_the_resolve_is_reported() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::record_run(BIN, d, "paper.toml", "run.mcap", &[]);
    let recorded_kernel = metadata(&d.join("run.mcap"), "build")["blas_kernel"].clone();
    // An older x86-64 kernel than the default one (forcing a newer one can be illegal here).
    let other = if recorded_kernel.eq_ignore_ascii_case("prescott") {
        "Nehalem"
    } else {
        "Prescott"
    };
    let env = [("OPENBLAS_CORETYPE", other)];
    let with_kernel =
        |args: &[&str]| common::start_with_env(Path::new(BIN), d, "kernel", args, &env).finish();
    // Independently of the replay: the design solved with that kernel is not the recorded one,
    // but agrees to the solver's accuracy.
    let scenario = repo().join("scenarios/paper.toml");
    let solved = with_kernel(&["design", scenario.to_str().unwrap(), "--json", "o.json"]);
    assert!(solved.status.success(), "{}", solved.stderr);
    let recorded = gains_k(&metadata(&d.join("run.mcap"), "design")["json"]);
    let resolved = gains_k(&fs::read_to_string(d.join("o.json")).unwrap());
    let difference = relative_difference(&recorded, &resolved);
    eprintln!("K with kernel {other} vs {recorded_kernel}: {difference:.3e} relative");
    assert!(
        difference > 0.0 && difference < 1e-6,
        "{other} vs {recorded_kernel}: {difference:e}"
    );

    for mode in [&[][..], &["--in-process"][..]] {
        let mut args = vec!["replay", "run.mcap"];
        args.extend(mode);
        let same = with_kernel(&args);
        assert!(
            same.status.success(),
            "{mode:?}: {}{}",
            same.stdout,
            same.stderr
        );
        assert!(
            same.stdout.contains("identical: 15003 step messages"),
            "{mode:?}: {}",
            same.stdout
        );
        assert!(
            same.stdout.contains("within the tolerance 1e-6")
                && same.stdout.contains(&format!("{other} here")),
            "{mode:?}: {}",
            same.stdout
        );
    }
    // The live controller is instantiated with the recorded gains too.
    let live = with_kernel(&["replay", "run.mcap", "--replace", "controller"]);
    assert!(live.status.success(), "{}{}", live.stdout, live.stderr);
    assert!(live.stdout.contains("identical: 5001"), "{}", live.stdout);
    // Stepping with the design solved again shows its effect: other bits from step 1 on.
    let resolved_run = with_kernel(&["replay", "run.mcap", "--in-process", "--resolved-design"]);
    assert_eq!(
        resolved_run.status.code(),
        Some(1),
        "{}",
        resolved_run.stdout
    );
    assert!(
        resolved_run
            .stdout
            .contains("first on /controller/out at step 1"),
        "{}",
        resolved_run.stdout
    );
    // Resume steps with the recorded gains too: steps K..N equal the recording's.
    common::record_run(
        BIN,
        d,
        "paper.toml",
        "cp.mcap",
        &["--in-process", "--checkpoint-every", "2000"],
    );
    let resumed = with_kernel(&[
        "resume",
        "cp.mcap",
        "--from-step",
        "2000",
        "--record",
        "re.mcap",
    ]);
    assert!(
        resumed.status.success(),
        "{}{}",
        resumed.stdout,
        resumed.stderr
    );
    assert!(
        resumed.stdout.contains("within the tolerance"),
        "{}",
        resumed.stdout
    );
    let again = with_kernel(&["replay", "re.mcap"]);
    assert!(again.status.success(), "{}{}", again.stdout, again.stderr);
}

/// Copies a recording, replacing the controller gain K1 by `factor`·K1 in its /instantiate
/// message and in its design metadata.
fn with_scaled_k1(from: &Path, to: &Path, factor: f64) {
    use protocol::wire::{self, pb, Instantiation};
    let bytes = fs::read(from).unwrap();
    let mut writer = mcap::Writer::new(fs::File::create(to).unwrap()).unwrap();
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Metadata(mut m) = record.unwrap() {
            if m.name == "design" {
                let mut v: serde_json::Value = serde_json::from_str(&m.metadata["json"]).unwrap();
                let k1 = v["controller"]["K"][0].as_f64().unwrap();
                v["controller"]["K"][0] = serde_json::json!(k1 * factor);
                m.metadata.insert("json".into(), v.to_string());
            }
            writer.write_metadata(&m).unwrap();
        }
    }
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let mut message = message.unwrap();
        if message.channel.topic == "/instantiate" {
            let m: pb::Instantiate = wire::decode(&message.data).unwrap();
            let mut i = Instantiation::from_message(&m).unwrap();
            i.controller.k[0] *= factor;
            message.data = wire::encode(&i.to_message()).into();
        }
        writer.write(&message).unwrap();
    }
    writer.finish().unwrap();
}

#[test]
fn the_recorded_gains_are_the_ones_replayed() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::record_run(BIN, d, "paper.toml", "run.mcap", &["--in-process"]);
    with_scaled_k1(&d.join("run.mcap"), &d.join("edited.mcap"), 1.01);
    let o = run(
        Path::new(BIN),
        d,
        &["replay", "edited.mcap", "--record", "replayed.mcap"],
    );
    // The steps were recorded with the original K1, so the edited gains give other outputs;
    // and the recorded design is no longer what the scenario solves to.
    assert_eq!(o.status.code(), Some(1), "{}{}", o.stdout, o.stderr);
    assert!(o.stdout.contains("BEYOND the tolerance"), "{}", o.stdout);
    assert!(
        o.stdout.contains("first on /controller/out"),
        "{}",
        o.stdout
    );
    assert!(
        o.stderr.contains("is not the recorded design"),
        "{}",
        o.stderr
    );
    // The replay's own recording ran with the edited K1 (read back with the mcap crate).
    let replayed = fs::read(d.join("replayed.mcap")).unwrap();
    let original = fs::read(d.join("run.mcap")).unwrap();
    let k1 = |bytes: &[u8]| recorded_instantiation(bytes).controller.k[0];
    assert_eq!(k1(&replayed), k1(&original) * 1.01);
}

/// A recording's Instantiate, read with the mcap crate.
fn recorded_instantiation(bytes: &[u8]) -> protocol::wire::Instantiation {
    let m = mcap::MessageStream::new(bytes)
        .unwrap()
        .map(Result::unwrap)
        .find(|m| m.channel.topic == "/instantiate")
        .unwrap();
    let i: protocol::wire::pb::Instantiate = protocol::wire::decode(&m.data).unwrap();
    protocol::wire::Instantiation::from_message(&i).unwrap()
}

/// The observer's integration as a recording's Instantiate says it.
fn recorded_integration(bytes: &[u8]) -> protocol::ObserverIntegration {
    recorded_instantiation(bytes).observer_integration
}

/// Recordings made before protocol 4 integrated the observer with RK4 substeps. One made so (the
/// paper run with RK4 gains, written by the library) replays with the RK4 it recorded, byte for
/// byte, distributed and in-process; its observer messages are not those of the exact
/// integration a new run uses, so an identical replay shows that the replay used the recorded
/// integration.
#[test]
fn a_recording_with_the_rk4_observer_of_earlier_versions_replays_with_its_rk4() {
    use orchestrator::recording::{Recorder, RecordingInfo};
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenario = repo().join("scenarios/paper.toml");
    let record = |name: &str, integration: protocol::ObserverIntegration| {
        let mut prepared = orchestrator::prepare(&scenario).unwrap();
        prepared.gains.observer_integration = integration;
        let path = d.join(name);
        let info = RecordingInfo {
            scenario_file: &scenario,
            scenario: &prepared.scenario,
            design_json: prepared.design_json.clone(),
            mode: "distributed",
        };
        let mut recorder = Recorder::create(&path, &info).unwrap();
        orchestrator::run_in_process(&prepared, None, Some(&mut recorder), |_| {}).unwrap();
        recorder.finish().unwrap();
        fs::read(path).unwrap()
    };
    let rk4 = protocol::ObserverIntegration::Rk4 { substeps: 8 };
    let old = record("rk4.mcap", rk4);
    let new = record("exact.mcap", protocol::ObserverIntegration::Exact);
    assert_eq!(recorded_integration(&old), rk4);
    assert_eq!(
        recorded_integration(&new),
        protocol::ObserverIntegration::Exact
    );
    let (old_rec, new_rec) = (
        orchestrator::recording::Recording::open(&d.join("rk4.mcap")).unwrap(),
        orchestrator::recording::Recording::open(&d.join("exact.mcap")).unwrap(),
    );
    let differ = orchestrator::replay::compare_steps(&old_rec, &new_rec);
    assert!(differ.differing > 0, "RK4 and exact steps are identical");
    assert_eq!(
        differ.first.map(|f| f.topic),
        Some("/observer/out".to_string())
    );
    for extra in [&[][..], &["--in-process"][..]] {
        let mut args = vec!["replay", "rk4.mcap"];
        args.extend(extra);
        let o = run(Path::new(BIN), d, &args);
        assert!(o.status.success(), "{extra:?}: {}{}", o.stdout, o.stderr);
        assert!(
            o.stdout.contains("identical: 15003 step messages"),
            "{extra:?}: {}",
            o.stdout
        );
        assert!(
            o.stdout
                .contains("observer integration: recorded RK4 with 8 substeps per step"),
            "{extra:?}: {}",
            o.stdout
        );
    }
}
