//! Scenario validation: every value against its allowed range, and parse errors that name the key.

use std::path::Path;

use super::*;
use crate::ScenarioError;

impl Scenario {
    /// Checks every value against its allowed range.
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let check = Checker { file };
        self.validate_pantograph(&check)?;
        self.validate_catenary(&check)?;
        self.validate_train(&check)?;
        self.validate_controller_and_observer(&check)?;
        self.validate_actuator_and_sensors(&check)?;
        self.validate_simulation(&check)
    }

    /// `[pantograph]`: masses and stiffness > 0, dampings ≥ 0, a finite start.
    fn validate_pantograph(&self, check: &Checker) -> Result<(), ScenarioError> {
        let p = &self.pantograph;
        check.positive("pantograph.m1", p.m1, "kg")?;
        check.non_negative("pantograph.b1", p.b1, "N s/m")?;
        check.positive("pantograph.k1", p.k1, "N/m")?;
        check.positive("pantograph.m2", p.m2, "kg")?;
        check.non_negative("pantograph.b2", p.b2, "N s/m")?;
        check.finite_array("pantograph.initial_state", &p.initial_state)?;
        Ok(())
    }

    /// `[catenary]`: the keys each model needs and refuses.
    fn validate_catenary(&self, check: &Checker) -> Result<(), ScenarioError> {
        let c = &self.catenary;
        if let Some(k0) = c.k0 {
            check.positive("catenary.K0", k0, "N/m")?;
        }
        match c.model {
            CatenaryModel::TwoStiffness => {
                self.validate_two_stiffness(check)?;
            }
            CatenaryModel::SpatialMap => {
                if c.map.is_none() {
                    return Err(check.invalid(
                        "catenary.map",
                        "required for model = \"spatial-map\" (a .toml or .csv stiffness map)",
                    ));
                }
                if c.fe.is_some() || c.fe_data.is_some() {
                    return Err(check.invalid("catenary.fe", "only for model = \"finite-element\""));
                }
                self.validate_route_model(check, "a map has its own spans")?;
            }
            CatenaryModel::FiniteElement => {
                self.validate_finite_element(check)?;
            }
        }
        Ok(())
    }

    /// `model = "two-stiffness"`: its three keys, none of the other models'.
    fn validate_two_stiffness(&self, check: &Checker) -> Result<(), ScenarioError> {
        let c = &self.catenary;
        for (key, present) in [
            ("catenary.K0", c.k0.is_some()),
            ("catenary.v", c.v.is_some()),
            ("catenary.span", c.span.is_some()),
        ] {
            if !present {
                return Err(check.invalid(key, "required for model = \"two-stiffness\""));
            }
        }
        for (key, present, models) in [
            (
                "catenary.map",
                c.map.is_some() || c.map_data.is_some(),
                "\"spatial-map\"",
            ),
            (
                "catenary.fe",
                c.fe.is_some() || c.fe_data.is_some(),
                "\"finite-element\"",
            ),
            (
                "catenary.bounds_margin",
                c.bounds_margin.is_some(),
                "\"spatial-map\" or \"finite-element\"",
            ),
        ] {
            if present {
                return Err(check.invalid(key, &format!("only for model = {models}")));
            }
        }
        let v = c.v.unwrap_or(0.0);
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            return Err(check.range("catenary.v", v, "0 <= v < 1 (dimensionless)"));
        }
        check.positive("catenary.span", c.span.unwrap_or(0.0), "m")?;
        Ok(())
    }

    /// `model = "finite-element"`: its file, no map, its own contact and start.
    fn validate_finite_element(&self, check: &Checker) -> Result<(), ScenarioError> {
        let c = &self.catenary;
        if c.fe.is_none() {
            return Err(check.invalid(
                "catenary.fe",
                "required for model = \"finite-element\" (a catenary-fe TOML file, e.g. \"en50318/catenary.toml\")",
            ));
        }
        if c.map.is_some() || c.map_data.is_some() {
            return Err(check.invalid("catenary.map", "only for model = \"spatial-map\""));
        }
        if c.contact == ContactModel::Unilateral {
            return Err(check.invalid(
                "catenary.contact",
                "not for model = \"finite-element\": its contact is always the FE model's unilateral penalty spring (leave the key out)",
            ));
        }
        self.validate_route_model(check, "the finite-element line has its own spans")?;
        if let Some(i) = self.pantograph.initial_state.iter().position(|&x| x != 0.0) {
            return Err(check.range(
                &format!("pantograph.initial_state[{i}]"),
                self.pantograph.initial_state[i],
                "0 for model = \"finite-element\" (it starts at its static equilibrium under the static uplift controller.target_force)",
            ));
        }
        let f = self.controller.target_force;
        if !(f.is_finite() && f > 0.0) {
            return Err(check.range(
                "controller.target_force",
                f,
                "a finite number > 0 (N) for model = \"finite-element\": it is the static uplift the pantograph starts in contact with",
            ));
        }
        Ok(())
    }

    /// `[train]`: one constant speed, or a profile of increasing points.
    fn validate_train(&self, check: &Checker) -> Result<(), ScenarioError> {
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
        Ok(())
    }

    /// `[controller]` and `[observer]`: the pole region, the target, the decay rate.
    fn validate_controller_and_observer(&self, check: &Checker) -> Result<(), ScenarioError> {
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
        if let Some(harmonics) = &k.span_harmonics {
            self.validate_span_harmonics(check, harmonics)?;
        }
        if let Some(rho) = k.effort_weight {
            if k.method != ControlMethod::CatenaryAware {
                return Err(check.invalid(
                    "controller.effort_weight",
                    "only for controller.method = \"catenary-aware\"",
                ));
            }
            if !(rho > 0.0 && rho <= 10.0) {
                return Err(check.range(
                    "controller.effort_weight",
                    rho,
                    "0 < effort_weight <= 10",
                ));
            }
        }

        let o = &self.observer;
        check.non_negative("observer.gamma", o.gamma, "1/s")?;
        check.finite_array("observer.initial_estimate", &o.initial_estimate)?;
        Ok(())
    }

    /// `controller.span_harmonics`: the catenary-aware method, at most 4 distinct harmonics in
    /// 1–40, a constant speed, and a line of equal spans.
    fn validate_span_harmonics(
        &self,
        check: &Checker,
        harmonics: &[u32],
    ) -> Result<(), ScenarioError> {
        const FIELD: &str = "controller.span_harmonics";
        if self.controller.method != ControlMethod::CatenaryAware {
            return Err(check.invalid(FIELD, "only for controller.method = \"catenary-aware\""));
        }
        if harmonics.len() > MAX_RESONATORS {
            return Err(check.invalid(
                FIELD,
                &format!("{} harmonics: at most {}", harmonics.len(), MAX_RESONATORS),
            ));
        }
        for (i, &n) in harmonics.iter().enumerate() {
            if !(1..=40).contains(&n) {
                return Err(check.range(FIELD, n as f64, "whole harmonics 1 to 40"));
            }
            if harmonics[..i].contains(&n) {
                return Err(check.invalid(FIELD, &format!("harmonic {n} is listed twice")));
            }
        }
        if self.constant_speed_mps().is_none_or(|v| v <= 0.0) {
            return Err(check.invalid(
                FIELD,
                "needs a constant speed > 0 (train.speed_kmh, or one point in train.speed_points)",
            ));
        }
        if self.catenary.model == CatenaryModel::SpatialMap {
            return Err(check.invalid(
                FIELD,
                "needs a line of equal spans (two-stiffness or finite-element); a map's spans vary",
            ));
        }
        Ok(())
    }

    /// `[simulation]` and `[plant]`: a whole number of steps, the window inside the run.
    fn validate_simulation(&self, check: &Checker) -> Result<(), ScenarioError> {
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
        if let Some(p) = &self.plant {
            if !p.fmu.ends_with(".fmu") {
                return Err(check.invalid("plant.fmu", "a co-simulation FMU file (*.fmu)"));
            }
        }
        Ok(())
    }
}

