//! The finite-element plant (`catenary.model = "finite-element"`): the paper's 2-DOF pantograph
//! of `[pantograph]` on the `catenary-fe` catenary of `catenary.fe`.
//!
//! # Coupling
//!
//! The pantograph is [`LumpedPantograph::paper_2dof`]: head m1 on k1, b1 to the frame m2, frame
//! to ground by b2 only. The FE model starts at its static equilibrium in contact under a static
//! uplift F_s = `controller.target_force` on the frame, and is driven by u − F_s, so that the
//! frame feels the actuator force u in total, exactly as the lumped plants' frame does (a
//! passive pantograph is u ≡ F_s, the FE run's static state).
//!
//! # Outputs (the lumped plants' [`PlantOutput`](protocol::signals::PlantOutput) shape)
//!
//! - `position` s(t_k), `force` the FE contact force λ (≥ 0: the penalty contact is unilateral);
//! - `stiffness` the FE catenary's static stiffness k(s) = F_s / uplift(s) under F_s (the secant
//!   at the operating force, droppers slackening included), sampled once along the route every
//!   ≤ [`STIFFNESS_SPACING`] m by [`catenary_fe::statics::static_stiffness_along`] and
//!   interpolated linearly (so k stays inside its samples and the route's bounds are exact);
//! - `state` [x1, ẋ1, x2, ẋ2] in the convention of the observer's model y = k·x1:
//!   - x1 = y_head − w0(s) − λ/k_c: the head's height above the *unloaded* contact wire at the
//!     contact point (w0, the gravity equilibrium with its pre-sag), less the penalty spring's
//!     penetration λ/k_c. The penetration is a numerical device (physically head and wire
//!     touch), so in contact x1 is the wire's uplift at the contact point, and at a static
//!     equilibrium k(s)·x1 = λ (exactly at the map's force F_s; the secant's force dependence
//!     otherwise). Measuring from the undeformed head height instead would give
//!     k·x1 = λ(1 + k/k_c), 4–9 % too high on this line.
//!   - x2 = y_frame − w0(s) − λ/k_c, so x2 − x1 = y_frame − y_head is the suspension deflection,
//!     as in eq. (1) (k1·(x2 − x1) is the force the head spring transmits).
//!   - ẋ1 = ẏ_head − w0′(s)·v, ẋ2 = ẏ_frame − w0′(s)·v: velocities relative to the unloaded
//!     wire under the moving contact point. The penetration rate λ̇/k_c is not subtracted (it
//!     is no state of the FE system), so ẋ1 is not exactly dx1/dt while λ changes.
//!
//! The route must lie strictly inside the modelled line: its ends are pinned, where the
//! stiffness is infinite.

use std::path::Path;
use std::sync::{Arc, Mutex};

/// The FE crate, for the orchestrator's `validate en50318` (it depends on the plant only).
pub use catenary_fe;

use catenary_fe::statics::static_stiffness_along;
use catenary_fe::{CatenaryModel as FeModel, CatenaryParams, FeError, FeSystem, LumpedPantograph};
use protocol::{Scenario, StepError};

use crate::catenary::Catenary;
use crate::{BuildError, PlantError, SpeedProfile};

/// Largest spacing of the static stiffness samples, m (half the shipped 0.5 m element).
pub const STIFFNESS_SPACING: f64 = 0.25;

/// Distance of the central difference for w0′(s), m (w0 is a C¹ Hermite cubic per element).
const SLOPE_DELTA: f64 = 1e-4;

/// The catenary parameters of a finite-element scenario, from the text the scenario carries.
pub fn params(s: &Scenario) -> Result<CatenaryParams, BuildError> {
    let name = s.catenary.fe.as_deref().unwrap_or("catenary.fe");
    let text = s
        .catenary
        .fe_data
        .as_deref()
        .ok_or_else(|| BuildError::Missing {
            key: "catenary.fe",
            message: format!("the file {name} was not loaded with the scenario"),
        })?;
    params_from_text(text, name)
}

