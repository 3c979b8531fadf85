//! Scenario files: the TOML schema of a run, its parsing and its validation.
//!
//! A scenario is the single source of truth for a run. Parsing rejects unknown keys and wrong
//! types; validation rejects values outside their physical or numerical range. Every error
//! names the file, the key and what is allowed, so a user can fix the file without reading code.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::ScenarioError;

#[cfg(test)]
#[path = "../tests/scenario.rs"]
mod tests;
mod validate;

use validate::parse_error;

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
    /// Absent: the plant participant runs the native plant of this scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantConfig>,
    /// The actuator the plant applies u through; absent: ideal (u is the force on the frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator: Option<ActuatorConfig>,
    /// What the plant's sensors measure for the observer; absent: the contact force only,
    /// noise-free (the paper's measurement).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<SensorsConfig>,
}

/// A force actuator between carbody and frame: saturation, rate limit, first-order lag.
///
/// The command u_k is clamped to [force_min, force_max], then rate-limited to
/// ±rate_limit·h from the previous step's limited command; the applied force follows it with
/// the lag f' = (c − f)/time_constant, exactly (exponential) over each step with c held, and
/// the mechanics receive the force's mean over the step (see `protocol::actuator`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Smallest total force the actuator can apply to the frame, N.
    pub force_min: f64,
    /// Largest total force, N (force_min < controller.target_force < force_max).
    pub force_max: f64,
    /// First-order lag time constant, s (0: no lag).
    pub time_constant: f64,
    /// Largest rate of the command, N/s (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_limit: Option<f64>,
}

/// One measured quantity. Displacements are in the plant's state convention (x1, x2: see the
/// plant's docs; on the finite-element plant x1 is measured from the unloaded wire's height
/// at the contact point); the acceleration is the head's absolute acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sensor {
    /// Contact force λ, N.
    Force,
    /// Head displacement x1, m.
    HeadDisplacement,
    /// Head velocity ẋ1, m/s.
    HeadVelocity,
    /// Head acceleration ẍ1, m/s².
    HeadAcceleration,
    /// Frame displacement x2, m.
    FrameDisplacement,
    /// Frame velocity ẋ2, m/s.
    FrameVelocity,
}

impl Sensor {
    /// The kinematic channels, in the column order of the instrumented observer's gain.
    pub const KINEMATIC: [Sensor; 5] = [
        Sensor::HeadDisplacement,
        Sensor::HeadVelocity,
        Sensor::HeadAcceleration,
        Sensor::FrameDisplacement,
        Sensor::FrameVelocity,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Sensor::Force => "force",
            Sensor::HeadDisplacement => "head_displacement",
            Sensor::HeadVelocity => "head_velocity",
            Sensor::HeadAcceleration => "head_acceleration",
            Sensor::FrameDisplacement => "frame_displacement",
            Sensor::FrameVelocity => "frame_velocity",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Sensor::Force => "N",
            Sensor::HeadDisplacement | Sensor::FrameDisplacement => "m",
            Sensor::HeadVelocity | Sensor::FrameVelocity => "m/s",
            Sensor::HeadAcceleration => "m/s^2",
        }
    }

    /// Index among [`Sensor::KINEMATIC`] (None for the force).
    pub fn kinematic_index(self) -> Option<usize> {
        Sensor::KINEMATIC.iter().position(|&s| s == self)
    }
}

/// Most sensors a scenario may declare (each kind once).
pub const MAX_SENSORS: usize = 6;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsConfig {
    /// The measured quantities, each at most once, in the order the plant outputs them.
    pub measure: Vec<Sensor>,
    /// Standard deviation of additive white Gaussian noise per sensor, in its unit (absent:
    /// noise-free).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<Vec<f64>>,
    /// Seed of the noise (the same seed gives the same noise, in any process).
    #[serde(default)]
    pub seed: u64,
}

