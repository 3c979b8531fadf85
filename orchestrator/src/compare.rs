//! `orchestrator compare`: what the controller buys on each plant fidelity. Every scenario runs
//! twice in-process, with its controller and with a passive pantograph (u held at the static
//! uplift `target_force`), and the contact-force statistics go into one table: raw, and σ of
//! the force filtered 0–20 Hz as EN 50318 evaluates it; with the actuator's use (the largest
//! command off the static uplift, the time its command lies outside the force range). The
//! JSON rows also split σ at [`SPLIT_HZ`] (what a frame actuator can reach and what it cannot),
//! and `--plot` draws both contact forces over the evaluation window.

use std::path::Path;

use serde::Serialize;

use crate::engine::Engine;
use crate::summary::{Summary, SummaryBuilder};
use crate::{OrchestratorError, Prepared};
use protocol::Scenario;

#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub scenario: String,
    /// Catenary model and contact, e.g. "spatial-map, unilateral".
    pub fidelity: String,
    pub speed: String,
    pub controlled: Summary,
    pub passive: Summary,
    /// σ of the contact force filtered 0–20 Hz (zero phase, the whole run filtered, then the
    /// window), N: EN 50318's evaluation band.
    pub controlled_std_20hz: f64,
    pub passive_std_20hz: f64,
    /// σ of the contact force below and from [`SPLIT_HZ`] (the force low-passed zero-phase at
    /// SPLIT_HZ, and the rest), N, over the window.
    pub controlled_bands: Bands,
    pub passive_bands: Bands,
    /// What the actuator can reach, band by band ([`design::reach::BANDS`]): σ of both runs'
    /// contact force in the band (DFT of the window) and, on the FE line, the command that
    /// would cancel the controlled run's rest.
    pub reach: Vec<BandReach>,
    /// How far the actuator's force range reaches below and above the static uplift, N (None:
    /// an ideal actuator).
    pub range: Option<[f64; 2]>,
    /// On the FE line with a declared actuator, the smallest σ (N) a command within the range
    /// could leave of the passive run's force, by superposition per band
    /// ([`design::reach::floor`]). A bound: each band's largest gain at rest (a standing-wave
    /// peak) and a budget of the range's larger side as rms.
    pub floor: Option<f64>,
    /// The same with each band's typical gain (the geometric mean: a moving contact crosses the
    /// standing waves rather than dwelling on a peak) and the smaller side as rms budget (a
    /// zero-mean command that swings further saturates): an estimate, not a bound.
    pub typical_floor: Option<f64>,
    /// The evaluation window's samples, for the figure.
    #[serde(skip)]
    pub traces: Traces,
}

/// σ of the contact force on either side of [`SPLIT_HZ`], N.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Bands {
    pub std_below_split: f64,
    pub std_from_split: f64,
}

/// One band of [`CompareRow::reach`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BandReach {
    pub from_hz: f64,
    /// Upper edge, Hz (the last band goes on to the Nyquist frequency).
    pub to_hz: f64,
    /// σ of the contact force in the band (DFT of the evaluation window), N.
    pub passive_std: f64,
    pub controlled_std: f64,
    /// |F/u| over the band on the FE line at rest ([`design::reach::on_fe`]); None off the FE
    /// line.
    pub force_per_command: Option<f64>,
    /// controlled_std / force_per_command: the command (rms, N) that would cancel what the
    /// controlled run leaves in the band.
    pub command_to_cancel: Option<f64>,
}

/// Position and contact force of both runs over the evaluation window.
#[derive(Debug, Clone, Default)]
pub struct Traces {
    pub s: Vec<f64>,
    pub controlled: Vec<f64>,
    pub passive: Vec<f64>,
    pub target_force: f64,
}

/// Cut-off of the EN 50318 evaluation filter, Hz.
pub const FILTER_HZ: f64 = plant::fe::catenary_fe::validation::FILTER_HZ;

