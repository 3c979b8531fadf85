//! The plant exported as a real FMU (issue 6): `plant export-fmu` writes it, FMPy (in the venv
//! of scripts/install-deps) validates it and simulates it under a recorded u(t), and the result
//! equals `plant simulate` on the same input to 1e-12, for FMI 2.0 and 3.0 and both catenary
//! models. Then `plant --fmu` hosts the exported FMU in a distributed run, byte for byte the
//! native run.
//!
//! The shared library is the one cargo built for this test: `cargo test` leaves the cdylib in
//! target/release/deps/ (next to this test's executable) without copying it to
//! target/release/, so it is passed with `--library`. The `plant`, `orchestrator`, `observer`
//! and `controller` executables are the workspace's, in target/release/.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use common::{free_port, python, repo, run, start};

/// target/release/deps/, where this test runs from.
fn deps() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().to_path_buf()
}

fn library() -> PathBuf {
    let p = deps().join("libplant_fmu.so");
    assert!(
        p.exists(),
        "{} is missing: cargo builds it with this test",
        p.display()
    );
    p
}

/// A workspace executable in target/release/.
fn bin(name: &str) -> PathBuf {
    let p = deps().parent().unwrap().join(name);
    assert!(
        p.exists(),
        "{} is missing: build the workspace first (cargo test --workspace builds it)",
        p.display()
    );
    p
}

fn scenario(name: &str) -> PathBuf {
    repo().join("scenarios").join(name)
}

/// A recorded actuator force `t,u` for every step of the scenario: the static uplift with two
/// sines, so every state moves.
fn write_input(dir: &Path, steps: usize, h: f64) -> PathBuf {
    let mut text = String::from("t,u\n");
    for k in 0..steps {
        let t = k as f64 * h;
        let u = 100.0 + 30.0 * (7.0 * t).sin() + 10.0 * (41.0 * t).cos();
        text.push_str(&format!("{t},{u}\n"));
    }
    let path = dir.join("u.csv");
    fs::write(&path, text).unwrap();
    path
}

fn rows(path: &Path) -> Vec<Vec<f64>> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,s,k,y,z1,z2,z3,z4"),
        "{}",
        path.display()
    );
    lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

fn export(dir: &Path, fmi: &str, scenario: &Path, out: &str) {
    let lib = library();
    let o = run(
        &bin("plant"),
        dir,
        &[
            "export-fmu",
            "--fmi",
            fmi,
            "--scenario",
            scenario.to_str().unwrap(),
            "--library",
            lib.to_str().unwrap(),
            out,
        ],
    );
    assert!(o.status.success(), "export-fmu: {}", o.stderr);
}

/// Exports, validates and simulates with FMPy, simulates natively; returns the largest
/// deviation of y and of the states. `native_scenario` is what `plant simulate` runs (the
/// scenario with any `overrides` written in).
fn fmpy_against_native(
    fmi: &str,
    exported: &Path,
    native_scenario: &Path,
    overrides: &[&str],
) -> (f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    export(d, fmi, exported, "plant.fmu");
    let s = protocol::Scenario::load(native_scenario).unwrap();
    let steps = s.steps() as usize;
    let input = write_input(d, steps, s.simulation.step);
    let script = repo().join("tests/python/fmu_check.py");
    let mut args = vec![
        script.to_str().unwrap(),
        "plant.fmu",
        native_scenario.to_str().unwrap(),
        input.to_str().unwrap(),
        "fmpy.csv",
    ];
    args.extend(overrides);
    let py = run(&python(), d, &args);
    assert!(
        py.status.success(),
        "FMPy on FMI {fmi} {}: {}\n{}",
        exported.display(),
        py.stdout,
        py.stderr
    );
    assert!(py.stdout.starts_with("{\"validate\": []}"), "{}", py.stdout);
    let native = run(
        &bin("plant"),
        d,
        &[
            "simulate",
            native_scenario.to_str().unwrap(),
            "--input",
            input.to_str().unwrap(),
            "--csv",
            "native.csv",
        ],
    );
    assert!(native.status.success(), "{}", native.stderr);
    let (a, b) = (rows(&d.join("fmpy.csv")), rows(&d.join("native.csv")));
    assert_eq!(a.len(), steps + 1);
    assert_eq!(a.len(), b.len());
    let (mut y, mut z) = (0.0f64, 0.0f64);
    for (k, (fa, na)) in a.iter().zip(&b).enumerate() {
        for (j, (x, want)) in fa.iter().zip(na).enumerate() {
            let dev = (x - want).abs();
            assert!(
                dev <= 1e-12 * want.abs().max(1.0),
                "FMI {fmi} {}: column {j} at step {k}: FMPy {x}, native {want}",
                exported.display()
            );
            match j {
                3 => y = y.max(dev),
                4.. => z = z.max(dev),
                _ => {}
            }
        }
    }
    // Under the input the head really moves: a comparison of zeros would prove nothing.
    assert!(b.iter().any(|r| r[4].abs() > 1e-3), "x1 never moved");
    eprintln!(
        "FMI {fmi} {}: {} samples, max |Δy| = {y:e} N, max |Δz| = {z:e}",
        exported.display(),
        a.len()
    );
    (y, z)
}