/// What the plant participant hosts instead of the native plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// A co-simulation FMU (FMI 3.0 or 2.0) with Float64 variables u, s, k, y, x1, x1dot, x2,
    /// x2dot, e.g. one written by `plant export-fmu`. A path on the plant participant's machine
    /// (relative: to its working directory), since the scenario travels without its files. Only
    /// distributed runs host it; an in-process run steps the native plant.
    pub fmu: String,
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
    /// The finite-element catenary (crate `catenary-fe`): wires as tensioned beams, droppers,
    /// penalty contact, coupled to the 2-DOF pantograph of `[pantograph]`.
    FiniteElement,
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
    /// Finite-element catenary parameters (finite-element): a `catenary-fe` TOML file such as
    /// `en50318/catenary.toml`, relative to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fe: Option<String>,
    /// The `fe` file's text, filled in when the scenario is loaded (as `map_data`), so that the
    /// recorded scenario is self-contained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fe_data: Option<String>,
    /// Relative margin added on both sides of the stiffness range the route sees, for the
    /// design's vertices (spatial-map and finite-element; default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds_margin: Option<f64>,
    #[serde(default, skip_serializing_if = "ContactModel::is_bilateral")]
    pub contact: ContactModel,
}

/// Most resonators a controller carries, so the most `controller.span_harmonics` (a fixed
/// capacity keeps the gains `Copy`).
pub const MAX_RESONATORS: usize = 4;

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
    /// Which synthesis designs the controller (default: the paper's).
    #[serde(default, skip_serializing_if = "ControlMethod::is_paper")]
    pub method: ControlMethod,
    /// Lower bound of the closed-loop decay rate: Re λ ≤ −alpha.
    pub alpha: f64,
    /// Upper bound of the closed-loop decay rate: Re λ ≥ −beta.
    pub beta: f64,
    /// Desired contact force y_d, N.
    pub target_force: f64,
    /// Catenary-aware method only: harmonics n of the span-passing frequency v/L (L the span
    /// length) that the controller rejects with a resonator each (an internal model of the
    /// line's periodic excitation; at most 4, each 1–40). Needs a constant speed and a line of
    /// equal spans (two-stiffness or finite element).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub span_harmonics: Option<Vec<u32>>,
    /// Catenary-aware method only: the weight ρ of the actuator force in the H∞ output
    /// [λ, ρ·u] (default 0.35, `design::catenary_aware::EFFORT_WEIGHT`), > 0 and ≤ 10.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effort_weight: Option<f64>,
}

/// Which controller synthesis a scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlMethod {
    /// LMIs (10) on the paper's model: head on a massless spring k(t), ideal actuator.
    #[default]
    Paper,
    /// Mixed H∞ / pole-region state feedback on a model that knows the catenary (static
    /// stiffness polytope plus the contact wire's wave damping 2·√(T·ρ), from the line's own
    /// parameters) and the declared actuator (crate `design`, module `catenary_aware`).
    CatenaryAware,
}

impl ControlMethod {
    pub fn as_str(self) -> &'static str {
        match self {
            ControlMethod::Paper => "paper",
            ControlMethod::CatenaryAware => "catenary-aware",
        }
    }

    fn is_paper(&self) -> bool {
        *self == ControlMethod::Paper
    }
}

/// Which observer structure to design and run (ERRATA 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverForm {
    /// Eq. (11): gains L1, L2 at the vertices, scheduled on the innovation y − k·ẑ1.
    Paper,
    /// Normalised measurement K0·y/k: one gain on K0·(y/k − ẑ1), certified for any k(t).
    Normalized,
    /// The pantograph alone, driven by the measured contact force and the actuator force,
    /// corrected by the kinematic sensors of `[sensors]`: no catenary model, so nothing of the
    /// wire's dynamics can bias it (one constant gain on the kinematic innovations).
    Instrumented,
}

impl ObserverForm {
    pub fn as_str(self) -> &'static str {
        match self {
            ObserverForm::Paper => "paper",
            ObserverForm::Normalized => "normalized",
            ObserverForm::Instrumented => "instrumented",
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
        Scenario::from_toml_in(&text, path)
    }

