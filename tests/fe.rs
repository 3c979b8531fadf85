//! The finite-element plant end to end: a short FE run distributed and in-process gives the
//! same run table byte for byte, the check at rest refuses the design it calls unstable and the
//! run confirms it, and `orchestrator validate en50318` prints the EN 50318 table.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::repo;

const PLANT: &str = env!("CARGO_BIN_EXE_plant");

/// The orchestrator next to the plant binary (build all four binaries first).
fn orchestrator() -> PathBuf {
    let path = Path::new(PLANT).with_file_name("orchestrator");
    assert!(
        path.exists(),
        "{} is missing: cargo build --release -p plant -p orchestrator -p observer -p controller",
        path.display()
    );
    path
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(orchestrator())
        .current_dir(dir)
        .env(
            "PAC_BIN_DIR",
            Path::new(PLANT).parent().unwrap_or(Path::new(".")),
        )
        .args(args)
        .output()
        .expect("orchestrator starts")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The FE scenario with the catenary-aware design, actuator, sensors and their noise.
#[test]
fn a_short_fe_run_is_the_same_distributed_and_in_process() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::short_fe_scenario(dir.path(), "fe-active-300kmh.toml");
    let s = scenario.to_string_lossy();
    let distributed = run(
        dir.path(),
        &["run", &s, "--csv", "d.csv", "--record", "d.mcap", "--quiet"],
    );
    assert!(distributed.status.success(), "{}", text(&distributed));
    let in_process = run(
        dir.path(),
        &[
            "run",
            &s,
            "--in-process",
            "--csv",
            "i.csv",
            "--no-record",
            "--quiet",
        ],
    );
    assert!(in_process.status.success(), "{}", text(&in_process));
    let (d, i) = (
        fs::read(dir.path().join("d.csv")).unwrap(),
        fs::read(dir.path().join("i.csv")).unwrap(),
    );
    assert_eq!(
        String::from_utf8_lossy(&d).lines().count(),
        1002,
        "header + 1001 rows"
    );
    assert!(d == i, "distributed and in-process run tables differ");
    assert!(fs::metadata(dir.path().join("d.mcap")).unwrap().len() > 0);
}

/// Column `name` of a run CSV.
fn column(csv: &Path, name: &str) -> Vec<f64> {
    let text = fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let j = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(j).unwrap().parse().unwrap())
        .collect()
}

/// Item 4 of issue 12: the check at rest refuses the paper's design on the FE line (exit 2,
/// nothing recorded), and the moving run it refused confirms it: forced with --uncertified, the
/// head loses contact (a contact force of 0 N) and swings far beyond the passive pantograph's
/// range. The catenary-aware design it accepts runs without losing contact (the same 1 s).
#[test]
fn the_check_at_rest_refuses_the_paper_design_on_the_fe_line_and_the_run_confirms_it() {
    let dir = tempfile::tempdir().unwrap();
    let paper = common::short_fe_scenario(dir.path(), "fe-en50318-300kmh.toml");
    let p = paper.to_string_lossy();
    let refused = run(
        dir.path(),
        &["run", &p, "--record", "refused.mcap", "--quiet"],
    );
    let said = text(&refused);
    assert_eq!(refused.status.code(), Some(2), "{said}");
    assert!(
        said.contains("UNSTABLE on the finite-element line at rest")
            && said.contains("--uncertified"),
        "{said}"
    );
    assert!(!dir.path().join("refused.mcap").exists(), "nothing written");
    let forced = run(
        dir.path(),
        &[
            "run",
            &p,
            "--uncertified",
            "--in-process",
            "--csv",
            "paper.csv",
            "--no-record",
        ],
    );
    assert!(forced.status.success(), "{}", text(&forced));
    assert!(
        text(&forced).contains("WARNING: closed loop at rest"),
        "{}",
        text(&forced)
    );
    let y = column(&dir.path().join("paper.csv"), "y");
    let lost = y.iter().filter(|&&f| f <= 0.0).count();
    let max = y.iter().fold(0.0_f64, |m, &f| m.max(f));
    assert!(
        lost > 10 && max > 500.0,
        "contact lost {lost} steps, max {max} N"
    );

    let active = common::short_fe_scenario(dir.path(), "fe-active-300kmh.toml");
    let a = active.to_string_lossy();
    let design = run(dir.path(), &["design", &a]);
    let said = text(&design);
    assert!(design.status.success(), "{said}");
    let rest: Vec<&str> = said
        .lines()
        .filter(|l| l.contains(" N/m  growth "))
        .collect();
    assert!(
        rest.len() == 2 && rest.iter().all(|l| l.ends_with("stable")),
        "{said}"
    );
    let ok = run(
        dir.path(),
        &[
            "run",
            &a,
            "--in-process",
            "--csv",
            "active.csv",
            "--no-record",
            "--quiet",
        ],
    );
    assert!(ok.status.success(), "{}", text(&ok));
    let y = column(&dir.path().join("active.csv"), "y");
    assert!(
        y.iter().all(|&f| f > 0.0),
        "the accepted design keeps contact"
    );
}

