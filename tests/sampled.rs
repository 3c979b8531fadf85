//! The sampled loop's certificate and the divergence guard, end to end: `orchestrator design`
//! reports the certified step limit, `run` refuses a step beyond it (exit 2, nothing written),
//! and a run forced past the spectral limit stops at the first diverged step with a readable
//! recording up to it.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use common::{repo, run};

const BIN: &str = env!("CARGO_BIN_EXE_orchestrator");

/// A copy of a shipped scenario with another step and duration (and optional other edits).
fn variant(
    dir: &Path,
    name: &str,
    from: &str,
    step: f64,
    duration: f64,
    edit: &[(&str, &str)],
) -> PathBuf {
    let text = fs::read_to_string(repo().join("scenarios").join(from)).unwrap();
    let mut out = String::new();
    let mut in_simulation = false;
    for line in text.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_simulation = trimmed.starts_with("[simulation]");
        }
        if in_simulation && trimmed.starts_with("step ") {
            out.push_str(&format!("step = {step}\n"));
        } else if in_simulation && trimmed.starts_with("duration ") {
            out.push_str(&format!("duration = {duration}\n"));
        } else if in_simulation && trimmed.starts_with("evaluate_from ") {
            out.push_str("evaluate_from = 0.0\n");
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    for (from, to) in edit {
        assert!(out.contains(from), "{from}");
        out = out.replacen(from, to, 1);
    }
    // Maps are named relative to the scenario file: keep the shipped ones reachable.
    out = out.replace(
        "map = \"maps/",
        &format!("map = \"{}/scenarios/maps/", repo().display()),
    );
    let path = dir.join(name);
    fs::write(&path, out).unwrap();
    path
}