    /// Parses and validates scenario text as if read from `path`: the map and FE files it
    /// names are read relative to `path`'s directory.
    pub fn from_toml_in(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let mut scenario = Scenario::from_toml_str(text, path)?;
        if let (Some(map), None) = (&scenario.catenary.map, &scenario.catenary.map_data) {
            let file = scenario.map_path(path).unwrap_or_else(|| map.into());
            let data = std::fs::read_to_string(&file).map_err(|e| ScenarioError::Invalid {
                file: path.to_path_buf(),
                key: "catenary.map".into(),
                message: format!("cannot read {}: {e}", file.display()),
            })?;
            scenario.catenary.map_data = Some(data);
        }
        if let (Some(fe), None) = (&scenario.catenary.fe, &scenario.catenary.fe_data) {
            let dir = path.parent().unwrap_or(Path::new(""));
            let file = dir.join(fe);
            let data = std::fs::read_to_string(&file).map_err(|e| ScenarioError::Invalid {
                file: path.to_path_buf(),
                key: "catenary.fe".into(),
                message: format!("cannot read {}: {e}", file.display()),
            })?;
            scenario.catenary.fe_data = Some(data);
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

    /// The train's speed when it is constant over the run (`train.speed_kmh`, or a single
    /// point of `train.speed_points`), m/s.
    pub fn constant_speed_mps(&self) -> Option<f64> {
        match (&self.train.speed_points, self.train.speed_kmh) {
            (Some(points), _) if points.len() == 1 => Some(points[0][1] / 3.6),
            (None, Some(v)) => Some(v / 3.6),
            _ => None,
        }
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

    /// The force the actuator applies at t_0: the static uplift for the finite-element plant
    /// (which starts in static contact under it), 0 for the lumped plants (which start from
    /// their initial state with no force).
    pub fn initial_actuator_force(&self) -> f64 {
        match self.catenary.model {
            CatenaryModel::FiniteElement => self.controller.target_force,
            _ => 0.0,
        }
    }

    /// Where the force sensor is in `sensors.measure` (None: not measured).
    pub fn force_sensor_index(&self) -> Option<usize> {
        self.sensor_list().iter().position(|&s| s == Sensor::Force)
    }

    /// The sensors the plant outputs (empty: none declared, the paper's force measurement).
    pub fn sensor_list(&self) -> &[Sensor] {
        self.sensors.as_ref().map_or(&[], |s| s.measure.as_slice())
    }

    /// Whether sensor `s` is declared.
    pub fn measures(&self, s: Sensor) -> bool {
        self.sensor_list().contains(&s)
    }

    /// The observer's nominal stiffness K0: the scenario's, else the middle of the bounds.
    pub fn nominal_stiffness(&self, k_min: f64, k_max: f64) -> f64 {
        self.catenary.k0.unwrap_or(0.5 * (k_min + k_max))
    }
}

/// Scenario text with dotted-key overrides applied (`observer.gamma` = 10, a table for a whole
/// section, `None` to remove a key): the text to parse and validate as the file's own.
pub fn with_overrides(
    text: &str,
    file: &Path,
    overrides: &[(String, Option<toml::Value>)],
) -> Result<String, ScenarioError> {
    let mut root: toml::Table = toml::from_str(text).map_err(|e| parse_error(text, file, &e))?;
    for (key, value) in overrides {
        let invalid = |message: String| ScenarioError::Invalid {
            file: file.to_path_buf(),
            key: key.clone(),
            message,
        };
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(invalid("not a dotted key (`section.key`)".into()));
        }
        let (last, sections) = parts
            .split_last()
            .ok_or_else(|| invalid("empty key".into()))?;
        let mut table = &mut root;
        for (i, part) in sections.iter().enumerate() {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                invalid(format!(
                    "`{}` is a value, not a section",
                    parts[..=i].join(".")
                ))
            })?;
        }
        match value {
            Some(v) => {
                table.insert(last.to_string(), v.clone());
            }
            None => {
                table.remove(*last);
            }
        }
    }
    toml::to_string(&root).map_err(|e| ScenarioError::Invalid {
        file: file.to_path_buf(),
        key: String::new(),
        message: format!("cannot write the overridden scenario: {e}"),
    })
}