#[test]
fn validate_en50318_prints_the_eight_figures_at_300_kmh() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(dir.path(), &["validate", "en50318", "--speed", "300"]);
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for label in [
        "Mean contact force Fm (N)",
        "Standard deviation σ (N)",
        "Statistical maximum Fm+3σ (N)",
        "Statistical minimum Fm−3σ (N)",
        "Actual maximum (N)",
        "Actual minimum (N)",
        "Maximum uplift at support (mm)",
        "Contact loss (%)",
    ] {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {label} |")));
        let row = row.unwrap_or_else(|| panic!("no row {label}:\n{stdout}"));
        assert!(
            row.ends_with("| inside |") || row.ends_with("| OUTSIDE |"),
            "{row}"
        );
    }
    assert!(
        stdout.contains("300 km/h") && stdout.contains("of 8 figures inside"),
        "{stdout}"
    );
    let bad = run(dir.path(), &["validate", "en50318", "--speed", "200"]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
}

#[test]
fn validate_en50318_across_speeds_gives_each_speeds_figures_and_draws_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(
        dir.path(),
        &[
            "validate", "en50318", "--speeds", "250,275", "--plot", "s.png",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let sigma = |line: &str| line.split('|').nth(3).map(|c| c.trim().to_string());
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("| 2")).collect();
    assert_eq!(rows.len(), 2, "{stdout}");
    assert!(
        rows[0].starts_with("| 250 |") && rows[0].ends_with("| 2 of 8 |"),
        "{}",
        rows[0]
    );
    assert!(
        rows[1].starts_with("| 275 |") && rows[1].ends_with("| – |"),
        "{}",
        rows[1]
    );
    // The same run as the single-speed table's.
    let single = run(dir.path(), &["validate", "en50318", "--speed", "250"]);
    let single = String::from_utf8_lossy(&single.stdout).to_string();
    let row = single
        .lines()
        .find(|l| l.starts_with("| Standard deviation σ (N) |"))
        .unwrap_or_else(|| panic!("{single}"));
    assert_eq!(
        row.split('|').nth(2).map(|c| c.trim().to_string()),
        sigma(rows[0])
    );
    let png = std::fs::read(dir.path().join("s.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "not a PNG");
    let bad = run(
        dir.path(),
        &["validate", "en50318", "--speeds", "250:200:5"],
    );
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    let both = run(
        dir.path(),
        &["validate", "en50318", "--speed", "250", "--speeds", "250"],
    );
    assert_eq!(both.status.code(), Some(2), "{}", text(&both));
}

/// Issue 12's comparison, measured by `orchestrator compare`: the catenary-aware design on the
/// FE line at 300 km/h against the passive pantograph through the same actuator, and the same
/// method on the paper's lumped plant. Bounds: what the design is accepted on (docs/MODELS.md table:
/// σ 0.77× passive raw and 0.74× filtered 0–20 Hz on the FE line, 0.25× on the paper plant; the
/// issue's 0.7× is not reached on the FE line at 300 km/h, and docs/MODELS.md says why); Fm within
/// the 1 N of the target; the figure `--plot` draws.
#[test]
fn compare_shows_the_catenary_aware_design_better_than_passive_on_fe_and_lumped_plants() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = ["fe-active-300kmh.toml", "paper-catenary-aware.toml"].map(|s| {
        repo()
            .join("scenarios")
            .join(s)
            .to_string_lossy()
            .into_owned()
    });
    let out = run(
        dir.path(),
        &[
            "compare",
            "--json",
            "rows.json",
            "--plot",
            "figs",
            &scenarios[0],
            &scenarios[1],
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("| fe-active-300kmh | 300 km/h | 12–20 |"),
        "{}",
        text(&out)
    );
    let rows: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("rows.json")).unwrap()).unwrap();
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    for (row, ratio) in rows.as_array().unwrap().iter().zip([0.8, 0.35]) {
        let (c, p) = (&row["controlled"], &row["passive"]);
        assert!(f(c, "std") < ratio * f(p, "std"), "{row}");
        assert!(
            f(row, "controlled_std_20hz") < ratio * f(row, "passive_std_20hz"),
            "{row}"
        );
        assert_eq!(f(c, "contact_loss_percent"), 0.0, "{row}");
        assert_eq!(f(c, "saturation_percent"), 0.0, "{row}");
        // Within the declared range 0–300 N around the static uplift (120 N FE, 100 N paper).
        assert!(f(c, "actuation_deviation_max") < 180.0, "{row}");
        assert_eq!(f(p, "actuation_deviation_max"), 0.0, "{row}");
        // On the two-stiffness plant over its whole periods of k(t) (the window's raw mean
        // depends on where it cuts the period).
        let fm = c["mean_whole_periods"].as_f64().unwrap_or(f(c, "mean"));
        assert!((fm - f(c, "target")).abs() < 1.0, "{row}");
        // The split at 12 Hz shares the variance out: σ² ≈ σ²(below) + σ²(from), up to the
        // filter's overlap around the cut-off.
        for (m, b) in [(c, &row["controlled_bands"]), (p, &row["passive_bands"])] {
            let split = f(b, "std_below_split").hypot(f(b, "std_from_split"));
            assert!((split / f(m, "std") - 1.0).abs() < 0.1, "{row}");
        }
        // The DFT bands share the variance out exactly (Parseval), for both runs.
        let reach = row["reach"].as_array().unwrap();
        for (m, key) in [(c, "controlled_std"), (p, "passive_std")] {
            let split = reach.iter().map(|b| f(b, key).powi(2)).sum::<f64>().sqrt();
            assert!((split / f(m, "std") - 1.0).abs() < 1e-9, "{key}: {row}");
        }
        // On the FE line, the actuator's reach over the contact force falls with frequency,
        // and what lies from 12 Hz needs more command to cancel than the range holds (what the
        // docs/MODELS.md says limits the design); off the FE line there is no gain to state.
        let gains: Vec<Option<f64>> = reach
            .iter()
            .map(|b| b["force_per_command"].as_f64())
            .collect();
        if row["fidelity"]
            .as_str()
            .unwrap()
            .starts_with("finite element")
        {
            let g: Vec<f64> = gains.iter().map(|g| g.unwrap()).collect();
            assert!(g[1] > g[2] && g[2] > g[3] && g[3] > g[4], "{row}");
            let range = row["range"].as_array().unwrap();
            let largest = range[0].as_f64().unwrap().max(range[1].as_f64().unwrap());
            for b in &reach[3..] {
                assert!(f(b, "command_to_cancel") > 3.0 * largest, "{row}");
            }
            // The floor lies below what this design leaves, and above nothing.
            let floor = f(row, "floor");
            assert!(floor > 0.0 && floor < f(c, "std"), "{row}");
        } else {
            assert!(gains.iter().all(Option::is_none), "{row}");
        }
        // The figure: a PNG of the declared size, one per scenario.
        let name = row["scenario"].as_str().unwrap();
        let png = fs::read(
            dir.path()
                .join("figs")
                .join(format!("{name}-300kmh-compare.png")),
        )
        .unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}");
        let size = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
        assert_eq!((size(16), size(20)), (1000, 560), "{name}");
    }
    // A figure directory that cannot be made is refused by name, exit 2.
    fs::write(dir.path().join("taken"), "").unwrap();
    let bad = run(dir.path(), &["compare", "--plot", "taken", &scenarios[1]]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(text(&bad).contains("taken"), "{}", text(&bad));
    let bad = run(
        dir.path(),
        &["compare", "--speeds", "300:250:5", &scenarios[1]],
    );
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(text(&bad).contains("--speeds"), "{}", text(&bad));
}