#[test]
fn fmpy_reproduces_the_paper_plant_through_fmi3() {
    let s = scenario("paper.toml");
    fmpy_against_native("3", &s, &s, &[]);
}

#[test]
fn fmpy_reproduces_the_paper_plant_through_fmi2() {
    let s = scenario("paper.toml");
    fmpy_against_native("2", &s, &s, &[]);
}

#[test]
fn fmpy_reproduces_the_spatial_map_plant_through_fmi3() {
    let s = scenario("spatial-300kmh.toml");
    fmpy_against_native("3", &s, &s, &[]);
}

#[test]
fn fmpy_reproduces_the_spatial_map_plant_through_fmi2() {
    let s = scenario("spatial-300kmh.toml");
    fmpy_against_native("2", &s, &s, &[]);
}

#[test]
fn parameters_set_through_fmpy_are_the_plant_of_that_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(scenario("paper.toml"))
        .unwrap()
        .replacen("m1 = 8.0", "m1 = 9.5", 1)
        .replacen("speed_kmh = 300.0", "speed_kmh = 250.0", 1);
    let changed = dir.path().join("changed.toml");
    fs::write(&changed, text).unwrap();
    for fmi in ["2", "3"] {
        fmpy_against_native(
            fmi,
            &scenario("paper.toml"),
            &changed,
            &["m1=9.5", "speed_kmh=250.0"],
        );
    }
}

#[test]
fn export_without_the_library_names_what_to_build_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &bin("plant"),
        dir.path(),
        &[
            "export-fmu",
            "--scenario",
            scenario("paper.toml").to_str().unwrap(),
            "--library",
            "/nonexistent/libplant_fmu.so",
            "p.fmu",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", o.stderr);
    assert!(
        o.stderr.contains("cargo build --release -p plant-fmu"),
        "{}",
        o.stderr
    );
    assert!(common::listing(dir.path()).is_empty());
}

/// A remote run: the orchestrator, observer and controller of the workspace, and the plant
/// started by hand with `plant_args`; returns the run CSV.
fn remote_run(dir: &Path, scenario: &Path, id: &str, plant_args: &[&str]) -> Vec<u8> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let csv = format!("{id}.csv");
    let orchestrator = start(
        &bin("orchestrator"),
        dir,
        "orchestrator",
        &[
            "run",
            scenario.to_str().unwrap(),
            "--remote",
            "--run",
            id,
            "--listen",
            &endpoint,
            "--csv",
            &csv,
            "--timeout",
            "60",
        ],
    );
    let common_args = ["--run", id, "--connect", &endpoint, "--timeout", "60"];
    let mut plant = common_args.to_vec();
    plant.extend(plant_args);
    let participants = [
        start(&bin("plant"), dir, "plant", &plant),
        start(&bin("observer"), dir, "observer", &common_args),
        start(&bin("controller"), dir, "controller", &common_args),
    ];
    let out = orchestrator.finish();
    assert!(out.status.success(), "orchestrator: {}", out.stderr);
    for p in participants {
        let o = p.finish();
        assert!(o.status.success(), "participant: {}", o.stderr);
    }
    fs::read(dir.join(csv)).unwrap()
}

#[test]
fn a_distributed_run_through_the_exported_fmu_equals_the_native_run() {
    let _serial = common::one_at_a_time();
    for (fmi, name) in [("3", "paper.toml"), ("2", "spatial-300kmh.toml")] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let s = scenario(name);
        export(d, fmi, &s, "plant.fmu");
        let hosted = remote_run(d, &s, "fmu", &["--fmu", "plant.fmu"]);
        let local = run(
            &bin("orchestrator"),
            d,
            &["run", s.to_str().unwrap(), "--in-process", "--csv", "i.csv"],
        );
        assert!(local.status.success(), "{}", local.stderr);
        let native = fs::read(d.join("i.csv")).unwrap();
        assert!(native.len() > 100_000);
        assert!(
            hosted == native,
            "FMI {fmi} {name}: the run through the FMU differs from the native one"
        );
    }
}