/// Parses and validates a `catenary-fe` catenary TOML; `name` names the file in errors.
pub fn params_from_text(text: &str, name: &str) -> Result<CatenaryParams, BuildError> {
    let p: CatenaryParams = toml::from_str(text).map_err(|source| BuildError::FeSyntax {
        name: name.to_string(),
        source,
    })?;
    p.validate().map_err(|source| BuildError::Fe {
        name: name.to_string(),
        what: "",
        source,
    })?;
    Ok(p)
}

/// The static stiffness k(s) of the FE catenary, sampled and interpolated linearly; constant
/// beyond its first and last sample.
#[derive(Debug, Clone, PartialEq)]
pub struct FeStiffness {
    s: Vec<f64>,
    k: Vec<f64>,
    bounds: (f64, f64),
}

impl FeStiffness {
    /// From samples with strictly increasing s and finite k > 0.
    pub fn from_samples(samples: &[(f64, f64)]) -> Result<FeStiffness, BuildError> {
        let bad = |message: String| BuildError::Stiffness { message };
        if samples.is_empty() {
            return Err(bad("no static stiffness samples".into()));
        }
        for (i, &(s, k)) in samples.iter().enumerate() {
            if !(k.is_finite() && k > 0.0) {
                return Err(bad(format!(
                    "static stiffness {k} N/m at s = {s} m: allowed is a finite k > 0 (is s a pinned end of the line?)"
                )));
            }
            if i > 0 && s <= samples[i - 1].0 {
                return Err(bad(format!(
                    "stiffness samples not increasing at s = {s} m"
                )));
            }
        }
        let (s, k): (Vec<f64>, Vec<f64>) = samples.iter().copied().unzip();
        let lo = k.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = k.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(FeStiffness {
            s,
            k,
            bounds: (lo, hi),
        })
    }

    /// The samples (s m, k N/m).
    pub fn samples(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.s.iter().copied().zip(self.k.iter().copied())
    }
}

impl Catenary for FeStiffness {
    fn stiffness(&self, s: f64) -> f64 {
        let n = self.s.len();
        if n == 1 || s <= self.s[0] {
            return self.k[0];
        }
        if s >= self.s[n - 1] {
            return self.k[n - 1];
        }
        let i = self
            .s
            .partition_point(|&x| x <= s)
            .saturating_sub(1)
            .min(n - 2);
        let t = (s - self.s[i]) / (self.s[i + 1] - self.s[i]);
        self.k[i] + t * (self.k[i + 1] - self.k[i])
    }

    fn stiffness_bounds(&self) -> (f64, f64) {
        self.bounds
    }

    /// Exact for linear interpolation: the samples inside [s0, s1] and the two ends.
    fn stiffness_bounds_over(&self, s0: f64, s1: f64) -> (f64, f64) {
        let (a, b) = if s0 <= s1 { (s0, s1) } else { (s1, s0) };
        let (ka, kb) = (self.stiffness(a), self.stiffness(b));
        self.s
            .iter()
            .zip(&self.k)
            .filter(|(&x, _)| x > a && x < b)
            .fold((ka.min(kb), ka.max(kb)), |(lo, hi), (_, &k)| {
                (lo.min(k), hi.max(k))
            })
    }
}

/// A built FE catenary with its stiffness along one route, shared by the design, the recorder
/// and the plant of a process (building it costs a few tenths of a second).
#[derive(Debug)]
pub struct FeLine {
    pub model: FeModel,
    pub stiffness: FeStiffness,
    /// The force the stiffness is the secant at, N (the static uplift F_s).
    pub force: f64,
}

/// What a line is built from: the FE text, the force and the route, compared bit for bit.
type LineKey = (String, u64, u64, u64);

/// How many lines the process keeps: a run's own line and the standing ones of its check at rest
/// (`orchestrator`'s rest check stands the train at two points, over two routes each), so that
/// none evicts another.
const LINES_KEPT: usize = 8;

/// The lines built last in this process, the most recently used last.
static LINE_CACHE: Mutex<Vec<(LineKey, Arc<FeLine>)>> = Mutex::new(Vec::new());

