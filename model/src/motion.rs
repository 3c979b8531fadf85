//! Train motion along the line: a speed profile and the position s(t) it gives, in closed form.
//!
//! - [`SpeedProfile::Constant`]: s = V·t (bit for bit the paper plant's `ConstantSpeed`).
//! - [`SpeedProfile::in_time`], points (t_i, v_i) from t_0 = 0: v linear in t on each segment, so
//!   s is quadratic: s = s_i + v_i·τ + a_i·τ²/2, τ = t − t_i, a_i = (v_i+1 − v_i)/(t_i+1 − t_i).
//!   The train starts at s = 0.
//! - [`SpeedProfile::in_position`], points (s_i, v_i): v linear in s on each segment,
//!   v = v_i + g_i·(s − s_i), g_i = (v_i+1 − v_i)/(s_i+1 − s_i). Then ds/dt = v gives
//!   dv/dt = g_i·v, so v = v_i·e^{g_i τ} and s = s_i + v_i·(e^{g_i τ} − 1)/g_i (s_i + v_i·τ for
//!   g_i = 0), written with `expm1` so it stays accurate as g_i → 0. The segment takes
//!   T_i = ln(v_i+1/v_i)/g_i = ln_1p(g_i·h_i/v_i)/g_i. The train starts at s_0 at t = 0; v_0
//!   must be > 0 (from rest it would never move), and a segment ending at v = 0 is never
//!   finished: the speed decays exponentially and s approaches its end (use the in-time form to
//!   brake to a stop).
//!
//! After the last point the train holds the last speed; before t = 0 it is extrapolated at the
//! first speed. Speeds are ≥ 0 (no reversing), so s(t) never decreases.

/// A speed profile point that cannot be used; `index` is the 0-based point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    #[error("a speed profile needs at least one point")]
    NoPoints,
    #[error("point {index}: {quantity} = {value}: allowed is a finite number")]
    NotFinite {
        index: usize,
        quantity: &'static str,
        value: f64,
    },
    #[error("point {index}: speed = {speed}: allowed is a speed >= 0 (m/s)")]
    NegativeSpeed { index: usize, speed: f64 },
    #[error(
        "point {index}: {quantity} = {value} must be greater than the previous point's {previous}"
    )]
    NotIncreasing {
        index: usize,
        quantity: &'static str,
        value: f64,
        previous: f64,
    },
    #[error("point 0: t = {t}: a profile in time starts at t = 0")]
    FirstTimeNotZero { t: f64 },
    #[error(
        "point 0: speed = 0: a profile in position cannot start from rest (s would stay at {s} m)"
    )]
    StartsFromRest { s: f64 },
}

#[derive(Debug, Clone, PartialEq)]
pub enum SpeedProfile {
    /// m/s
    Constant {
        speed: f64,
    },
    InTime(InTime),
    InPosition(InPosition),
}

/// Speed piecewise linear in time.
#[derive(Debug, Clone, PartialEq)]
pub struct InTime {
    t: Vec<f64>,
    v: Vec<f64>,
    /// Position at each t_i.
    s: Vec<f64>,
    /// Acceleration on each segment.
    a: Vec<f64>,
}

/// Speed piecewise linear in position.
#[derive(Debug, Clone, PartialEq)]
pub struct InPosition {
    s: Vec<f64>,
    v: Vec<f64>,
    /// dv/ds on each segment.
    g: Vec<f64>,
    /// Time the train reaches each s_i (+∞ past a segment that brakes to 0).
    t: Vec<f64>,
}

impl SpeedProfile {
    /// Constant speed in m/s (≥ 0).
    pub fn constant(speed: f64) -> Result<SpeedProfile, MotionError> {
        check_points(&[(0.0, speed)], "t")?;
        Ok(SpeedProfile::Constant { speed })
    }

    /// Speed piecewise linear in time through points (t s, v m/s), t_0 = 0, t increasing.
    pub fn in_time(points: &[(f64, f64)]) -> Result<SpeedProfile, MotionError> {
        check_points(points, "t")?;
        if points[0].0 != 0.0 {
            return Err(MotionError::FirstTimeNotZero { t: points[0].0 });
        }
        let (t, v): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
        let a: Vec<f64> = (1..t.len())
            .map(|i| (v[i] - v[i - 1]) / (t[i] - t[i - 1]))
            .collect();
        let mut s = vec![0.0];
        for i in 1..t.len() {
            s.push(s[i - 1] + 0.5 * (v[i - 1] + v[i]) * (t[i] - t[i - 1]));
        }
        Ok(SpeedProfile::InTime(InTime { t, v, s, a }))
    }

    /// Speed piecewise linear in position through points (s m, v m/s), s increasing, v_0 > 0.
    pub fn in_position(points: &[(f64, f64)]) -> Result<SpeedProfile, MotionError> {
        check_points(points, "s")?;
        if points[0].1 == 0.0 {
            return Err(MotionError::StartsFromRest { s: points[0].0 });
        }
        let (s, v): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
        let g: Vec<f64> = (1..s.len())
            .map(|i| (v[i] - v[i - 1]) / (s[i] - s[i - 1]))
            .collect();
        let mut t: Vec<f64> = vec![0.0];
        for i in 1..s.len() {
            let previous = t[i - 1];
            if previous.is_infinite() {
                t.push(f64::INFINITY);
                continue;
            }
            let (h, gi) = (s[i] - s[i - 1], g[i - 1]);
            let duration = if gi == 0.0 {
                h / v[i - 1]
            } else if v[i] == 0.0 {
                f64::INFINITY
            } else {
                (gi * h / v[i - 1]).ln_1p() / gi
            };
            t.push(previous + duration);
        }
        Ok(SpeedProfile::InPosition(InPosition { s, v, g, t }))
    }

