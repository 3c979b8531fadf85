//! `orchestrator validate en50318 [--speed 250|300|both]`: the EN 50318:2002 validation
//! table(s) of the finite-element catenary (crate `catenary-fe`, its reference case
//! `scenarios/en50318/{catenary,pantograph}.toml`), each figure beside the standard's range and
//! marked inside or OUTSIDE. A report: the command succeeds whatever the verdict.

use std::path::{Path, PathBuf};

use plant::fe::catenary_fe::params::{CatenaryParams, LumpedPantograph};
use plant::fe::catenary_fe::validation::{self, RunOptions, ValidationTable};
use plant::fe::catenary_fe::{en50318_dir, load_catenary, load_pantograph};

use crate::OrchestratorError;

/// What to validate.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Case {
    /// The EN 50318:2002 reference case: 10 spans of 60 m, the reference 3-mass pantograph,
    /// statistics over spans 5-6 of the contact force filtered 0-20 Hz.
    En50318 {
        /// Train speed, km/h: the standard's two reference speeds, or both.
        #[arg(long, default_value = "both", value_parser = ["250", "300", "both"])]
        speed: String,
        /// Instead of the tables: the figures at each of these speeds, km/h (`200:320:5` or
        /// `250,300`), as one table of the figures against the speed.
        #[arg(long, value_name = "KMH", conflicts_with = "speed")]
        speeds: Option<String>,
        /// With --speeds: draw σ and the statistical extremes against the speed, with the
        /// standard's ranges at 250 and 300 km/h, into this PNG.
        #[arg(long, value_name = "FILE", requires = "speeds")]
        plot: Option<PathBuf>,
        /// Directory with catenary.toml and pantograph.toml (default: the shipped
        /// scenarios/en50318).
        #[arg(long, value_name = "DIR")]
        dir: Option<PathBuf>,
    },
}

/// The speeds a `--speed` value stands for.
pub fn speeds(speed: &str) -> Option<&'static [f64]> {
    match speed {
        "250" => Some(&[250.0]),
        "300" => Some(&[300.0]),
        "both" => Some(&[250.0, 300.0]),
        _ => None,
    }
}

fn input_error(path: &Path, message: String) -> OrchestratorError {
    OrchestratorError::Input {
        path: path.to_path_buf(),
        source: std::io::Error::other(message),
    }
}

/// Runs the case and returns the report: per speed the Markdown table and a verdict line.
pub fn run(case: &Case) -> Result<String, OrchestratorError> {
    let Case::En50318 {
        speed,
        speeds: grid,
        plot,
        dir,
    } = case;
    let dir = dir.clone().unwrap_or_else(en50318_dir);
    let (cat_path, pan_path) = (dir.join("catenary.toml"), dir.join("pantograph.toml"));
    let cat = load_catenary(&cat_path).map_err(|e| input_error(&cat_path, e.to_string()))?;
    let pan = load_pantograph(&pan_path).map_err(|e| input_error(&pan_path, e.to_string()))?;
    if let Some(grid) = grid {
        let speeds = crate::sweep::parse_grid(grid, "speeds")
            .map_err(|message| OrchestratorError::Usage { message })?;
        let tables = across(&cat, &pan, &speeds)
            .map_err(|(v, e)| input_error(&cat_path, format!("{v} km/h: {e}")))?;
        if let Some(path) = plot {
            crate::plot::write_validation_sweep(&tables, path)?;
        }
        return Ok(sweep_table(&tables));
    }
    let speeds = speeds(speed).ok_or_else(|| {
        input_error(
            Path::new("--speed"),
            format!("{speed}: allowed are 250, 300 or both"),
        )
    })?;
    let mut out = String::new();
    for &v in speeds {
        let table = validation::validation_table(&cat, &pan, v, &RunOptions::default())
            .map_err(|e| input_error(&cat_path, format!("{v} km/h: {e}")))?;
        out.push_str(&table.to_markdown());
        let inside = table
            .inside()
            .map_or(0, |flags| flags.iter().filter(|&&f| f).count());
        out.push_str(&format!(
            "\n{inside} of 8 figures inside the EN 50318 ranges at {v} km/h ({} refactorisations, simulated/wall {:.1})\n\n",
            table.refactorizations, table.realtime_ratio
        ));
    }
    Ok(out)
}

/// The validation case at every speed, on two threads (each run is independent); in speed
/// order, or the first speed that failed with its error.
fn across(
    cat: &CatenaryParams,
    pan: &LumpedPantograph,
    speeds: &[f64],
) -> Result<Vec<ValidationTable>, (f64, String)> {
    let run = |v: f64| {
        validation::validation_table(cat, pan, v, &RunOptions::default())
            .map_err(|e| (v, e.to_string()))
    };
    let (evens, odds): (Vec<_>, Vec<_>) = speeds.iter().enumerate().partition(|(i, _)| i % 2 == 0);
    let (a, b) = std::thread::scope(|scope| {
        let other = scope.spawn(|| odds.iter().map(|&(i, &v)| (i, run(v))).collect::<Vec<_>>());
        let mine: Vec<_> = evens.iter().map(|&(i, &v)| (i, run(v))).collect();
        (mine, other.join())
    });
    let b = b.map_err(|_| (f64::NAN, "a validation run panicked".to_string()))?;
    let mut all: Vec<_> = a.into_iter().chain(b).collect();
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, t)| t).collect()
}

/// The figures against the speed, one row per speed, with how many of the eight are inside
/// the standard's ranges where it gives them (250 and 300 km/h).
fn sweep_table(tables: &[ValidationTable]) -> String {
    let mut s = String::from(
        "EN 50318:2002 reference model against the speed (contact force 0–20 Hz)\n\n\
         | km/h | Fm (N) | σ (N) | Fm+3σ (N) | Fm−3σ (N) | max (N) | min (N) | uplift (mm) | loss (%) | inside |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for t in tables {
        let f = t.figures.as_array();
        let inside = t.inside().map_or("–".to_string(), |flags| {
            format!("{} of 8", flags.iter().filter(|&&x| x).count())
        });
        s.push_str(&format!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {inside} |\n",
            t.speed_kmh, f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7]
        ));
    }
    s
}