/// The FE catenary of a finite-element scenario with its stiffness over the scenario's route.
pub fn line(s: &Scenario) -> Result<Arc<FeLine>, BuildError> {
    let (s0, s1) = crate::motion::route(s)?;
    let force = s.controller.target_force;
    let text = s.catenary.fe_data.clone().unwrap_or_default();
    let key = (text, force.to_bits(), s0.to_bits(), s1.to_bits());
    let mut cache = LINE_CACHE.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(i) = cache.iter().position(|(k, _)| *k == key) {
        let entry = cache.remove(i);
        let line = entry.1.clone();
        cache.push(entry);
        return Ok(line);
    }
    // Built without the lock: the rest check builds its two standing lines side by side.
    drop(cache);
    let line = Arc::new(build_line(s, force, s0, s1)?);
    let mut cache = LINE_CACHE.lock().unwrap_or_else(|p| p.into_inner());
    if cache.len() >= LINES_KEPT {
        cache.remove(0);
    }
    cache.push((key, line.clone()));
    Ok(line)
}

fn build_line(s: &Scenario, force: f64, s0: f64, s1: f64) -> Result<FeLine, BuildError> {
    let params = params(s)?;
    let name = s.catenary.fe.as_deref().unwrap_or("catenary.fe");
    let length = params.line_length();
    if !(s0 > 0.0 && s1 < length) {
        return Err(BuildError::RouteOffLine {
            from: s0,
            to: s1,
            length,
            name: name.to_string(),
        });
    }
    let fe = |what| {
        move |source| BuildError::Fe {
            name: name.to_string(),
            what,
            source,
        }
    };
    let model = FeModel::build(&params).map_err(fe(""))?;
    let samples = stiffness_samples(&model, s0, s1, force).map_err(fe("static stiffness: "))?;
    Ok(FeLine {
        model,
        stiffness: FeStiffness::from_samples(&samples)?,
        force,
    })
}

/// k(s) under `force` from `from` to `to`, both included, at equal spacing ≤
/// [`STIFFNESS_SPACING`].
pub fn stiffness_samples(
    model: &FeModel,
    from: f64,
    to: f64,
    force: f64,
) -> Result<Vec<(f64, f64)>, FeError> {
    let intervals = ((to - from) / STIFFNESS_SPACING).ceil().max(1.0);
    let ds = ((to - from) / intervals).max(f64::MIN_POSITIVE);
    let samples = static_stiffness_along(model, from, to, ds, force)?;
    Ok(samples.iter().map(|x| (x.s, x.k)).collect())
}

/// A [`Catenary`] view of a shared line (the plant's, the recorder's 3D view's).
pub struct LineStiffness(pub Arc<FeLine>);

impl Catenary for LineStiffness {
    #[inline]
    fn stiffness(&self, s: f64) -> f64 {
        self.0.stiffness.stiffness(s)
    }
    fn stiffness_bounds(&self) -> (f64, f64) {
        self.0.stiffness.stiffness_bounds()
    }
    fn stiffness_bounds_over(&self, s0: f64, s1: f64) -> (f64, f64) {
        self.0.stiffness.stiffness_bounds_over(s0, s1)
    }
}

/// The stepping part of the finite-element plant.
pub struct FePlant {
    line: Arc<FeLine>,
    pantograph: LumpedPantograph,
    h: f64,
    substeps: u32,
    system: FeSystem,
    /// The static uplift F_s, N; the FE input is u − F_s.
    static_force: f64,
    contact_stiffness: f64,
    /// The head's height at the start (static contact at s(t0)), m: the origin of the
    /// instrumented head's absolute displacement.
    origin: f64,
}

fn static_contact(
    line: &FeLine,
    pantograph: &LumpedPantograph,
    motion: &SpeedProfile,
    t0: f64,
    h: f64,
    substeps: u32,
) -> Result<FeSystem, StepError> {
    FeSystem::from_model(
        line.model.clone(),
        pantograph,
        motion.position(t0),
        h,
        substeps,
    )
    .map_err(|e| setup(format!("catenary.fe: static contact: {e}")))
}

fn setup(message: String) -> StepError {
    StepError::Setup {
        participant: "plant",
        message,
    }
}