#[test]
fn hosting_a_broken_fmu_is_refused_by_name_before_joining_a_run() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("broken.fmu"), b"not a zip").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = ["--run", "broken", "--connect", &endpoint, "--timeout", "20"];
    let mut with_fmu = args.to_vec();
    with_fmu.extend(["--fmu", "broken.fmu"]);
    let p = run(&bin("plant"), dir.path(), &with_fmu);
    assert_eq!(p.status.code(), Some(2), "{}", p.stderr);
    assert!(
        p.stderr
            .contains("broken.fmu: not a usable FMU: cannot unpack"),
        "{}",
        p.stderr
    );
}

#[test]
fn the_scenario_key_plant_fmu_makes_the_participant_host_the_fmu() {
    let _serial = common::one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = scenario("paper-200kmh.toml");
    export(d, "3", &s, "plant.fmu");
    let base = fs::read_to_string(&s).unwrap();
    let with_key = |fmu: &Path| format!("{base}\n[plant]\nfmu = \"{}\"\n", fmu.display());
    fs::write(d.join("hosted.toml"), with_key(&d.join("plant.fmu"))).unwrap();
    fs::write(d.join("broken.toml"), with_key(&d.join("missing.fmu"))).unwrap();
    // The orchestrator starts the participants; the plant reads the key from the scenario.
    let orchestrator = bin("orchestrator");
    let hosted = run(&orchestrator, d, &["run", "hosted.toml", "--csv", "d.csv"]);
    assert!(hosted.status.success(), "{}", hosted.stderr);
    let local = run(
        &orchestrator,
        d,
        &["run", s.to_str().unwrap(), "--in-process", "--csv", "i.csv"],
    );
    assert!(local.status.success(), "{}", local.stderr);
    assert!(fs::read(d.join("d.csv")).unwrap() == fs::read(d.join("i.csv")).unwrap());
    // The key is really read: a missing FMU is the plant's refusal, which the orchestrator
    // reports with the plant's reason, as bad input (exit code 2).
    let broken = run(
        &orchestrator,
        d,
        &["run", "broken.toml", "--csv", "b.csv", "--timeout", "10"],
    );
    assert_eq!(broken.status.code(), Some(2), "{}", broken.stderr);
    let report = broken
        .stderr
        .lines()
        .find(|l| l.contains("error: distributed run failed: "))
        .unwrap_or_default();
    assert!(
        report.contains("plant refused to run: ") && report.contains("missing.fmu: cannot read"),
        "{}",
        broken.stderr
    );
}

/// A co-simulation master we did not write: libcosim (Open Simulation Platform, PyPI
/// `libcosimpy`) steps the exported FMI 2 FMU under a constant actuator force; its outputs after
/// every step equal `plant simulate` under the same input.
#[test]
fn libcosim_steps_the_exported_fmu_like_the_native_plant() {
    let dir = tempfile::tempdir().unwrap();
    let paper = scenario("paper.toml");
    export(dir.path(), "2", &paper, "paper.fmu");
    let steps = 2000;
    let mut input = String::from("t,u\n");
    for k in 0..=steps {
        input.push_str(&format!("{},50\n", k as f64 * 0.001));
    }
    fs::write(dir.path().join("u.csv"), input).unwrap();
    let native = run(
        &bin("plant"),
        dir.path(),
        &[
            "simulate",
            paper.to_str().unwrap(),
            "--input",
            "u.csv",
            "--csv",
            "native.csv",
        ],
    );
    assert!(native.status.success(), "{}", native.stderr);
    let script = repo().join("tests/python/libcosim_check.py");
    let steps_arg = steps.to_string();
    let cosim = run(
        &python(),
        dir.path(),
        &[
            script.to_str().unwrap(),
            "paper.fmu",
            "--step",
            "0.001",
            "--steps",
            &steps_arg,
            "--u",
            "50",
            "--out",
            "cosim.csv",
        ],
    );
    assert!(cosim.status.success(), "{}\n{}", cosim.stdout, cosim.stderr);
    let native = rows(&dir.path().join("native.csv"));
    let text = fs::read_to_string(dir.path().join("cosim.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,y,x1,x1dot,x2,x2dot"));
    let mut compared = 0;
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let k = (v[0] / 0.001).round() as usize;
        // native columns t,s,k,y,z1..z4; libcosim's t,y,x1..x2dot.
        let expected = [
            native[k][3],
            native[k][4],
            native[k][5],
            native[k][6],
            native[k][7],
        ];
        for (got, want) in v[1..].iter().zip(expected) {
            assert!(
                (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                "step {k}: libcosim {got}, native {want}"
            );
        }
        compared += 1;
    }
    assert_eq!(compared, steps);
}
