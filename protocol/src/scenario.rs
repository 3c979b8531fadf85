//! Scenario files: the TOML schema of a run, its parsing and its validation.
//!
//! A scenario is the single source of truth for a run. Parsing rejects unknown keys and wrong
//! types; validation rejects values outside their physical or numerical range. Every error
//! names the file, the key and what is allowed, so a user can fix the file without reading code.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::ScenarioError;

/// A complete run description: pantograph, catenary, train, controller, observer, simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub pantograph: PantographConfig,
    pub catenary: CatenaryConfig,
    pub train: TrainConfig,
    pub controller: ControllerConfig,
    pub observer: ObserverConfig,
    pub simulation: SimulationConfig,
}

/// The 2-DOF pantograph of the paper's Table 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PantographConfig {
    /// Head mass, kg.
    pub m1: f64,
    /// Head damping, N s/m.
    pub b1: f64,
    /// Head suspension stiffness, N/m.
    pub k1: f64,
    /// Frame mass, kg.
    pub m2: f64,
    /// Frame damping, N s/m.
    pub b2: f64,
    /// Initial plant state [x1 m, x1dot m/s, x2 m, x2dot m/s].
    pub initial_state: [f64; 4],
}

/// Which catenary model the plant runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CatenaryModel {
    /// Eq. (2): k(s) = K0 (1 + v cos(2π s / L)).
    TwoStiffness,
    /// Stiffness as a function of position along a line of many spans, from a map file.
    SpatialMap,
}

/// How the head meets the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactModel {
    /// The paper: y = k·x1, which may go negative (the wire pulls the head).
    #[default]
    Bilateral,
    /// y = max(0, k·x1): the head leaves the wire when the force would be negative.
    Unilateral,
}

impl ContactModel {
    fn is_bilateral(&self) -> bool {
        *self == ContactModel::Bilateral
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatenaryConfig {
    pub model: CatenaryModel,
    /// Mean equivalent stiffness, N/m (two-stiffness; for a map, the observer's nominal
    /// stiffness, by default the middle of the design bounds).
    #[serde(rename = "K0", default, skip_serializing_if = "Option::is_none")]
    pub k0: Option<f64>,
    /// Stiffness variation coefficient, in [0, 1) (two-stiffness).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<f64>,
    /// Span length, m (two-stiffness).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub span: Option<f64>,
    /// Stiffness map file (spatial-map): `.toml` (structural) or `.csv` (`s,k` samples), relative
    /// to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<String>,
    /// The map file's text. Filled in when the scenario is loaded, so that the scenario a run
    /// records and sends to its participants is self-contained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_data: Option<String>,
    /// Relative margin added on both sides of the stiffness range the route sees, for the
    /// design's vertices (spatial-map; default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds_margin: Option<f64>,
    #[serde(default, skip_serializing_if = "ContactModel::is_bilateral")]
    pub contact: ContactModel,
}

/// Default design margin around a map's stiffness range.
pub const DEFAULT_BOUNDS_MARGIN: f64 = 0.05;

/// What a speed profile's points are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProfileAxis {
    /// Points (t s, v km/h): speed linear in time between them.
    Time,
    /// Points (s m, v km/h): speed linear in position between them.
    Position,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Constant train speed, km/h.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_kmh: Option<f64>,
    /// A piecewise-linear speed profile instead: over time or over position.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_profile: Option<ProfileAxis>,
    /// The profile's points [t s or s m, v km/h], strictly increasing in the first value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_points: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Lower bound of the closed-loop decay rate: Re λ ≤ −alpha.
    pub alpha: f64,
    /// Upper bound of the closed-loop decay rate: Re λ ≥ −beta.
    pub beta: f64,
    /// Desired contact force y_d, N.
    pub target_force: f64,
}

/// Which observer structure to design and run (ERRATA 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverForm {
    /// Eq. (11): gains L1, L2 at the vertices, scheduled on the innovation y − k·ẑ1.
    Paper,
    /// Normalised measurement K0·y/k: one gain on K0·(y/k − ẑ1), certified for any k(t).
    Normalized,
}