impl FePlant {
    /// The pantograph of `s` in static contact at s(t0).
    pub fn new(
        s: &Scenario,
        line: Arc<FeLine>,
        motion: &SpeedProfile,
        t0: f64,
    ) -> Result<FePlant, StepError> {
        let p = &s.pantograph;
        let pantograph = LumpedPantograph::paper_2dof(p.m1, p.k1, p.b1, p.m2, p.b2, line.force);
        let (h, substeps) = (s.simulation.step, s.simulation.plant_substeps.max(1));
        let system = static_contact(&line, &pantograph, motion, t0, h, substeps)?;
        let mut plant = FePlant {
            origin: 0.0,
            contact_stiffness: line.model.params.contact_stiffness,
            static_force: line.force,
            line,
            pantograph,
            h,
            substeps,
            system,
        };
        plant.origin = plant.origin_at(motion, t0);
        Ok(plant)
    }

    /// The origin that makes the absolute head height equal the state's x1 at t0.
    fn origin_at(&self, motion: &SpeedProfile, t0: f64) -> f64 {
        let x1 = self.state(motion.position(t0), motion.speed(t0))[0];
        self.system.pantograph_state()[0] - x1
    }

    /// Back to the static contact, at s(t0) (a new start time).
    pub fn restart(&mut self, motion: &SpeedProfile, t0: f64) -> Result<(), StepError> {
        self.system = static_contact(
            &self.line,
            &self.pantograph,
            motion,
            t0,
            self.h,
            self.substeps,
        )?;
        self.origin = self.origin_at(motion, t0);
        Ok(())
    }

    /// Contact force λ, N.
    #[inline]
    pub fn force(&self) -> f64 {
        self.system.contact_force()
    }

    /// [x1, ẋ1, x2, ẋ2] at contact position `s` and speed `v` (see the module docs).
    pub fn state(&self, s: f64, v: f64) -> [f64; 4] {
        let model = &self.line.model;
        let length = model.params.line_length();
        let height = |x: f64| {
            model
                .static_height(x.clamp(0.0, length))
                .unwrap_or(f64::NAN)
        };
        let (a, b) = ((s - SLOPE_DELTA).max(0.0), (s + SLOPE_DELTA).min(length));
        let slope = if b > a {
            (height(b) - height(a)) / (b - a)
        } else {
            0.0
        };
        let reference = height(s) + self.force() / self.contact_stiffness;
        let p = self.system.pantograph_state();
        // pantograph_state is [y_head, y_frame, ẏ_head, ẏ_frame].
        [
            p[0] - reference,
            p[2] - slope * v,
            p[1] - reference,
            p[3] - slope * v,
        ]
    }

    /// What the instrumented head's sensors see: [head height, head velocity, frame height, frame
    /// velocity], absolute (to the carbody), heights from an origin fixed at the start so that
    /// at t0 the head height equals [`FePlant::state`]'s x1. Unlike the
    /// state (measured from the unloaded wire under the moving contact point, whose pre-sag
    /// slope jumps at every support), these are the coordinates of the pantograph's own
    /// equations of motion.
    pub fn absolute_state(&self) -> [f64; 4] {
        let p = self.system.pantograph_state();
        [p[0] - self.origin, p[2], p[1] - self.origin, p[3]]
    }

    /// From t0 + k·h to t0 + (k+1)·h with u held.
    pub fn step(
        &mut self,
        k: u64,
        motion: &SpeedProfile,
        t0: f64,
        u: f64,
    ) -> Result<(), StepError> {
        self.system
            .step(k, |t| motion.position(t0 + t), u - self.static_force)
            .map_err(|e| match e {
                FeError::NonFinite { what } => StepError::NonFinite {
                    participant: "plant",
                    quantity: what,
                    step: k,
                },
                other => setup(format!("finite-element catenary at step {k}: {other}")),
            })
    }

    /// The FE system's checkpoint.
    pub fn get_state(&self) -> Vec<f64> {
        self.system.get_state()
    }

