//! Exact discretisation of linear dynamics over one communication step, by matrix exponential
//! (nalgebra's Padé scaling and squaring): the cost of a step does not depend on how fast the
//! dynamics are, which is what lets a fast observer (small γ, large L) run at any h.

use nalgebra::{DMatrix, Matrix4, SMatrix, Vector4};

/// The exact step of ż = F·z + g(τ) over [0, h] for an input g affine in τ,
/// g(τ) = g₀ + (τ/h)·(g₁ − g₀): z(h) = Φ·z(0) + Γ₀·g₀ + Γ₁·(g₁ − g₀), with
/// Φ = e^{Fh}, Γ₀ = ∫₀ʰ e^{F(h−τ)} dτ and Γ₁ = ∫₀ʰ e^{F(h−τ)} (τ/h) dτ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineInputStep {
    pub phi: Matrix4<f64>,
    pub gamma0: Matrix4<f64>,
    pub gamma1: Matrix4<f64>,
}

impl AffineInputStep {
    /// From the exponential of [[F·h, I·h, 0], [0, 0, I], [0, 0, 0]] in the normalised time
    /// s = τ/h: the state [z, a, b] with a = g(s), b = g₁ − g₀ (da/ds = b, db/ds = 0).
    pub fn new(f: &Matrix4<f64>, h: f64) -> AffineInputStep {
        let mut m = SMatrix::<f64, 12, 12>::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(f * h));
        m.fixed_view_mut::<4, 4>(0, 4)
            .copy_from(&(Matrix4::identity() * h));
        m.fixed_view_mut::<4, 4>(4, 8)
            .copy_from(&Matrix4::identity());
        let e = m.exp();
        AffineInputStep {
            phi: e.fixed_view::<4, 4>(0, 0).into_owned(),
            gamma0: e.fixed_view::<4, 4>(0, 4).into_owned(),
            gamma1: e.fixed_view::<4, 4>(0, 8).into_owned(),
        }
    }

    /// The step that `substeps` classical RK4 steps take of the same ODE, with g evaluated at
    /// the stages' times (the observer of older recordings). It is linear in z(0), g₀ and g₁:
    /// RK4 applied to the autonomous system [z, a, b], da/dτ = b/h, integrates a exactly, so its
    /// stages see g where the non-autonomous RK4 evaluates it; one step is the polynomial
    /// I + X + X²/2 + X³/6 + X⁴/24 of its matrix X.
    pub fn rk4(f: &Matrix4<f64>, h: f64, substeps: u32) -> AffineInputStep {
        let n = substeps.max(1);
        let dt = h / n as f64;
        let mut x = SMatrix::<f64, 12, 12>::zeros();
        x.fixed_view_mut::<4, 4>(0, 0).copy_from(&(f * dt));
        x.fixed_view_mut::<4, 4>(0, 4)
            .copy_from(&(Matrix4::identity() * dt));
        x.fixed_view_mut::<4, 4>(4, 8)
            .copy_from(&(Matrix4::identity() * (dt / h)));
        let x2 = x * x;
        let x3 = x2 * x;
        let one = SMatrix::<f64, 12, 12>::identity() + x + x2 / 2.0 + x3 / 6.0 + x3 * x / 24.0;
        // one^n by repeated squaring.
        let (mut total, mut power, mut left) = (SMatrix::<f64, 12, 12>::identity(), one, n);
        while left > 0 {
            if left & 1 == 1 {
                total *= power;
            }
            power *= power;
            left >>= 1;
        }
        AffineInputStep {
            phi: total.fixed_view::<4, 4>(0, 0).into_owned(),
            gamma0: total.fixed_view::<4, 4>(0, 4).into_owned(),
            gamma1: total.fixed_view::<4, 4>(0, 8).into_owned(),
        }
    }

    /// z(h) of the same ODE for one z(0) and one input, from the exponential of the 6 × 6
    /// [[F·h, g₀·h, (g₁ − g₀)·h], [0, 0, 0], [0, 1, 0]] (the state [z, 1, s]): an eighth of the
    /// work of [`AffineInputStep::new`], for dynamics that change every step.
    pub fn advance(
        f: &Matrix4<f64>,
        h: f64,
        z: &Vector4<f64>,
        g0: &Vector4<f64>,
        g1: &Vector4<f64>,
    ) -> Vector4<f64> {
        let mut m = SMatrix::<f64, 6, 6>::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(f * h));
        m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(g0 * h));
        m.fixed_view_mut::<4, 1>(0, 5).copy_from(&((g1 - g0) * h));
        m[(5, 4)] = 1.0;
        let e = m.exp();
        e.fixed_view::<4, 4>(0, 0) * z + e.fixed_view::<4, 1>(0, 4)
    }

    /// z(h) from z(0) and the input at both ends of the step.
    #[inline]
    pub fn apply(&self, z: &Vector4<f64>, g0: &Vector4<f64>, g1: &Vector4<f64>) -> Vector4<f64> {
        self.phi * z + self.gamma0 * g0 + self.gamma1 * (g1 - g0)
    }
}

/// The zero-order-hold discretisation of ẋ = A·x + B·u over h: (e^{Ah}, ∫₀ʰ e^{Aτ} dτ·B), from
/// the exponential of [[A·h, B·h], [0, 0]].
pub fn zero_order_hold(a: &DMatrix<f64>, b: &DMatrix<f64>, h: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut big = DMatrix::<f64>::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * h));
    big.view_mut((0, n), (n, m)).copy_from(&(b * h));
    let e = big.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

#[cfg(test)]
#[path = "tests/discrete.rs"]
mod tests;