impl ObserverForm {
    pub fn as_str(self) -> &'static str {
        match self {
            ObserverForm::Paper => "paper",
            ObserverForm::Normalized => "normalized",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverConfig {
    /// Guaranteed decay rate of the estimation error, 1/s (LMI 14).
    pub gamma: f64,
    pub form: ObserverForm,
    /// Initial estimate ẑ(0).
    pub initial_estimate: [f64; 4],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    /// Communication step h, s.
    pub step: f64,
    /// Run length, s; a whole number of steps.
    pub duration: f64,
    /// Start of the statistics window, s.
    pub evaluate_from: f64,
    /// RK4 substeps of the plant inside one communication step.
    #[serde(default = "default_plant_substeps")]
    pub plant_substeps: u32,
}

fn default_plant_substeps() -> u32 {
    1
}

/// Largest accepted number of plant substeps (more is a typo, not a need).
pub const MAX_PLANT_SUBSTEPS: u32 = 10_000;
/// Largest accepted number of communication steps in one run.
pub const MAX_STEPS: u64 = 1_000_000_000;

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        let mut scenario = Scenario::from_toml_str(&text, path)?;
        if let (Some(map), None) = (&scenario.catenary.map, &scenario.catenary.map_data) {
            let file = scenario.map_path(path).unwrap_or_else(|| map.into());
            let data = std::fs::read_to_string(&file).map_err(|e| ScenarioError::Invalid {
                file: path.to_path_buf(),
                key: "catenary.map".into(),
                message: format!("cannot read {}: {e}", file.display()),
            })?;
            scenario.catenary.map_data = Some(data);
        }
        Ok(scenario)
    }

    /// Where the map file of a scenario loaded from `scenario_file` is.
    pub fn map_path(&self, scenario_file: &Path) -> Option<std::path::PathBuf> {
        let map = self.catenary.map.as_ref()?;
        let dir = scenario_file.parent().unwrap_or(Path::new(""));
        Some(dir.join(map))
    }

