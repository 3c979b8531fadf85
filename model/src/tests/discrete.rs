//! Unit tests of `src/discrete.rs`.

use super::*;
use crate::integrator::rk4_step;
use crate::Pantograph;

fn pantograph() -> Pantograph {
    Pantograph {
        m1: 8.0,
        b1: 120.0,
        k1: 10_000.0,
        m2: 12.0,
        b2: 30.0,
    }
}

#[test]
fn the_affine_input_step_is_the_converged_integral_of_the_ode() {
    // ż = A(k)·z + g0 + (τ/h)(g1 − g0), integrated by RK4 with fine substeps, against the
    // exponential step: they agree to the fine RK4's truncation.
    let f = pantograph().a(4_000.0);
    let h = 0.02;
    let (g0, g1) = (
        Vector4::new(0.1, -3.0, 0.5, 40.0),
        Vector4::new(-0.2, 7.0, 0.0, -25.0),
    );
    let z0 = Vector4::new(0.01, -0.2, 0.03, 0.4);
    let exact = AffineInputStep::new(&f, h).apply(&z0, &g0, &g1);
    let n = 20_000;
    let dt = h / n as f64;
    let mut z = z0;
    for j in 0..n {
        z = rk4_step(
            |tau, z| f * z + g0 + (g1 - g0) * (tau / h),
            j as f64 * dt,
            &z,
            dt,
        );
    }
    let error = (z - exact).norm() / exact.norm();
    assert!(error < 1e-12, "relative difference {error:e}");
}

#[test]
fn a_stiff_step_stays_exact_where_explicit_rk4_would_blow_up() {
    // A mode at −1e6 rad/s over h = 1 ms: e^{−1000} is 0, and the step's input response is the
    // quasi-static one, g/1e6.
    let mut f = Matrix4::<f64>::zeros();
    f[(0, 0)] = -1e6;
    let g = Vector4::new(1.0, 0.0, 0.0, 0.0);
    let step = AffineInputStep::new(&f, 1e-3);
    let z = step.apply(&Vector4::new(5.0, 0.0, 0.0, 0.0), &g, &g);
    assert!((z[0] - 1e-6).abs() < 1e-15, "{}", z[0]);
}

#[test]
fn zero_order_hold_of_a_first_order_lag_is_the_closed_form() {
    // ẋ = −x/τ + u/τ: Φ = e^{−h/τ}, Γ = 1 − e^{−h/τ}.
    let tau = 0.015;
    let a = DMatrix::from_element(1, 1, -1.0 / tau);
    let b = DMatrix::from_element(1, 1, 1.0 / tau);
    let (phi, gamma) = zero_order_hold(&a, &b, 0.001);
    let d = (-0.001_f64 / tau).exp();
    assert!((phi[(0, 0)] - d).abs() < 1e-15);
    assert!((gamma[(0, 0)] - (1.0 - d)).abs() < 1e-15);
}

#[test]
fn the_rk4_step_in_matrix_form_is_the_rk4_the_observer_of_older_recordings_ran() {
    let f = pantograph().a(2_500.0);
    let h = 0.001;
    let (g0, g1) = (
        Vector4::new(0.0, 2.0, 0.0, 9.0),
        Vector4::new(0.0, -1.0, 0.0, 4.0),
    );
    let z0 = Vector4::new(0.02, 0.1, 0.01, -0.3);
    for n in [1, 3] {
        let dt = h / n as f64;
        let mut z = z0;
        for j in 0..n {
            z = rk4_step(
                |tau, z| f * z + g0 + (g1 - g0) * (tau / h),
                j as f64 * dt,
                &z,
                dt,
            );
        }
        let closed = AffineInputStep::rk4(&f, h, n).apply(&z0, &g0, &g1);
        assert!(
            (z - closed).norm() <= 1e-13 * z.norm(),
            "{n}: {z} vs {closed}"
        );
    }
}

#[test]
fn advancing_one_state_is_the_step_of_the_matrices() {
    let f = pantograph().a(4_000.0);
    let (g0, g1) = (
        Vector4::new(0.0, 2.0, 0.0, 9.0),
        Vector4::new(1.0, -1.0, 0.0, 4.0),
    );
    let z0 = Vector4::new(0.02, 0.1, 0.01, -0.3);
    let h = 0.003;
    let a = AffineInputStep::new(&f, h).apply(&z0, &g0, &g1);
    let b = AffineInputStep::advance(&f, h, &z0, &g0, &g1);
    assert!((a - b).norm() <= 1e-13 * a.norm(), "{a} vs {b}");
}