/// Where the JSON rows split σ, Hz: about the dropper-passing frequency at 250–300 km/h
/// (droppers 6.5 m apart: 10.7–12.8 Hz), above the head–frame mode and the bandwidth of a
/// lagged frame actuator behind the head suspension (docs/MODELS.md, "What it buys, what it costs, and what it does not reach").
pub const SPLIT_HZ: f64 = 12.0;

/// One run's statistics and its evaluation window.
struct Evaluated {
    summary: Summary,
    std_20hz: f64,
    bands: Bands,
    /// σ per band of [`design::reach::BANDS`] (DFT of the window), N.
    spectrum: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
}

fn summary(prepared: &Prepared, passive: bool) -> Result<Evaluated, OrchestratorError> {
    let s = &prepared.scenario;
    let gains = prepared.gains;
    let mut engine = Engine::new(s, &gains)?;
    if passive {
        engine = engine.passive(s.controller.target_force);
    }
    let mut b =
        SummaryBuilder::new(s).with_design_bounds(gains.polytope.k_min, gains.polytope.k_max);
    let (mut t, mut position, mut y) = (Vec::new(), Vec::new(), Vec::new());
    engine.run(|sample| {
        b.add(sample);
        t.push(sample.t);
        position.push(sample.s);
        y.push(sample.y);
    })?;
    let fs = 1.0 / s.simulation.step;
    let lowpass = plant::fe::catenary_fe::filter::lowpass_zero_phase;
    // The whole run filtered, then the window (as EN 50318 evaluates).
    let first = t
        .iter()
        .position(|t| *t >= s.simulation.evaluate_from - 1e-9)
        .unwrap_or(t.len());
    let filtered = lowpass(&y, FILTER_HZ, fs);
    let below = lowpass(&y, SPLIT_HZ, fs);
    let from: Vec<f64> = y.iter().zip(&below).map(|(y, b)| y - b).collect();
    Ok(Evaluated {
        summary: b.finish(),
        std_20hz: std_of(&filtered[first..]),
        bands: Bands {
            std_below_split: std_of(&below[first..]),
            std_from_split: std_of(&from[first..]),
        },
        spectrum: crate::spectrum::band_std(&y[first..], fs, &spectrum_bands(fs)),
        s: position.split_off(first),
        y: y.split_off(first),
    })
}

/// [`design::reach::BANDS`], the last one on to the Nyquist frequency fs/2 (included).
fn spectrum_bands(fs: f64) -> Vec<(f64, f64)> {
    let mut bands = design::reach::BANDS.to_vec();
    if let Some(last) = bands.last_mut() {
        last.1 = 0.5 * fs * (1.0 + 1e-9);
    }
    bands
}