impl Scenario {
    /// `[actuator]`, `[sensors]`, and what `observer.form = "instrumented"` and
    /// `controller.method = "catenary-aware"` need of them.
    fn validate_actuator_and_sensors(&self, check: &Checker) -> Result<(), ScenarioError> {
        if let Some(a) = &self.actuator {
            check.finite("actuator.force_min", a.force_min, "N")?;
            check.finite("actuator.force_max", a.force_max, "N")?;
            let f = self.controller.target_force;
            // partial_cmp: a NaN target is refused too.
            if a.force_min.partial_cmp(&f) != Some(std::cmp::Ordering::Less) {
                return Err(check.range(
                    "actuator.force_min",
                    a.force_min,
                    &format!("below controller.target_force = {f} N (the static uplift must be inside the actuator's range)"),
                ));
            }
            if a.force_max.partial_cmp(&f) != Some(std::cmp::Ordering::Greater) {
                return Err(check.range(
                    "actuator.force_max",
                    a.force_max,
                    &format!("above controller.target_force = {f} N (the static uplift must be inside the actuator's range)"),
                ));
            }
            check.non_negative("actuator.time_constant", a.time_constant, "s")?;
            if a.time_constant > 10.0 {
                return Err(check.range(
                    "actuator.time_constant",
                    a.time_constant,
                    "0 <= time_constant <= 10 s",
                ));
            }
            if let Some(r) = a.rate_limit {
                check.positive("actuator.rate_limit", r, "N/s")?;
            }
        }
        if let Some(s) = &self.sensors {
            if s.measure.is_empty() || s.measure.len() > MAX_SENSORS {
                return Err(check.invalid(
                    "sensors.measure",
                    &format!("1 to {MAX_SENSORS} of \"force\", \"head_displacement\", \"head_velocity\", \"head_acceleration\", \"frame_displacement\", \"frame_velocity\""),
                ));
            }
            for (i, x) in s.measure.iter().enumerate() {
                if s.measure[..i].contains(x) {
                    return Err(check.invalid(
                        &format!("sensors.measure[{i}]"),
                        &format!("\"{}\" is listed twice", x.as_str()),
                    ));
                }
            }
            if let Some(noise) = &s.noise {
                if noise.len() != s.measure.len() {
                    return Err(check.invalid(
                        "sensors.noise",
                        &format!("one standard deviation per sensor: {} values for the {} of sensors.measure", noise.len(), s.measure.len()),
                    ));
                }
                for (i, &n) in noise.iter().enumerate() {
                    check.non_negative(&format!("sensors.noise[{i}]"), n, s.measure[i].unit())?;
                }
            }
        }
        if self.observer.form == ObserverForm::Instrumented {
            for (needed, why) in [
                (Sensor::Force, "it is driven by the measured contact force"),
                (
                    Sensor::HeadDisplacement,
                    "it needs one absolute position (the pantograph has no spring to ground)",
                ),
            ] {
                if !self.measures(needed) {
                    return Err(check.invalid(
                        "sensors.measure",
                        &format!(
                            "observer.form = \"instrumented\" needs \"{}\": {why}",
                            needed.as_str()
                        ),
                    ));
                }
            }
            if self.observer.gamma <= 0.0 {
                return Err(check.range(
                    "observer.gamma",
                    self.observer.gamma,
                    "> 0 for observer.form = \"instrumented\"",
                ));
            }
        }
        if self.controller.method == ControlMethod::CatenaryAware
            && self.observer.form != ObserverForm::Instrumented
        {
            return Err(check.invalid(
                "observer.form",
                "controller.method = \"catenary-aware\" needs observer.form = \"instrumented\" (the paper's output equation y = k x1 fails on a flexible wire in motion)",
            ));
        }
        Ok(())
    }

    /// The keys a spatial-map and a finite-element scenario share: no eq. (2) keys, a margin
    /// in [0, 1).
    fn validate_route_model(&self, check: &Checker, why: &str) -> Result<(), ScenarioError> {
        let c = &self.catenary;
        for (key, present) in [
            ("catenary.v", c.v.is_some()),
            ("catenary.span", c.span.is_some()),
        ] {
            if present {
                return Err(
                    check.invalid(key, &format!("only for model = \"two-stiffness\" ({why})"))
                );
            }
        }
        if let Some(m) = c.bounds_margin {
            if !(m.is_finite() && (0.0..1.0).contains(&m)) {
                return Err(check.range("catenary.bounds_margin", m, "0 <= margin < 1 (fraction)"));
            }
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
pub(super) fn parse_error(text: &str, file: &Path, err: &toml::de::Error) -> ScenarioError {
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
