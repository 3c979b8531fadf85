//! The PAC state-space model (eq. 1) and its two-vertex multiple model (eqs. 3-5, ERRATA 1).
//!
//! State z = [x1, ẋ1, x2, ẋ2]: head displacement and speed, frame displacement and speed.
//! Input u: actuator force on the frame. Output y = k·x1: the contact force.

use nalgebra::{Matrix4, Matrix5, RowVector4, RowVector5, Vector4, Vector5};

/// Lumped 2-DOF pantograph parameters (Table 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pantograph {
    pub m1: f64,
    pub b1: f64,
    pub k1: f64,
    pub m2: f64,
    pub b2: f64,
}

impl Pantograph {
    pub fn from_config(c: &protocol::scenario::PantographConfig) -> Self {
        Pantograph {
            m1: c.m1,
            b1: c.b1,
            k1: c.k1,
            m2: c.m2,
            b2: c.b2,
        }
    }

    /// A(k) of eq. (1) for a frozen catenary stiffness k.
    pub fn a(&self, k: f64) -> Matrix4<f64> {
        let Pantograph { m1, b1, k1, m2, b2 } = *self;
        Matrix4::new(
            0.0,
            1.0,
            0.0,
            0.0,
            -(k1 + k) / m1,
            -b1 / m1,
            k1 / m1,
            b1 / m1,
            0.0,
            0.0,
            0.0,
            1.0,
            k1 / m2,
            b1 / m2,
            -k1 / m2,
            -(b1 + b2) / m2,
        )
    }

    /// B of eq. (1): the actuator acts on the frame.
    pub fn b(&self) -> Vector4<f64> {
        Vector4::new(0.0, 0.0, 0.0, 1.0 / self.m2)
    }

    /// C(k) of eq. (1): y = k·x1.
    pub fn c(k: f64) -> RowVector4<f64> {
        RowVector4::new(k, 0.0, 0.0, 0.0)
    }

    /// ż = A(k)·z + B·u, written out: the hot path of both plant and observer.
    #[inline]
    pub fn derivative(&self, z: &Vector4<f64>, k: f64, u: f64) -> Vector4<f64> {
        let Pantograph { m1, b1, k1, m2, b2 } = *self;
        let head = (-(k1 + k) * z[0] - b1 * z[1] + k1 * z[2] + b1 * z[3]) / m1;
        let frame = (k1 * z[0] + b1 * z[1] - k1 * z[2] - (b1 + b2) * z[3] + u) / m2;
        Vector4::new(z[1], head, z[3], frame)
    }

    /// F(k) of eq. (9): the plant augmented with the integrator ẇ = y_d − k·x1.
    pub fn augmented_a(&self, k: f64) -> Matrix5<f64> {
        let mut f = Matrix5::zeros();
        f.fixed_view_mut::<4, 4>(0, 0).copy_from(&self.a(k));
        f.fixed_view_mut::<1, 4>(4, 0).copy_from(&(-Self::c(k)));
        f
    }

    /// G of eq. (9).
    pub fn augmented_b(&self) -> Vector5<f64> {
        let b = self.b();
        Vector5::new(b[0], b[1], b[2], b[3], 0.0)
    }

    /// Closed-loop matrix F(k) − G·K of the augmented system under u = −K·z^a.
    pub fn closed_loop(&self, k: f64, gain: &RowVector5<f64>) -> Matrix5<f64> {
        self.augmented_a(k) - self.augmented_b() * gain
    }
}

/// The polytope k ∈ [K̲, K̄] with the corrected vertex pairing of ERRATA 1:
/// vertex 1 is built with K̲ (where μ1 = 1), vertex 2 with K̄.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polytope {
    pub k_min: f64,
    pub k_max: f64,
}

impl Polytope {
    pub fn new(k_min: f64, k_max: f64) -> Self {
        Polytope { k_min, k_max }
    }

