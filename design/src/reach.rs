//! How much of the contact force a frame actuator can move, band by band: the gain |F/u| from
//! the actuator's command u to the contact force F of the scenario's pantograph on the FE line
//! at rest (its driving-point dynamic stiffness D(ω), [`crate::receptance`]), through the
//! actuator's first-order lag. Divided into the contact force's σ in a band it gives the
//! command (rms) that would cancel that band: what the actuator would need, against what its
//! force range holds. `orchestrator compare` prints it for the FE scenarios.
//!
//! The pantograph is the paper's 2-DOF one (head m1 on k1 and b1 to the frame m2, the frame to
//! ground by b2 only; the actuator pushes the frame), linearised about the static contact:
//!
//! ```text
//! head:   m1·s²·x1 = S·(x2 − x1) − F,      S = k1 + b1·s,  F = D(ω)·x1
//! frame:  m2·s²·x2 = u/(1 + τ·s) − S·(x2 − x1) − b2·s·x2
//! ```

use nalgebra::Complex;
use protocol::scenario::PantographConfig;
use serde::Serialize;

use crate::receptance::{at_three_positions, band_frequencies, log_mean, POINTS_PER_BAND};
use crate::DesignError;

/// The bands, Hz: the span passing and its first harmonic (to 2 Hz at 250–300 km/h), the
/// head–frame mode and the lower span harmonics, up to the dropper passing (10.7–12.8 Hz),
/// the rest of EN 50318's 0–20 Hz, and above it. The gain is sampled from 0.5 Hz (below, the
/// 600 m line's few standing waves say nothing of a moving contact) to 50 Hz.
pub const BANDS: [(f64, f64); 5] = [
    (0.0, 2.0),
    (2.0, 5.0),
    (5.0, 12.0),
    (12.0, 20.0),
    (20.0, 50.0),
];

/// The gain over one band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BandGain {
    pub from_hz: f64,
    pub to_hz: f64,
    /// Geometric mean of |F/u| over the band and the three positions (support, quarter span,
    /// mid-span of the first evaluated span), N/N.
    pub force_per_command: f64,
    /// The largest |F/u| in the band at those positions, N/N (for bounds).
    pub max_force_per_command: f64,
}

/// F/u at ω (rad/s) on a wire of dynamic stiffness `d`, with the actuator's time constant `tau`
/// (s; 0: no lag).
pub fn force_per_command(p: &PantographConfig, tau: f64, d: Complex<f64>, w: f64) -> Complex<f64> {
    let s = Complex::new(0.0, w);
    let suspension = p.k1 + s * p.b1;
    let head = s * s * p.m1 + suspension + d;
    let frame = s * s * p.m2 + suspension + s * p.b2 - suspension * suspension / head;
    let lag = Complex::new(1.0, 0.0) / (Complex::new(1.0, 0.0) + s * tau);
    // x2 = lag·u / frame, x1 = S·x2 / head, F = D·x1.
    d * suspension / head * lag / frame
}

/// [`BANDS`] on the scenario's FE line (a finite-element scenario only).
pub fn on_fe(scenario: &protocol::Scenario) -> Result<Vec<BandGain>, DesignError> {
    let sampled: Vec<(f64, f64)> = BANDS.iter().map(|(lo, hi)| (lo.max(0.5), *hi)).collect();
    let freqs = band_frequencies(&sampled);
    let tau = scenario.actuator.as_ref().map_or(0.0, |a| a.time_constant);
    let lines = at_three_positions(scenario, &freqs)?;
    Ok(BANDS
        .iter()
        .enumerate()
        .map(|(b, (lo, hi))| {
            let band = b * POINTS_PER_BAND..(b + 1) * POINTS_PER_BAND;
            let gains: Vec<f64> = lines
                .iter()
                .flat_map(|(_, d)| freqs[band.clone()].iter().zip(&d[band.clone()]))
                .map(|(f, d)| {
                    let w = 2.0 * std::f64::consts::PI * f;
                    force_per_command(&scenario.pantograph, tau, *d, w).norm()
                })
                .collect();
            BandGain {
                from_hz: *lo,
                to_hz: *hi,
                force_per_command: log_mean(gains.iter().copied()),
                max_force_per_command: gains.iter().copied().fold(0.0, f64::max),
            }
        })
        .collect())
}

/// The gains as the design report prints them: one line, |F/u| per band.
pub fn to_text(gains: &[BandGain]) -> String {
    let mut s = String::from(
        "actuator reach over the contact force on the FE line at rest (|F/u|, the command to \
         the contact force with the actuator's lag; geometric mean over the band, support to \
         mid-span; 1 = all of it):\n ",
    );
    for g in gains {
        s.push_str(&format!(
            " {}-{} Hz {:.3} (max {:.3})",
            g.from_hz, g.to_hz, g.force_per_command, g.max_force_per_command
        ));
    }
    s.push('\n');
    s
}

