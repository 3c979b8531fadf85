//! Fixed-step explicit integration.

use nalgebra::Vector4;

/// One classical Runge-Kutta (RK4) step of ż = f(t, z) from t to t + dt.
#[inline]
pub fn rk4_step<F>(f: F, t: f64, z: &Vector4<f64>, dt: f64) -> Vector4<f64>
where
    F: Fn(f64, &Vector4<f64>) -> Vector4<f64>,
{
    let half = 0.5 * dt;
    let k1 = f(t, z);
    let k2 = f(t + half, &(z + k1 * half));
    let k3 = f(t + half, &(z + k2 * half));
    let k4 = f(t + dt, &(z + k3 * dt));
    z + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_a_harmonic_oscillator() {
        // ẍ = −ω²x, exact solution cos(ωt). Halving dt must cut the error by about 2^4.
        let omega = 40.0;
        let f = |_t: f64, z: &Vector4<f64>| Vector4::new(z[1], -omega * omega * z[0], 0.0, 0.0);
        let error = |n: usize| {
            let dt = 1.0 / n as f64;
            let mut z = Vector4::new(1.0, 0.0, 0.0, 0.0);
            for i in 0..n {
                z = rk4_step(f, i as f64 * dt, &z, dt);
            }
            (z[0] - omega.cos()).abs()
        };
        let (coarse, fine) = (error(2000), error(4000));
        let ratio = coarse / fine;
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
        assert!(fine < 1e-7, "{fine}");
    }

    #[test]
    fn rk4_uses_the_stage_times() {
        // ż = t integrates to t²/2 exactly (RK4 is exact on polynomials of degree ≤ 4 in t).
        let f = |t: f64, _z: &Vector4<f64>| Vector4::new(t, 0.0, 0.0, 0.0);
        let z = rk4_step(f, 1.0, &Vector4::zeros(), 0.5);
        assert!((z[0] - (1.5f64.powi(2) - 1.0) / 2.0).abs() < 1e-15);
    }
}
