//! Run statistics of the contact force over the evaluation window, as EN 50317 / EN 50367
//! report them: mean Fm, standard deviation σ, Fm ± 3σ, actual max and min, contact loss.

use serde::Serialize;

use crate::engine::Sample;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Start of the window, s.
    pub from: f64,
    pub samples: u64,
    /// Mean contact force Fm, N.
    pub mean: f64,
    /// Population standard deviation σ, N.
    pub std: f64,
    pub mean_plus_3std: f64,
    pub mean_minus_3std: f64,
    pub max: f64,
    pub min: f64,
    /// Percentage of samples with y ≤ 0.
    pub contact_loss_percent: f64,
    /// Mean over the largest whole number of catenary periods in the window (when the train moves
    /// and at least one period fits), with that number: the integral action makes it y_d.
    pub mean_whole_periods: Option<f64>,
    pub whole_periods: u64,
    pub target: f64,
    /// Samples (over the whole run) whose stiffness lies outside the design's [K̲, K̄], and the
    /// first time it did: the run left what the design certifies.
    pub outside_design_bounds: u64,
    pub first_outside_t: Option<f64>,
    /// Messages on the run's keys that were dropped unread (distributed runs), by reason in
    /// `protocol::wire::Rejection::ALL` order: a rogue or stale peer's traffic.
    pub ignored_messages: [u64; protocol::wire::Rejection::COUNT],
    /// Sessions that claimed a role already held, refused by name.
    pub refused_participants: Vec<String>,
    /// Largest |u − target| of the command over the window, N (what the actuator is asked for).
    pub actuation_deviation_max: f64,
    /// Percentage of the window's samples whose command lies outside the declared actuator's
    /// force range, where it saturates (None: ideal actuator).
    pub saturation_percent: Option<f64>,
}

/// Accumulates the statistics sample by sample (Welford's update: stable for long runs).
#[derive(Debug, Clone)]
pub struct SummaryBuilder {
    from: f64,
    periods_end: Option<f64>,
    whole_periods: u64,
    target: f64,
    n: u64,
    mean: f64,
    m2: f64,
    max: f64,
    min: f64,
    lost: u64,
    periods_sum: f64,
    periods_n: u64,
    bounds: Option<(f64, f64)>,
    outside: u64,
    first_outside: Option<f64>,
    actuator_range: Option<(f64, f64)>,
    deviation_max: f64,
    saturated: u64,
}

impl SummaryBuilder {
    pub fn new(scenario: &protocol::Scenario) -> SummaryBuilder {
        let from = scenario.simulation.evaluate_from;
        let h = scenario.simulation.step;
        // Whole periods in [from, duration]: the window is [from, from + m·P) in samples.
        let (periods_end, whole_periods) = match scenario.catenary_period() {
            Some(p) if p > 0.0 => {
                let m = ((scenario.simulation.duration - from + 0.5 * h) / p).floor();
                if m >= 1.0 {
                    (Some(from + m * p), m as u64)
                } else {
                    (None, 0)
                }
            }
            _ => (None, 0),
        };
        SummaryBuilder {
            from,
            periods_end,
            whole_periods,
            target: scenario.controller.target_force,
            n: 0,
            mean: 0.0,
            m2: 0.0,
            max: f64::NEG_INFINITY,
            min: f64::INFINITY,
            lost: 0,
            periods_sum: 0.0,
            periods_n: 0,
            bounds: None,
            outside: 0,
            first_outside: None,
            actuator_range: scenario
                .actuator
                .as_ref()
                .map(|a| (a.force_min, a.force_max)),
            deviation_max: 0.0,
            saturated: 0,
        }
    }

    /// Also counts the samples whose stiffness leaves the design's bounds.
    pub fn with_design_bounds(mut self, k_min: f64, k_max: f64) -> SummaryBuilder {
        self.bounds = Some((k_min, k_max));
        self
    }