    /// Position s(t), m.
    pub fn position(&self, t: f64) -> f64 {
        match self {
            SpeedProfile::Constant { speed } => speed * t,
            SpeedProfile::InTime(p) => p.position(t),
            SpeedProfile::InPosition(p) => p.position(t),
        }
    }

    /// Speed v(t), m/s.
    pub fn speed(&self, t: f64) -> f64 {
        match self {
            SpeedProfile::Constant { speed } => *speed,
            SpeedProfile::InTime(p) => p.speed(t),
            SpeedProfile::InPosition(p) => p.speed(t),
        }
    }

    /// The positions a run of `duration` s visits, [s(0), s(duration)] (s never decreases): the
    /// route to take the stiffness bounds over.
    pub fn route(&self, duration: f64) -> (f64, f64) {
        (self.position(0.0), self.position(duration))
    }
}

/// Points finite, speeds ≥ 0, the first coordinate strictly increasing.
fn check_points(points: &[(f64, f64)], quantity: &'static str) -> Result<(), MotionError> {
    if points.is_empty() {
        return Err(MotionError::NoPoints);
    }
    for (index, &(x, v)) in points.iter().enumerate() {
        for (name, value) in [(quantity, x), ("speed", v)] {
            if !value.is_finite() {
                return Err(MotionError::NotFinite {
                    index,
                    quantity: name,
                    value,
                });
            }
        }
        if v < 0.0 {
            return Err(MotionError::NegativeSpeed { index, speed: v });
        }
        if index > 0 && x <= points[index - 1].0 {
            return Err(MotionError::NotIncreasing {
                index,
                quantity,
                value: x,
                previous: points[index - 1].0,
            });
        }
    }
    Ok(())
}

/// Index of the last knot at or before x (0 before the first).
fn segment(knots: &[f64], x: f64) -> usize {
    knots.partition_point(|&k| k <= x).saturating_sub(1)
}

impl InTime {
    fn position(&self, t: f64) -> f64 {
        let i = segment(&self.t, t);
        let tau = t - self.t[i];
        match self.a.get(i) {
            Some(&a) if t >= 0.0 => self.s[i] + tau * (self.v[i] + 0.5 * a * tau),
            _ => self.s[i] + self.v[i] * tau,
        }
    }

    fn speed(&self, t: f64) -> f64 {
        let i = segment(&self.t, t);
        match self.a.get(i) {
            Some(&a) if t >= 0.0 => self.v[i] + a * (t - self.t[i]),
            _ => self.v[i],
        }
    }
}

impl InPosition {
    fn position(&self, t: f64) -> f64 {
        let i = segment(&self.t, t);
        let tau = t - self.t[i];
        match self.g.get(i) {
            Some(&g) if t >= 0.0 => {
                let travelled = if g == 0.0 {
                    self.v[i] * tau
                } else {
                    self.v[i] * (g * tau).exp_m1() / g
                };
                // Round-off must not carry s past the segment's end before its time.
                (self.s[i] + travelled).min(self.s[i + 1])
            }
            _ => self.s[i] + self.v[i] * tau,
        }
    }

    fn speed(&self, t: f64) -> f64 {
        let i = segment(&self.t, t);
        match self.g.get(i) {
            Some(&g) if t >= 0.0 => self.v[i] * (g * (t - self.t[i])).exp(),
            _ => self.v[i],
        }
    }
}

/// The train's motion (`train.speed_kmh` or `train.speed_profile` + `speed_points`), in m/s.
pub fn motion(s: &protocol::Scenario) -> Result<SpeedProfile, crate::BuildError> {
    let t = &s.train;
    let result = match (t.speed_kmh, t.speed_profile, &t.speed_points) {
        (Some(v), _, _) => SpeedProfile::constant(v / 3.6),
        (None, Some(axis), Some(points)) => {
            let points: Vec<(f64, f64)> = points.iter().map(|[x, v]| (*x, v / 3.6)).collect();
            match axis {
                protocol::scenario::ProfileAxis::Time => SpeedProfile::in_time(&points),
                protocol::scenario::ProfileAxis::Position => SpeedProfile::in_position(&points),
            }
        }
        _ => {
            return Err(crate::BuildError::Missing {
                key: "train",
                message: "no speed given".into(),
            })
        }
    };
    result.map_err(crate::BuildError::Motion)
}

/// Positions [s(0), s(duration)] the run visits.
pub fn route(s: &protocol::Scenario) -> Result<(f64, f64), crate::BuildError> {
    Ok(motion(s)?.route(s.simulation.duration))
}

#[cfg(test)]
#[path = "tests/motion.rs"]
mod tests;