    /// Parses and validates scenario text; `file` is used in error messages only.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| parse_error(text, file, &e))?;
        scenario.validate(file)?;
        Ok(scenario)
    }

    /// The scenario as TOML (what a recording stores and what participants receive).
    pub fn to_toml_string(&self) -> String {
        // Serialising plain structs of numbers, strings and arrays cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Constant train speed in m/s (None for a speed profile).
    pub fn speed_mps(&self) -> Option<f64> {
        self.train.speed_kmh.map(|v| v / 3.6)
    }

    /// Number of communication steps N = duration / step (the run has N + 1 samples, k = 0..N).
    pub fn steps(&self) -> u64 {
        (self.simulation.duration / self.simulation.step).round() as u64
    }

    /// Stiffness bounds [K̲, K̄] of the two-stiffness catenary, N/m (None for a map: its
    /// bounds come from the map over the route).
    pub fn stiffness_bounds(&self) -> Option<(f64, f64)> {
        let c = &self.catenary;
        match (c.model, c.k0, c.v) {
            (CatenaryModel::TwoStiffness, Some(k0), Some(v)) => {
                Some((k0 * (1.0 - v), k0 * (1.0 + v)))
            }
            _ => None,
        }
    }

    /// Catenary period in seconds (span / speed): a two-stiffness line at constant speed.
    pub fn catenary_period(&self) -> Option<f64> {
        let v = self.speed_mps()?;
        let span = self.catenary.span?;
        (v > 0.0 && self.catenary.model == CatenaryModel::TwoStiffness).then(|| span / v)
    }

    /// The observer's nominal stiffness K0: the scenario's, else the middle of the bounds.
    pub fn nominal_stiffness(&self, k_min: f64, k_max: f64) -> f64 {
        self.catenary.k0.unwrap_or(0.5 * (k_min + k_max))
    }

    /// Checks every value against its allowed range.
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let check = Checker { file };
        let p = &self.pantograph;
        check.positive("pantograph.m1", p.m1, "kg")?;
        check.non_negative("pantograph.b1", p.b1, "N s/m")?;
        check.positive("pantograph.k1", p.k1, "N/m")?;
        check.positive("pantograph.m2", p.m2, "kg")?;
        check.non_negative("pantograph.b2", p.b2, "N s/m")?;
        check.finite_array("pantograph.initial_state", &p.initial_state)?;

        let c = &self.catenary;
        if let Some(k0) = c.k0 {
            check.positive("catenary.K0", k0, "N/m")?;
        }
        match c.model {
            CatenaryModel::TwoStiffness => {
                for (key, present) in [
                    ("catenary.K0", c.k0.is_some()),
                    ("catenary.v", c.v.is_some()),
                    ("catenary.span", c.span.is_some()),
                ] {
                    if !present {
                        return Err(check.invalid(key, "required for model = \"two-stiffness\""));
                    }
                }
                for (key, present) in [
                    ("catenary.map", c.map.is_some() || c.map_data.is_some()),
                    ("catenary.bounds_margin", c.bounds_margin.is_some()),
                ] {
                    if present {
                        return Err(check.invalid(key, "only for model = \"spatial-map\""));
                    }
                }
                let v = c.v.unwrap_or(0.0);
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(check.range("catenary.v", v, "0 <= v < 1 (dimensionless)"));
                }
                check.positive("catenary.span", c.span.unwrap_or(0.0), "m")?;
            }
            CatenaryModel::SpatialMap => {
                if c.map.is_none() {
                    return Err(check.invalid(
                        "catenary.map",
                        "required for model = \"spatial-map\" (a .toml or .csv stiffness map)",
                    ));
                }
                for (key, present) in [
                    ("catenary.v", c.v.is_some()),
                    ("catenary.span", c.span.is_some()),
                ] {
                    if present {
                        return Err(check.invalid(
                            key,
                            "only for model = \"two-stiffness\" (a map has its own spans)",
                        ));
                    }
                }
                if let Some(m) = c.bounds_margin {
                    if !(m.is_finite() && (0.0..1.0).contains(&m)) {
                        return Err(check.range(
                            "catenary.bounds_margin",
                            m,
                            "0 <= margin < 1 (fraction)",
                        ));
                    }
                }
            }
        }

        let t = &self.train;
        match (t.speed_kmh, t.speed_profile, &t.speed_points) {
            (Some(v), None, None) => check.non_negative("train.speed_kmh", v, "km/h")?,
            (None, Some(axis), Some(points)) => {
                if points.is_empty() {
                    return Err(check.invalid("train.speed_points", "at least one [x, v] point"));
                }
                for (i, [x, v]) in points.iter().enumerate() {
                    let key = format!("train.speed_points[{i}]");
                    check.finite(&key, *x, "s or m")?;
                    if axis == ProfileAxis::Position {
                        check.positive(&key, *v, "km/h: a speed profile over position needs v > 0")?;
                    } else {
                        check.non_negative(&key, *v, "km/h")?;
                    }
                    if i > 0 && *x <= points[i - 1][0] {
                        return Err(check.range(
                            &key,
                            *x,
                            &format!("greater than the previous point's {}", points[i - 1][0]),
                        ));
                    }
                }
            }
            (None, None, None) => {
                return Err(check.invalid(
                    "train.speed_kmh",
                    "missing: give speed_kmh, or speed_profile (\"time\" | \"position\") with speed_points",
                ))
            }
            _ => {
                return Err(check.invalid(
                    "train",
                    "give either speed_kmh, or speed_profile (\"time\" | \"position\") with speed_points",
                ))
            }
        }

        let k = &self.controller;
        check.non_negative("controller.alpha", k.alpha, "1/s")?;
        check.positive("controller.beta", k.beta, "1/s")?;
        if k.alpha >= k.beta {
            return Err(check.range(
                "controller.alpha",
                k.alpha,
                &format!("0 <= alpha < beta (beta = {})", k.beta),
            ));
        }
        check.finite("controller.target_force", k.target_force, "N")?;

        let o = &self.observer;
        check.non_negative("observer.gamma", o.gamma, "1/s")?;
        check.finite_array("observer.initial_estimate", &o.initial_estimate)?;

        let s = &self.simulation;
        check.positive("simulation.step", s.step, "s")?;
        check.positive("simulation.duration", s.duration, "s")?;
        let n = s.duration / s.step;
        if n.round() < 1.0 || (n - n.round()).abs() > 1e-9 * n.max(1.0) {
            return Err(check.range(
                "simulation.duration",
                s.duration,
                &format!(
                    "a whole multiple of simulation.step = {} s (duration / step = {n})",
                    s.step
                ),
            ));
        }
        if n.round() > MAX_STEPS as f64 {
            return Err(check.range(
                "simulation.duration",
                s.duration,
                &format!("at most {MAX_STEPS} steps of simulation.step"),
            ));
        }
        if !(s.evaluate_from.is_finite() && s.evaluate_from >= 0.0 && s.evaluate_from < s.duration)
        {
            return Err(check.range(
                "simulation.evaluate_from",
                s.evaluate_from,
                &format!("0 <= evaluate_from < duration = {} s", s.duration),
            ));
        }
        if !(1..=MAX_PLANT_SUBSTEPS).contains(&s.plant_substeps) {
            return Err(check.range(
                "simulation.plant_substeps",
                s.plant_substeps as f64,
                &format!("an integer in 1..={MAX_PLANT_SUBSTEPS}"),
            ));
        }
        Ok(())
    }
}