/// The number after `label` in the design report.
fn figure(report: &str, label: &str) -> f64 {
    let rest = &report[report
        .find(label)
        .unwrap_or_else(|| panic!("{label}: {report}"))
        + label.len()..];
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

fn design_report(dir: &Path, scenario: &Path) -> String {
    let o = run(
        Path::new(BIN),
        dir,
        &["design", scenario.to_str().unwrap(), "--limits"],
    );
    assert!(o.status.success(), "{}", o.stderr);
    o.stdout
}

/// Steps of 20 s runs near a limit: h = 20/N so that the duration is a whole number of steps.
fn step_near(target: f64, below: bool) -> f64 {
    let n = 20.0 / target;
    let n = if below { n.ceil() } else { n.floor() };
    20.0 / n
}

#[test]
fn the_paper_loop_is_certified_at_1_and_20_ms_and_refused_at_40_ms() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let report = design_report(d, &repo().join("scenarios/paper.toml"));
    assert!(report.contains("sampled loop (h = 0.001 s"), "{report}");
    assert!(report.contains("): certified"), "{report}");
    let certified = figure(&report, "largest certified step");
    let spectral = figure(&report, "spectral radius 1 at");
    eprintln!("paper: certified up to {certified} s, frozen loops unstable beyond {spectral} s");
    assert!(
        0.02 < certified && certified <= spectral && spectral < 0.04,
        "{report}"
    );

    let at20 = variant(d, "h20.toml", "paper.toml", 0.02, 5.0, &[]);
    let o = run(
        Path::new(BIN),
        d,
        &[
            "run",
            at20.to_str().unwrap(),
            "--in-process",
            "--no-record",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", o.stderr);

    let at40 = variant(d, "h40.toml", "paper.toml", 0.04, 5.0, &[]);
    let before = common::listing(d);
    let o = run(
        Path::new(BIN),
        d,
        &[
            "run",
            at40.to_str().unwrap(),
            "--record",
            "r.mcap",
            "--csv",
            "r.csv",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}{}", o.stdout, o.stderr);
    for needle in [
        "simulation.step = 0.04 s",
        "spectral radius",
        "largest certified step is",
        "--uncertified",
    ] {
        assert!(o.stderr.contains(needle), "{needle}: {}", o.stderr);
    }
    assert_eq!(common::listing(d), before, "a refused run wrote something");
}

#[test]
fn below_the_certified_step_the_run_is_bounded_and_past_the_spectral_limit_it_stops_diverged() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let report = design_report(d, &repo().join("scenarios/paper.toml"));
    let certified = figure(&report, "largest certified step");
    let spectral = figure(&report, "spectral radius 1 at");

    let h = step_near(0.95 * certified, true);
    let below = variant(d, "below.toml", "paper.toml", h, 20.0, &[]);
    let o = run(
        Path::new(BIN),
        d,
        &[
            "run",
            below.to_str().unwrap(),
            "--in-process",
            "--no-record",
            "--csv",
            "b.csv",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "h = {h}: {}", o.stderr);
    // Bounded: read back, the contact force stays within a few times the target over 20 s.
    let csv = fs::read_to_string(d.join("b.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let y = header.iter().position(|c| *c == "y").unwrap();
    let late: Vec<f64> = lines
        .map(|l| l.split(',').nth(y).unwrap().parse::<f64>().unwrap())
        .skip(200)
        .collect();
    let peak = late.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(peak < 1_000.0, "h = {h}: |y| reached {peak} N");

    // The time-varying loop outlasts the frozen one a little (it crosses the low-stiffness
    // part of each span quickly): measured bounded at 0.0303 s and diverged at 0.0313 s, with
    // the frozen loops unstable beyond 0.0280 s. 15 % past the spectral limit it diverges.
    let h = step_near(1.15 * spectral, false);
    let above = variant(d, "above.toml", "paper.toml", h, 20.0, &[]);
    let refused = run(
        Path::new(BIN),
        d,
        &[
            "run",
            above.to_str().unwrap(),
            "--in-process",
            "--no-record",
        ],
    );
    assert_eq!(
        refused.status.code(),
        Some(2),
        "h = {h}: {}",
        refused.stderr
    );
    for mode in [&["--in-process"][..], &[][..]] {
        let mut args = vec![
            "run",
            above.to_str().unwrap(),
            "--uncertified",
            "--record",
            "d.mcap",
            "--quiet",
        ];
        args.extend(mode);
        let o = run(Path::new(BIN), d, &args);
        assert_eq!(o.status.code(), Some(1), "{mode:?} h = {h}: {}", o.stderr);
        let at = o
            .stderr
            .find("the loop diverged in step ")
            .unwrap_or_else(|| panic!("{}", o.stderr));
        let step: u64 = o.stderr[at + "the loop diverged in step ".len()..]
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(o.stderr.contains("plant:"), "{}", o.stderr);
        assert!(
            !o.stderr.contains("e30") && !o.stderr.contains("e60"),
            "{}",
            o.stderr
        );
        // The recording reads back (mcap crate) with every step up to the diverged one.
        let bytes = fs::read(d.join("d.mcap")).unwrap();
        let steps = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .filter(|m| m.channel.topic == "/plant/out")
            .count() as u64;
        assert_eq!(steps, step + 1, "{mode:?}: {}", o.stderr);
        fs::remove_file(d.join("d.mcap")).unwrap();
    }
}

#[test]
fn the_normalized_observer_and_a_spatial_map_are_certified_and_a_coarse_map_run_stops_diverged() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let normalized = variant(
        d,
        "normalized.toml",
        "paper.toml",
        0.001,
        5.0,
        &[("form = \"paper\"", "form = \"normalized\"")],
    );
    let report = design_report(d, &normalized);
    assert!(report.contains("): certified"), "{report}");
    let spatial = repo().join("scenarios/spatial-300kmh.toml");
    let report = design_report(d, &spatial);
    assert!(report.contains("): certified"), "{report}");
    let spectral = figure(&report, "spectral radius 1 at");
    let h = step_near(1.5 * spectral, false);
    let coarse = variant(d, "coarse.toml", "spatial-300kmh.toml", h, 20.0, &[]);
    let o = run(
        Path::new(BIN),
        d,
        &[
            "run",
            coarse.to_str().unwrap(),
            "--in-process",
            "--uncertified",
            "--no-record",
            "--quiet",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "h = {h}: {}", o.stderr);
    assert!(
        o.stderr.contains("the loop diverged in step"),
        "{}",
        o.stderr
    );
}