    #[inline]
    pub fn add(&mut self, sample: &Sample) {
        if let Some((lo, hi)) = self.bounds {
            if !(lo..=hi).contains(&sample.k) {
                self.outside += 1;
                self.first_outside.get_or_insert(sample.t);
            }
        }
        // Window membership on the integer grid: t_k ≥ from up to half a step of round-off.
        if sample.t < self.from - 1e-9 {
            return;
        }
        let y = sample.y;
        self.n += 1;
        let delta = y - self.mean;
        self.mean += delta / self.n as f64;
        self.m2 += delta * (y - self.mean);
        self.max = self.max.max(y);
        self.min = self.min.min(y);
        if y <= 0.0 {
            self.lost += 1;
        }
        self.deviation_max = self.deviation_max.max((sample.u - self.target).abs());
        if let Some((lo, hi)) = self.actuator_range {
            if !(lo..=hi).contains(&sample.u) {
                self.saturated += 1;
            }
        }
        if let Some(end) = self.periods_end {
            if sample.t < end - 1e-9 {
                self.periods_sum += y;
                self.periods_n += 1;
            }
        }
    }

    pub fn finish(&self) -> Summary {
        let std = if self.n > 0 {
            (self.m2 / self.n as f64).sqrt()
        } else {
            f64::NAN
        };
        let mean = if self.n > 0 { self.mean } else { f64::NAN };
        Summary {
            from: self.from,
            samples: self.n,
            mean,
            std,
            mean_plus_3std: mean + 3.0 * std,
            mean_minus_3std: mean - 3.0 * std,
            max: self.max,
            min: self.min,
            contact_loss_percent: if self.n > 0 {
                100.0 * self.lost as f64 / self.n as f64
            } else {
                f64::NAN
            },
            mean_whole_periods: (self.periods_n > 0)
                .then(|| self.periods_sum / self.periods_n as f64),
            whole_periods: self.whole_periods,
            target: self.target,
            outside_design_bounds: self.outside,
            first_outside_t: self.first_outside,
            ignored_messages: [0; protocol::wire::Rejection::COUNT],
            refused_participants: Vec::new(),
            actuation_deviation_max: self.deviation_max,
            saturation_percent: self
                .actuator_range
                .map(|_| 100.0 * self.saturated as f64 / self.n.max(1) as f64),
        }
    }
}

impl Summary {
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "contact force over t >= {} s ({} samples):\n\
             \x20 Fm        {:10.4} N   (target {} N)\n\
             \x20 sigma     {:10.4} N\n\
             \x20 Fm + 3s   {:10.4} N\n\
             \x20 Fm - 3s   {:10.4} N\n\
             \x20 max       {:10.4} N\n\
             \x20 min       {:10.4} N\n\
             \x20 loss      {:10.4} %   (samples with y <= 0)\n",
            self.from,
            self.samples,
            self.mean,
            self.target,
            self.std,
            self.mean_plus_3std,
            self.mean_minus_3std,
            self.max,
            self.min,
            self.contact_loss_percent
        );
        if let Some(p) = self.saturation_percent {
            s.push_str(&format!(
                "  |u - Fs|  {:10.4} N   (largest command off the static uplift; outside the actuator's range {p:.2} % of the samples)\n",
                self.actuation_deviation_max
            ));
        }
        if let Some(m) = self.mean_whole_periods {
            s.push_str(&format!(
                "  Fm over {} whole span periods {:.6} N (error {:+.2e} N)\n",
                self.whole_periods,
                m,
                m - self.target
            ));
        }
        if let Some(t) = self.first_outside_t {
            s.push_str(&format!(
                "  WARNING: the stiffness left the design's bounds at {} samples (first at t = {t} s):\n  the run is outside what the design certifies (widen catenary.bounds_margin)\n",
                self.outside_design_bounds
            ));
        }
        let ignored: u64 = self.ignored_messages.iter().sum();
        if ignored > 0 {
            let parts: Vec<String> = protocol::wire::Rejection::ALL
                .iter()
                .zip(self.ignored_messages)
                .filter(|(_, n)| *n > 0)
                .map(|(why, n)| format!("{n} {}", why.name()))
                .collect();
            s.push_str(&format!(
                "  ignored {ignored} messages not of this run or not authentic: {}\n",
                parts.join(", ")
            ));
        }
        for who in &self.refused_participants {
            s.push_str(&format!("  refused a second {who}: the role was taken\n"));
        }
        s
    }
}

#[cfg(test)]
#[path = "tests/summary.rs"]
mod tests;