struct Checker<'a> {
    file: &'a Path,
}

impl Checker<'_> {
    fn range(&self, key: &str, value: f64, allowed: &str) -> ScenarioError {
        ScenarioError::OutOfRange {
            file: self.file.to_path_buf(),
            key: key.to_string(),
            value,
            allowed: allowed.to_string(),
        }
    }

    fn invalid(&self, key: &str, message: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_path_buf(),
            key: key.to_string(),
            message: message.to_string(),
        }
    }

    fn positive(&self, key: &str, value: f64, unit: &str) -> Result<(), ScenarioError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.range(key, value, &format!("a finite number > 0 ({unit})")))
        }
    }

    fn non_negative(&self, key: &str, value: f64, unit: &str) -> Result<(), ScenarioError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(self.range(key, value, &format!("a finite number >= 0 ({unit})")))
        }
    }

    fn finite(&self, key: &str, value: f64, unit: &str) -> Result<(), ScenarioError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(self.range(key, value, &format!("a finite number ({unit})")))
        }
    }

    fn finite_array(&self, key: &str, values: &[f64]) -> Result<(), ScenarioError> {
        match values.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(i) => Err(self.range(&format!("{key}[{i}]"), values[i], "a finite number")),
        }
    }
}

/// Turns a TOML/serde error into one that names the file, line and dotted key.
fn parse_error(text: &str, file: &Path, err: &toml::de::Error) -> ScenarioError {
    let message = err.message().trim().to_string();
    let (line, key) = match err.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            (Some(line), key_at(text, span.start, &message))
        }
        None => (None, None),
    };
    ScenarioError::Parse {
        file: file.to_path_buf(),
        line,
        key,
        message,
    }
}

/// Best-effort dotted key path at a byte offset: the enclosing `[table]` plus the key on that line
/// (or, for a missing field, the field the message names).
fn key_at(text: &str, offset: usize, message: &str) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = text[line_start..line_end].trim();
    let table = text[..line_start].lines().rev().find_map(table_header);
    let leaf = if let Some(name) = named_field(message) {
        Some(name.to_string())
    } else if line.starts_with('[') {
        None
    } else {
        line.split('=')
            .next()
            .map(|k| k.trim().trim_matches('"').to_string())
    };
    // A missing field is reported at its table's header line: the table is that header itself.
    let table = table_header(line).or(table);
    match (table, leaf) {
        (Some(t), Some(l)) if !l.is_empty() => Some(format!("{t}.{l}")),
        (None, Some(l)) if !l.is_empty() => Some(l),
        (Some(t), _) => Some(t),
        _ => None,
    }
}

/// The field a serde "unknown field `x`, expected …" or "missing field `x`" message names; the
/// name itself may hold backticks (a quoted TOML key).
fn named_field(message: &str) -> Option<&str> {
    let rest = message
        .strip_prefix("unknown field `")
        .or_else(|| message.strip_prefix("missing field `"))?;
    let end = ["`, expected", "`, there are no fields"]
        .iter()
        .filter_map(|tail| rest.find(tail))
        .min()
        .or_else(|| rest.rfind('`'))?;
    Some(&rest[..end])
}