/// Population standard deviation (NaN when empty).
fn std_of(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// The scenario at the constant speed `kmh` over the same stretch of line: it starts, starts
/// evaluating and ends at the same positions as the original (so an FE scenario keeps EN 50318's
/// spans), with duration and `evaluate_from` recomputed for the speed (whole steps). Only for a
/// scenario of constant speed: a profile's speeds are its point.
pub fn at_speed(s: &Scenario, path: &Path, kmh: f64) -> Result<Scenario, OrchestratorError> {
    let usage = |message: String| OrchestratorError::Usage { message };
    if !(kmh > 0.0 && kmh.is_finite()) {
        return Err(usage(format!("--speeds: {kmh} km/h: need a speed > 0")));
    }
    let motion = plant::build::motion(s).map_err(|m| usage(format!("{}: {m}", path.display())))?;
    let single_point = s.train.speed_points.as_ref().is_some_and(|p| p.len() == 1);
    if s.train.speed_kmh.is_none() && !single_point {
        return Err(usage(format!(
            "{}: --speeds needs a scenario of constant speed (train.speed_kmh, or one point in \
             train.speed_points); this one has a speed profile",
            path.display()
        )));
    }
    let sim = &s.simulation;
    let (start, end) = (motion.position(0.0), motion.position(sim.duration));
    let evaluated = motion.position(sim.evaluate_from);
    let v = kmh / 3.6;
    let steps = |distance: f64, round: fn(f64) -> f64| round(distance / v / sim.step) * sim.step;
    let mut out = s.clone();
    match &mut out.train.speed_points {
        Some(points) if s.train.speed_kmh.is_none() => points[0][1] = kmh,
        _ => out.train.speed_kmh = Some(kmh),
    }
    out.simulation.duration = steps(end - start, f64::round);
    out.simulation.evaluate_from = steps(evaluated - start, f64::ceil).min(out.simulation.duration);
    out.validate(path)?;
    Ok(out)
}

/// Every scenario, at its own speed or (`speeds`) at each of those speeds over the same
/// stretch of line ([`at_speed`]).
pub fn compare(
    paths: &[&Path],
    speeds: Option<&[f64]>,
) -> Result<Vec<CompareRow>, OrchestratorError> {
    let loaded = paths
        .iter()
        .map(|path| Ok((path.to_path_buf(), Scenario::load(path)?)))
        .collect::<Result<Vec<_>, OrchestratorError>>()?;
    compare_loaded(&loaded, speeds)
}

/// [`compare`] of scenarios already loaded, each with the file it names in reports.
pub fn compare_loaded(
    scenarios: &[(std::path::PathBuf, Scenario)],
    speeds: Option<&[f64]>,
) -> Result<Vec<CompareRow>, OrchestratorError> {
    compare_watched(scenarios, speeds, &crate::plan::Watched::default())
}

/// [`compare_loaded`], counting the rows finished into `watched` and stopping, with
/// [`OrchestratorError::Interrupted`], before the next row once it asks.
pub fn compare_watched(
    scenarios: &[(std::path::PathBuf, Scenario)],
    speeds: Option<&[f64]>,
    watched: &crate::plan::Watched,
) -> Result<Vec<CompareRow>, OrchestratorError> {
    let mut rows = Vec::new();
    for (path, scenario) in scenarios {
        let path = path.as_path();
        let variants = match speeds {
            None => vec![scenario.clone()],
            Some(speeds) => speeds
                .iter()
                .map(|&v| at_speed(scenario, path, v))
                .collect::<Result<_, _>>()?,
        };
        for s in variants {
            if watched.stop.requested() {
                return Err(OrchestratorError::Interrupted { step: 0 });
            }
            let design = design::design(&s).map_err(|source| OrchestratorError::Design {
                scenario: path.to_path_buf(),
                source: Box::new(source),
            })?;
            rows.push(row(path, &Prepared::solved(path, s, design))?);
            watched.finish_one();
        }
    }
    Ok(rows)
}

/// One scenario, controlled and passive.
fn row(path: &Path, prepared: &Prepared) -> Result<CompareRow, OrchestratorError> {
    let s = &prepared.scenario;
    let fidelity = crate::fidelity(path, s)?;
    let model = fidelity.label();
    let contact = match fidelity.contact() {
        plant::Contact::Bilateral => "bilateral",
        plant::Contact::Unilateral => "unilateral",
    };
    let speed = match (s.train.speed_kmh, &s.train.speed_points) {
        (Some(v), _) => format!("{v} km/h"),
        (None, Some(p)) => {
            let (first, last) = (
                p.first().map_or(0.0, |x| x[1]),
                p.last().map_or(0.0, |x| x[1]),
            );
            if first == last {
                format!("{first} km/h")
            } else {
                format!("{first}–{last} km/h")
            }
        }
        _ => String::new(),
    };
    let controlled = summary(prepared, false)?;
    let passive = summary(prepared, true)?;
    let ActuatorReach {
        reach,
        range,
        floor,
        typical_floor,
    } = actuator_reach(
        path,
        s,
        fidelity.line().is_some(),
        &controlled.spectrum,
        &passive.spectrum,
    )?;
    Ok(CompareRow {
        scenario: crate::scenario_name(path),
        fidelity: format!("{model}, {contact}"),
        speed,
        controlled_std_20hz: controlled.std_20hz,
        passive_std_20hz: passive.std_20hz,
        controlled_bands: controlled.bands,
        passive_bands: passive.bands,
        reach,
        range,
        floor,
        typical_floor,
        traces: Traces {
            s: controlled.s,
            controlled: controlled.y,
            passive: passive.y,
            target_force: s.controller.target_force,
        },
        controlled: controlled.summary,
        passive: passive.summary,
    })
}

/// What [`actuator_reach`] finds: the fields of [`CompareRow`] of the same names.
struct ActuatorReach {
    reach: Vec<BandReach>,
    range: Option<[f64; 2]>,
    floor: Option<f64>,
    typical_floor: Option<f64>,
}

/// The reach of the scenario's actuator over both runs' contact force (σ per band of
/// [`spectrum_bands`]), and, on the FE line with a declared actuator, the floors.
fn actuator_reach(
    path: &Path,
    s: &Scenario,
    has_line: bool,
    controlled: &[f64],
    passive: &[f64],
) -> Result<ActuatorReach, OrchestratorError> {
    let gains = if has_line {
        Some(
            design::reach::on_fe(s).map_err(|source| OrchestratorError::Design {
                scenario: path.to_path_buf(),
                source: Box::new(source),
            })?,
        )
    } else {
        None
    };
    let reach = spectrum_bands(1.0 / s.simulation.step)
        .iter()
        .enumerate()
        .map(|(b, (from_hz, to_hz))| {
            let gain = gains.as_ref().map(|g| g[b].force_per_command);
            let controlled_std = controlled[b];
            BandReach {
                from_hz: *from_hz,
                to_hz: *to_hz,
                passive_std: passive[b],
                controlled_std,
                force_per_command: gain,
                command_to_cancel: gain.map(|g| controlled_std / g),
            }
        })
        .collect();
    let range = s.actuator.as_ref().map(|a| {
        let fs = s.controller.target_force;
        [fs - a.force_min, a.force_max - fs]
    });
    let (floor, typical_floor) = match (&gains, range) {
        (Some(g), Some([below, above])) => {
            let (max, typical): (Vec<f64>, Vec<f64>) = g
                .iter()
                .map(|b| (b.max_force_per_command, b.force_per_command))
                .unzip();
            let floor = |gains: &[f64], budget| design::reach::floor(passive, gains, budget);
            (
                Some(floor(&max, below.max(above))),
                Some(floor(&typical, below.min(above))),
            )
        }
        _ => (None, None),
    };
    Ok(ActuatorReach {
        reach,
        range,
        floor,
        typical_floor,
    })
}

/// One line of the comparison table: a scenario with one pantograph, the figures at full
/// precision (the table rounds them; `pac_cosim.compare` returns these).
#[derive(Debug, Clone, Serialize)]
pub struct TableLine {
    pub scenario: String,
    pub fidelity: String,
    pub speed: String,
    pub pantograph: &'static str,
    pub mean: f64,
    pub std: f64,
    pub std_20hz: f64,
    pub mean_plus_3std: f64,
    pub mean_minus_3std: f64,
    pub max: f64,
    pub min: f64,
    pub contact_loss_percent: f64,
    pub actuation_deviation_max: f64,
    pub saturation_percent: Option<f64>,
}

/// The table's lines: each row controlled, then passive.
pub fn table_lines(rows: &[CompareRow]) -> Vec<TableLine> {
    rows.iter()
        .flat_map(|r| {
            [
                ("controlled", &r.controlled, r.controlled_std_20hz),
                ("passive", &r.passive, r.passive_std_20hz),
            ]
            .map(|(pantograph, m, std_20hz)| TableLine {
                scenario: r.scenario.clone(),
                fidelity: r.fidelity.clone(),
                speed: r.speed.clone(),
                pantograph,
                mean: m.mean,
                std: m.std,
                std_20hz,
                mean_plus_3std: m.mean_plus_3std,
                mean_minus_3std: m.mean_minus_3std,
                max: m.max,
                min: m.min,
                contact_loss_percent: m.contact_loss_percent,
                actuation_deviation_max: m.actuation_deviation_max,
                saturation_percent: m.saturation_percent,
            })
        })
        .collect()
}

/// The rows as a Markdown table (what docs/MODELS.md shows).
pub fn table(rows: &[CompareRow]) -> String {
    let mut s = String::from(
        "| scenario | catenary, contact | speed | pantograph | Fm (N) | σ (N) | σ 0–20 Hz (N) | Fm+3σ (N) | Fm−3σ (N) | max (N) | min (N) | contact loss (%) | max \\|u−Fs\\| (N) | saturated (%) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for l in table_lines(rows) {
        let saturated = l
            .saturation_percent
            .map_or("—".to_string(), |p| format!("{p:.2}"));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {saturated} |\n",
            l.scenario,
            l.fidelity,
            l.speed,
            l.pantograph,
            l.mean,
            l.std,
            l.std_20hz,
            l.mean_plus_3std,
            l.mean_minus_3std,
            l.max,
            l.min,
            l.contact_loss_percent,
            l.actuation_deviation_max,
        ));
    }
    s
}