/// The smallest σ (N) that a command of at most `budget` N rms can leave of a contact force
/// whose σ per band is `passive` (the passive run's, N), by superposition on the linearised
/// loop: a command u_b (rms) in band b moves the force there by at most g_b·u_b (`gains`, one
/// per band), so σ_b ≥ σ_b,passive − g_b·u_b, with Σ u_b² ≤ budget². The best split of the
/// budget over the bands (u_b = g_b·σ_b / (g_b² + μ), μ found by bisection) leaves
/// σ_b·μ/(g_b² + μ) in each.
pub fn floor(passive: &[f64], gains: &[f64], budget: f64) -> f64 {
    let split = |mu: f64| -> (f64, f64) {
        let (mut spent, mut left) = (0.0, 0.0);
        for (s, &g) in passive.iter().zip(gains) {
            let u = if mu == 0.0 {
                s / g
            } else {
                g * s / (g * g + mu)
            };
            spent += u * u;
            left += (s * mu / (g * g + mu)).powi(2);
        }
        (spent, left.sqrt())
    };
    if split(0.0).0 <= budget * budget {
        return 0.0;
    }
    // The budget falls as μ grows: bisect (in log μ) for Σ u_b² = budget².
    let (mut lo, mut hi) = (1e-12f64, 1e12f64);
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if split(mid).0 > budget * budget {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    split(hi).1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> PantographConfig {
        PantographConfig {
            m1: 8.0,
            b1: 120.0,
            k1: 10_000.0,
            m2: 12.0,
            b2: 30.0,
            initial_state: [0.0; 4],
        }
    }

    #[test]
    fn the_floor_spends_the_command_where_it_buys_most() {
        // One band: the whole budget there, σ − g·budget left (or nothing).
        assert!((floor(&[30.0], &[0.1], 100.0) - 20.0).abs() < 1e-6);
        assert_eq!(floor(&[30.0], &[1.0], 100.0), 0.0);
        // Two bands, one cheap: cancelling 10 N at gain 1 costs 10 N rms; the rest,
        // √(100² − 10²) ≈ 99.5 N rms at gain 0.01, buys ≈ 1 N of 40 N. The optimum splits the
        // budget a little differently, within a millinewton of that.
        let f = floor(&[10.0, 40.0], &[1.0, 0.01], 100.0);
        assert!(f < 40.0 - 0.99 && f > 40.0 - 1.0 - 1e-3, "{f}");
        // More budget never leaves more.
        let less = floor(&[10.0, 40.0], &[0.5, 0.05], 50.0);
        let more = floor(&[10.0, 40.0], &[0.5, 0.05], 200.0);
        assert!(more < less, "{more} vs {less}");
    }

    #[test]
    fn a_static_command_reaches_the_contact_whole() {
        // At rest the springs pass all of it: F = u, whatever the wire's stiffness.
        for k in [500.0, 4_000.0, 1e6] {
            let g = force_per_command(&paper(), 0.02, Complex::new(k, 0.0), 0.0);
            assert!((g - Complex::new(1.0, 0.0)).norm() < 1e-12, "{k}: {g}");
        }
    }

    #[test]
    fn the_gain_has_the_closed_forms_of_its_limits() {
        let p = paper();
        let w = 2.0 * std::f64::consts::PI * 15.0;
        let s = Complex::new(0.0, w);
        let tau = 0.02;
        let lag = Complex::new(1.0, 0.0) / (Complex::new(1.0, 0.0) + s * tau);
        // No wire: no contact force.
        assert_eq!(
            force_per_command(&p, tau, Complex::new(0.0, 0.0), w),
            Complex::new(0.0, 0.0)
        );
        // A rigid wire holds the head: F is what the suspension passes from the frame,
        // S/(m2·s² + b2·s + S) of the lagged command.
        let suspension = p.k1 + s * p.b1;
        let rigid = suspension / (s * s * p.m2 + s * p.b2 + suspension) * lag;
        let g = force_per_command(&p, tau, Complex::new(1e12, 0.0), w);
        assert!((g - rigid).norm() < 1e-6 * rigid.norm(), "{g} vs {rigid}");
        // The lag alone: without it the gain is larger by |1 + iωτ|.
        let d = Complex::new(50_000.0, 2_000.0);
        let ratio =
            force_per_command(&p, 0.0, d, w).norm() / force_per_command(&p, tau, d, w).norm();
        assert!((ratio - (1.0 + (w * tau).powi(2)).sqrt()).abs() < 1e-12);
    }
}