/// `pantograph` for a line `[pantograph]  # comment`; None for other lines and `[[arrays]]`.
fn table_header(line: &str) -> Option<String> {
    let line = line.trim();
    let inner = line
        .strip_prefix('[')
        .filter(|rest| !rest.starts_with('['))?;
    Some(inner.split(']').next()?.trim().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const PAPER: &str = include_str!("../../scenarios/paper.toml");

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(text, Path::new("test.toml"))
    }

    fn with(old: &str, new: &str) -> String {
        assert!(PAPER.contains(old), "fixture lacks {old}");
        PAPER.replacen(old, new, 1)
    }

    fn out_of_range_key(text: &str) -> String {
        match parse(text) {
            Err(ScenarioError::OutOfRange { key, .. }) => key,
            other => panic!("expected an out-of-range error, got {other:?}"),
        }
    }

    #[test]
    fn paper_scenario_parses_with_table_1_values() {
        let s = parse(PAPER).unwrap();
        assert_eq!(s.pantograph.m1, 8.0);
        assert_eq!(s.pantograph.k1, 10000.0);
        assert_eq!(s.catenary.k0, Some(3600.0));
        assert_eq!(s.catenary.model, CatenaryModel::TwoStiffness);
        assert_eq!(s.observer.form, ObserverForm::Paper);
        assert_eq!(s.steps(), 5000);
        assert_eq!(s.stiffness_bounds(), Some((1800.0, 5400.0)));
        assert!((s.speed_mps().unwrap() - 83.333_333_333_333_33).abs() < 1e-12);
    }

    fn invalid_key(text: &str) -> String {
        match parse(text) {
            Err(ScenarioError::Invalid { key, .. }) => key,
            other => panic!("expected an invalid-key error, got {other:?}"),
        }
    }

    const SPATIAL: &str = include_str!("../../scenarios/spatial-speed-ramp.toml");

    #[test]
    fn spatial_map_and_speed_profile_parse() {
        let s = parse(SPATIAL).unwrap();
        assert_eq!(s.catenary.model, CatenaryModel::SpatialMap);
        assert_eq!(s.catenary.map.as_deref(), Some("maps/line-20-spans.toml"));
        assert_eq!(s.catenary.map_data, None, "only load() reads the map file");
        assert_eq!(s.train.speed_profile, Some(ProfileAxis::Time));
        assert_eq!(s.speed_mps(), None);
        assert_eq!(s.stiffness_bounds(), None);
        assert_eq!(s.catenary_period(), None);
        assert_eq!(s.nominal_stiffness(2000.0, 6000.0), 4000.0);
    }

    #[test]
    fn load_embeds_the_map_and_the_recorded_toml_is_self_contained() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/spatial-300kmh.toml");
        let s = Scenario::load(&path).unwrap();
        let data = s.catenary.map_data.clone().unwrap();
        assert!(data.contains("[[span]]"));
        // The TOML a run records and sends parses back, map included, without the file.
        let back =
            Scenario::from_toml_str(&s.to_toml_string(), Path::new("elsewhere.toml")).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn a_missing_map_file_names_the_key_and_the_file() {
        let dir = std::env::temp_dir().join(format!("pac-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.toml");
        std::fs::write(
            &path,
            SPATIAL.replace("maps/line-20-spans.toml", "maps/none.toml"),
        )
        .unwrap();
        let e = Scenario::load(&path).unwrap_err().to_string();
        assert!(e.contains("catenary.map") && e.contains("none.toml"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn each_model_requires_its_own_keys() {
        let spatial_without_map = SPATIAL.replace("map = \"maps/line-20-spans.toml\"", "");
        assert_eq!(invalid_key(&spatial_without_map), "catenary.map");
        let spatial_with_span = SPATIAL.replace("bounds_margin = 0.05", "span = 65.0");
        assert_eq!(invalid_key(&spatial_with_span), "catenary.span");
        assert_eq!(invalid_key(&with("v = 0.5", "")), "catenary.v");
        assert_eq!(
            invalid_key(&with("span = 65.0", "span = 65.0\nmap = \"m.toml\"")),
            "catenary.map"
        );
        let margin = SPATIAL.replace("bounds_margin = 0.05", "bounds_margin = 1.5");
        assert_eq!(out_of_range_key(&margin), "catenary.bounds_margin");
    }

    #[test]
    fn speed_is_either_constant_or_a_profile_of_increasing_points() {
        let both = with(
            "speed_kmh = 300.0",
            "speed_kmh = 300.0\nspeed_profile = \"time\"\nspeed_points = [[0.0, 1.0]]",
        );
        assert_eq!(invalid_key(&both), "train");
        assert_eq!(
            invalid_key(&with("speed_kmh = 300.0", "")),
            "train.speed_kmh"
        );
        let unsorted = SPATIAL.replace(
            "[[0.0, 200.0], [10.0, 320.0]]",
            "[[0.0, 200.0], [0.0, 320.0]]",
        );
        assert_eq!(out_of_range_key(&unsorted), "train.speed_points[1]");
        let at_rest = SPATIAL
            .replace("speed_profile = \"time\"", "speed_profile = \"position\"")
            .replace(
                "[[0.0, 200.0], [10.0, 320.0]]",
                "[[0.0, 0.0], [100.0, 320.0]]",
            );
        assert_eq!(out_of_range_key(&at_rest), "train.speed_points[0]");
        let contact = SPATIAL.replace("contact = \"bilateral\"", "contact = \"sticky\"");
        assert!(matches!(parse(&contact), Err(ScenarioError::Parse { .. })));
    }

    #[test]
    fn round_trips_through_toml() {
        let s = parse(PAPER).unwrap();
        let again = parse(&s.to_toml_string()).unwrap();
        assert_eq!(s, again);
    }

    #[test]
    fn range_errors_name_the_key() {
        assert_eq!(
            out_of_range_key(&with("m1 = 8.0", "m1 = 0.0")),
            "pantograph.m1"
        );
        assert_eq!(
            out_of_range_key(&with("m2 = 12.0", "m2 = -1.0")),
            "pantograph.m2"
        );
        assert_eq!(
            out_of_range_key(&with("k1 = 10000.0", "k1 = 0.0")),
            "pantograph.k1"
        );
        assert_eq!(
            out_of_range_key(&with("K0 = 3600.0", "K0 = -5.0")),
            "catenary.K0"
        );
        assert_eq!(out_of_range_key(&with("v = 0.5", "v = 1.0")), "catenary.v");
        assert_eq!(out_of_range_key(&with("v = 0.5", "v = -0.1")), "catenary.v");
        assert_eq!(
            out_of_range_key(&with("alpha = 10.0", "alpha = 50.0")),
            "controller.alpha"
        );
        assert_eq!(
            out_of_range_key(&with("gamma = 20.0", "gamma = -1.0")),
            "observer.gamma"
        );
        assert_eq!(
            out_of_range_key(&with("step = 0.001", "step = 0.0")),
            "simulation.step"
        );
        assert_eq!(
            out_of_range_key(&with("step = 0.001", "step = 0.003")),
            "simulation.duration"
        );
        assert_eq!(
            out_of_range_key(&with("evaluate_from = 2.0", "evaluate_from = 5.0")),
            "simulation.evaluate_from"
        );
        assert_eq!(
            out_of_range_key(&with("K0 = 3600.0", "K0 = nan")),
            "catenary.K0"
        );
    }

    #[test]
    fn unknown_key_is_named_with_its_table_and_line() {
        let text = with("b2 = 30.0", "b2 = 30.0\nb3 = 1.0");
        match parse(&text) {
            Err(ScenarioError::Parse { key, line, .. }) => {
                assert_eq!(key.as_deref(), Some("pantograph.b3"));
                let expected = text.lines().position(|l| l.starts_with("b3")).unwrap() + 1;
                assert_eq!(line, Some(expected));
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn wrong_type_is_named() {
        match parse(&with("speed_kmh = 300.0", "speed_kmh = \"fast\"")) {
            Err(ScenarioError::Parse { key, message, .. }) => {
                assert_eq!(key.as_deref(), Some("train.speed_kmh"));
                assert!(message.contains("invalid type"), "{message}");
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn missing_key_is_named() {
        let text: String = PAPER
            .lines()
            .filter(|l| !l.starts_with("b1 ="))
            .map(|l| format!("{l}\n"))
            .collect();
        match parse(&text) {
            Err(ScenarioError::Parse { key, .. }) => {
                assert_eq!(key.as_deref(), Some("pantograph.b1"));
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn unknown_form_is_rejected() {
        let err = parse(&with("form = \"paper\"", "form = \"kalman\"")).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("observer.form"), "{text}");
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = Scenario::load(Path::new("/nonexistent/dir/x.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/dir/x.toml"));
    }
}