    /// The stiffness of vertex `i` (0 → K̲, 1 → K̄).
    pub fn vertex(&self, i: usize) -> f64 {
        if i == 0 {
            self.k_min
        } else {
            self.k_max
        }
    }

    /// Weights (μ1, μ2) of eq. (4); μ1 = 1 at K̲. A degenerate polytope (K̲ = K̄) gives (1, 0).
    /// Outside the polytope the weights extrapolate linearly (one of them becomes negative).
    #[inline]
    pub fn weights(&self, k: f64) -> (f64, f64) {
        let width = self.k_max - self.k_min;
        if width <= 0.0 {
            return (1.0, 0.0);
        }
        let mu1 = (self.k_max - k) / width;
        (mu1, 1.0 - mu1)
    }

    /// `n` equally spaced stiffness values from K̲ to K̄, both included.
    pub fn grid(&self, n: usize) -> Vec<f64> {
        let n = n.max(2);
        (0..n)
            .map(|i| self.k_min + (self.k_max - self.k_min) * i as f64 / (n - 1) as f64)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE_1: Pantograph = Pantograph {
        m1: 8.0,
        b1: 120.0,
        k1: 10000.0,
        m2: 12.0,
        b2: 30.0,
    };

    #[test]
    fn mu_blend_of_vertices_equals_the_model_across_the_polytope() {
        let poly = Polytope::new(1800.0, 5400.0);
        let (a1, a2) = (TABLE_1.a(poly.k_min), TABLE_1.a(poly.k_max));
        let (c1, c2) = (Pantograph::c(poly.k_min), Pantograph::c(poly.k_max));
        for k in poly.grid(1001) {
            let (mu1, mu2) = poly.weights(k);
            assert!(mu1 >= -1e-15 && mu2 >= -1e-15 && (mu1 + mu2 - 1.0).abs() < 1e-15);
            let a_err = (mu1 * a1 + mu2 * a2 - TABLE_1.a(k)).abs().max();
            let c_err = (mu1 * c1 + mu2 * c2 - Pantograph::c(k)).abs().max();
            // Entries are up to ~700 (A) and 5400 (C): a few ulps of those.
            assert!(a_err < 1e-12, "A blend off by {a_err} at k = {k}");
            assert!(c_err < 1e-11, "C blend off by {c_err} at k = {k}");
        }
    }

    #[test]
    fn paper_pairing_of_eq_5_is_wrong_by_450() {
        // ERRATA 1: pairing A1 with K̄ (as printed) misses A(k) by (K̄ − K̲)/m1 = 450 at the ends.
        let poly = Polytope::new(1800.0, 5400.0);
        let (mu1, mu2) = poly.weights(poly.k_min);
        let printed = mu1 * TABLE_1.a(poly.k_max) + mu2 * TABLE_1.a(poly.k_min);
        let err = (printed - TABLE_1.a(poly.k_min)).abs().max();
        assert!((err - 450.0).abs() < 1e-9, "{err}");
    }

    #[test]
    fn derivative_matches_the_matrices() {
        let z = Vector4::new(0.01, -0.2, 0.03, 0.4);
        for &(k, u) in &[(1800.0, 0.0), (3600.0, 120.0), (5400.0, -50.0)] {
            let reference = TABLE_1.a(k) * z + TABLE_1.b() * u;
            assert!((TABLE_1.derivative(&z, k, u) - reference).abs().max() < 1e-12);
        }
    }

    #[test]
    fn augmented_system_holds_the_integrator() {
        let f = TABLE_1.augmented_a(3600.0);
        assert_eq!(f[(4, 0)], -3600.0);
        assert_eq!(f.column(4).abs().max(), 0.0);
        assert_eq!(f.fixed_view::<4, 4>(0, 0), TABLE_1.a(3600.0));
        assert_eq!(TABLE_1.augmented_b()[3], 1.0 / 12.0);
    }
}
