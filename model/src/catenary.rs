//! Catenary stiffness seen by the pantograph head, as a function of the position s along the line.

use std::f64::consts::PI;

/// A catenary model: the equivalent stiffness at position s (m), and its bounds over the line.
pub trait Catenary: Send + Sync {
    /// Equivalent stiffness k(s), N/m.
    fn stiffness(&self, s: f64) -> f64;
    /// (K̲, K̄): the bounds the controller and observer must be designed for.
    fn stiffness_bounds(&self) -> (f64, f64);
    /// Bounds of k(s) for s in [s0, s1], the route of a run. The default, the bounds over the
    /// whole line, is valid for any route (only tighter bounds need an override).
    fn stiffness_bounds_over(&self, s0: f64, s1: f64) -> (f64, f64) {
        let _ = (s0, s1);
        self.stiffness_bounds()
    }
}

/// Eq. (2) written in position: k(s) = K0·(1 + v·cos(2π s / L)); with s = V·t this is the
/// paper's k(t) = K0·(1 + v·cos(2π V t / L)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoStiffness {
    pub k0: f64,
    pub v: f64,
    pub span: f64,
}

impl TwoStiffness {
    /// The two-stiffness catenary of a scenario (None when K0, v or span is missing).
    pub fn from_config(c: &protocol::scenario::CatenaryConfig) -> Option<Self> {
        Some(TwoStiffness {
            k0: c.k0?,
            v: c.v?,
            span: c.span?,
        })
    }
}

impl Catenary for TwoStiffness {
    #[inline]
    fn stiffness(&self, s: f64) -> f64 {
        self.k0 * (1.0 + self.v * (2.0 * PI * s / self.span).cos())
    }

    fn stiffness_bounds(&self) -> (f64, f64) {
        (self.k0 * (1.0 - self.v), self.k0 * (1.0 + self.v))
    }
}

/// Train motion along the line: position as a function of time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantSpeed {
    /// m/s
    pub speed: f64,
}

impl ConstantSpeed {
    #[inline]
    pub fn position(&self, t: f64) -> f64 {
        self.speed * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_stiffness_spans_its_bounds_once_per_span() {
        let c = TwoStiffness {
            k0: 3600.0,
            v: 0.5,
            span: 65.0,
        };
        assert_eq!(c.stiffness(0.0), 5400.0);
        assert!((c.stiffness(32.5) - 1800.0).abs() < 1e-9);
        assert!((c.stiffness(65.0) - 5400.0).abs() < 1e-9);
        assert_eq!(c.stiffness_bounds(), (1800.0, 5400.0));
        for i in 0..1000 {
            let k = c.stiffness(i as f64 * 0.37);
            assert!((1800.0 - 1e-9..=5400.0 + 1e-9).contains(&k));
        }
    }

    #[test]
    fn position_form_equals_the_papers_time_form() {
        let c = TwoStiffness {
            k0: 3600.0,
            v: 0.5,
            span: 65.0,
        };
        let motion = ConstantSpeed { speed: 300.0 / 3.6 };
        for i in 0..100 {
            let t = i as f64 * 0.0137;
            let paper = 3600.0 * (1.0 + 0.5 * (2.0 * PI * motion.speed / 65.0 * t).cos());
            assert!((c.stiffness(motion.position(t)) - paper).abs() < 1e-9);
        }
    }
}