/// The FE rows' reach, band by band, as a Markdown table (empty without FE rows).
pub fn reach_table(rows: &[CompareRow]) -> String {
    let fe: Vec<&CompareRow> = rows
        .iter()
        .filter(|r| r.reach.iter().any(|b| b.force_per_command.is_some()))
        .collect();
    if fe.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\nWhat the actuator reaches, band by band (σ: DFT of the window; |F/u|: command to \
         contact force on the FE line at rest, with the actuator's lag; the command, rms, that \
         would cancel what the controlled run leaves in the band):\n\n\
         | scenario | speed | band (Hz) | σ passive → controlled (N) | \\|F/u\\| | command to cancel, rms (N) |\n\
         |---|---|---|---|---|---|\n",
    );
    for r in &fe {
        for b in &r.reach {
            let (gain, command) = match (b.force_per_command, b.command_to_cancel) {
                (Some(g), Some(c)) => (format!("{g:.3}"), format!("{c:.0}")),
                _ => ("—".to_string(), "—".to_string()),
            };
            s.push_str(&format!(
                "| {} | {} | {}–{:.0} | {:.1} → {:.1} | {gain} | {command} |\n",
                r.scenario, r.speed, b.from_hz, b.to_hz, b.passive_std, b.controlled_std,
            ));
        }
    }
    s.push_str(
        "\nThe smallest σ a command within the actuator's range could leave of the passive \
         force, by superposition per band: bounded with each band's largest gain at rest and \
         the range's larger side as rms, estimated with its typical gain and the smaller side \
         (× passive σ):\n\n\
         | scenario | speed | range about Fs (N) | σ passive → controlled (N) | floor: bound | floor: estimate |\n\
         |---|---|---|---|---|---|\n",
    );
    for r in fe {
        let range = r
            .range
            .map_or("ideal".to_string(), |[b, a]| format!("−{b:.0} / +{a:.0}"));
        let ratio =
            |f: Option<f64>| f.map_or("—".to_string(), |f| format!("{:.2}", f / r.passive.std));
        s.push_str(&format!(
            "| {} | {} | {range} | {:.2} → {:.2} ({:.2}×) | {} | {} |\n",
            r.scenario,
            r.speed,
            r.passive.std,
            r.controlled.std,
            r.controlled.std / r.passive.std,
            ratio(r.floor),
            ratio(r.typical_floor),
        ));
    }
    s
}
