//! `orchestrator compare`: what the controller buys on each plant fidelity. Every scenario runs
//! twice in-process, with its controller and with a passive pantograph (u held at the static
//! uplift `target_force`), and the contact-force statistics go into one table: raw, and σ of
//! the force filtered 0–20 Hz as EN 50318 evaluates it; with the actuator's use (the largest
//! command off the static uplift, the time its command lies outside the force range).

use std::path::Path;

use protocol::scenario::{CatenaryModel, ContactModel};
use serde::Serialize;

use crate::engine::Engine;
use crate::summary::{Summary, SummaryBuilder};
use crate::{prepare, OrchestratorError, Prepared};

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
}

/// Cut-off of the EN 50318 evaluation filter, Hz.
pub const FILTER_HZ: f64 = plant::fe::catenary_fe::validation::FILTER_HZ;

fn summary(prepared: &Prepared, passive: bool) -> Result<(Summary, f64), OrchestratorError> {
    let s = &prepared.scenario;
    let gains = prepared.gains;
    let mut engine = Engine::new(s, &gains)?;
    if passive {
        engine = engine.passive(s.controller.target_force);
    }
    let mut b =
        SummaryBuilder::new(s).with_design_bounds(gains.polytope.k_min, gains.polytope.k_max);
    let (mut t, mut y) = (Vec::new(), Vec::new());
    engine.run(|sample| {
        b.add(sample);
        t.push(sample.t);
        y.push(sample.y);
    })?;
    let h = s.simulation.step;
    let filtered = plant::fe::catenary_fe::filter::lowpass_zero_phase(&y, FILTER_HZ, 1.0 / h);
    let window: Vec<f64> = t
        .iter()
        .zip(&filtered)
        .filter(|(t, _)| **t >= s.simulation.evaluate_from - 1e-9)
        .map(|(_, f)| *f)
        .collect();
    Ok((b.finish(), std_of(&window)))
}

/// Population standard deviation (NaN when empty).
fn std_of(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
}

pub fn compare(paths: &[&Path]) -> Result<Vec<CompareRow>, OrchestratorError> {
    paths
        .iter()
        .map(|path| {
            let prepared = prepare(path)?;
            let s = &prepared.scenario;
            let model = match s.catenary.model {
                CatenaryModel::TwoStiffness => "two-stiffness",
                CatenaryModel::SpatialMap => "spatial map",
                CatenaryModel::FiniteElement => "finite element",
            };
            let contact = match (s.catenary.model, s.catenary.contact) {
                // Its penalty contact is always unilateral, whatever the (refused) key says.
                (CatenaryModel::FiniteElement, _) => "unilateral",
                (_, ContactModel::Bilateral) => "bilateral",
                (_, ContactModel::Unilateral) => "unilateral",
            };
            let speed = match (s.train.speed_kmh, &s.train.speed_points) {
                (Some(v), _) => format!("{v} km/h"),
                (None, Some(p)) => format!(
                    "{}–{} km/h",
                    p.first().map_or(0.0, |x| x[1]),
                    p.last().map_or(0.0, |x| x[1])
                ),
                _ => String::new(),
            };
            let (controlled, controlled_std_20hz) = summary(&prepared, false)?;
            let (passive, passive_std_20hz) = summary(&prepared, true)?;
            Ok(CompareRow {
                scenario: crate::scenario_name(path),
                fidelity: format!("{model}, {contact}"),
                speed,
                controlled,
                passive,
                controlled_std_20hz,
                passive_std_20hz,
            })
        })
        .collect()
}

/// The rows as a Markdown table (what the README shows).
pub fn table(rows: &[CompareRow]) -> String {
    let mut s = String::from(
        "| scenario | catenary, contact | speed | pantograph | Fm (N) | σ (N) | σ 0–20 Hz (N) | Fm+3σ (N) | Fm−3σ (N) | max (N) | min (N) | contact loss (%) | max \\|u−Fs\\| (N) | saturated (%) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        for (what, m, f) in [
            ("controlled", &r.controlled, r.controlled_std_20hz),
            ("passive", &r.passive, r.passive_std_20hz),
        ] {
            let saturated = m
                .saturation_percent
                .map_or("—".to_string(), |p| format!("{p:.2}"));
            s.push_str(&format!(
                "| {} | {} | {} | {what} | {:.2} | {:.2} | {f:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {saturated} |\n",
                r.scenario,
                r.fidelity,
                r.speed,
                m.mean,
                m.std,
                m.mean_plus_3std,
                m.mean_minus_3std,
                m.max,
                m.min,
                m.contact_loss_percent,
                m.actuation_deviation_max,
            ));
        }
    }
    s
}