    /// Restores a checkpoint of [`FePlant::get_state`].
    pub fn set_state(&mut self, state: &[f64]) -> Result<(), StepError> {
        let expected = self.system.get_state().len();
        if state.len() != expected {
            return Err(StepError::BadSnapshot {
                participant: "plant",
                expected,
                got: state.len(),
            });
        }
        self.system
            .set_state(state)
            .map_err(|e| setup(format!("finite-element state: {e}")))
    }

    /// Length of the FE checkpoint.
    pub fn state_len(&self) -> usize {
        self.system.get_state().len()
    }
}

/// Force of `plant map from-fe` for a bare catenary file, N (EN 50318's static stiffness
/// figures are quoted under about this force).
pub const DEFAULT_MAP_FORCE: f64 = 100.0;

/// Relative difference between the first and last k up to which `map from-fe` closes the
/// period (the spatial-map model repeats a map and needs k_last = k_first).
const PERIOD_CLOSURE: f64 = 1e-6;

/// What `plant map from-fe` wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSummary {
    pub from: f64,
    pub to: f64,
    pub force: f64,
    pub samples: usize,
    pub k_min: f64,
    pub k_max: f64,
}

/// `plant map from-fe`: the static stiffness of the FE catenary of `input` (a finite-element
/// scenario, or a catenary-fe catenary TOML) as a dense `s,k` map over its evaluated spans
/// (whole spans between interior supports, so the map repeats them), every
/// [`STIFFNESS_SPACING`] m, under `force` (default: the scenario's static uplift
/// `controller.target_force`, or [`DEFAULT_MAP_FORCE`] for a bare catenary file).
pub fn map_csv(input: &Path, force: Option<f64>) -> Result<(String, MapSummary), PlantError> {
    let bad = |message: String| PlantError::FiniteElement {
        path: input.to_path_buf(),
        message,
    };
    let unbuilt = |e: BuildError| bad(e.to_string());
    let text = std::fs::read_to_string(input).map_err(|source| PlantError::Read {
        path: input.to_path_buf(),
        source,
    })?;
    let name = input.display().to_string();
    let (params, scenario_force) = match toml::from_str::<CatenaryParams>(&text) {
        Ok(_) => (params_from_text(&text, &name).map_err(unbuilt)?, None),
        Err(_) => {
            let s = Scenario::load(input)?;
            if s.catenary.model != protocol::scenario::CatenaryModel::FiniteElement {
                return Err(bad(
                    "key `catenary.model`: a scenario for `map from-fe` needs model = \"finite-element\" (or pass a catenary-fe catenary TOML)".into(),
                ));
            }
            (
                params(&s).map_err(unbuilt)?,
                Some(s.controller.target_force),
            )
        }
    };
    let force = force.or(scenario_force).unwrap_or(DEFAULT_MAP_FORCE);
    if !(force.is_finite() && force > 0.0) {
        return Err(bad(format!(
            "--force {force}: allowed is a finite force > 0 (N)"
        )));
    }
    let model = FeModel::build(&params).map_err(|e| bad(e.to_string()))?;
    let (from, to) = params.evaluated_section();
    let mut samples = stiffness_samples(&model, from, to, force).map_err(|e| bad(e.to_string()))?;
    let (first, last) = (samples[0].1, samples[samples.len() - 1].1);
    if ((last - first) / first).abs() > PERIOD_CLOSURE {
        return Err(bad(format!(
            "k({from}) = {first} N/m and k({to}) = {last} N/m differ by more than {PERIOD_CLOSURE} relative: the evaluated spans do not repeat (the spatial-map model repeats a map)"
        )));
    }
    // Round-off of the mirror-symmetric ends; the map reader wants them equal to 1e-9.
    let n = samples.len();
    samples[n - 1].1 = first;
    let mut csv = String::from("s,k\n");
    for (s, k) in &samples {
        csv.push_str(&format!("{s},{k}\n"));
    }
    let k_min = samples.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
    let k_max = samples
        .iter()
        .map(|x| x.1)
        .fold(f64::NEG_INFINITY, f64::max);
    Ok((
        csv,
        MapSummary {
            from,
            to,
            force,
            samples: n,
            k_min,
            k_max,
        },
    ))
}

#[cfg(test)]
#[path = "tests/fe.rs"]
mod tests;
