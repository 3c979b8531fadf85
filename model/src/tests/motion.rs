//! Speed profiles: the closed-form s(t) against numerical integration of ds/dt.

use super::*;

/// Classical RK4 of ds/dt = f(t, s) from (0, s0) to t_end with n steps; returns s at every step.
fn integrate(f: impl Fn(f64, f64) -> f64, s0: f64, t_end: f64, n: usize) -> Vec<(f64, f64)> {
    let dt = t_end / n as f64;
    let mut s = s0;
    let mut out = vec![(0.0, s0)];
    for i in 0..n {
        let t = i as f64 * dt;
        let k1 = f(t, s);
        let k2 = f(t + 0.5 * dt, s + 0.5 * dt * k1);
        let k3 = f(t + 0.5 * dt, s + 0.5 * dt * k2);
        let k4 = f(t + dt, s + dt * k3);
        s += dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4);
        out.push(((i + 1) as f64 * dt, s));
    }
    out
}

/// v linear between points, held after the last; the reference the profile must integrate.
fn piecewise_linear(points: &[(f64, f64)], x: f64) -> f64 {
    let last = points[points.len() - 1];
    if x >= last.0 {
        return last.1;
    }
    let i = points.partition_point(|p| p.0 <= x).max(1) - 1;
    let ((x0, v0), (x1, v1)) = (points[i], points[i + 1]);
    v0 + (v1 - v0) * (x - x0) / (x1 - x0)
}

fn kmh(v: f64) -> f64 {
    v / 3.6
}

#[test]
fn constant_speed_is_the_paper_plants_motion() {
    let p = SpeedProfile::constant(kmh(300.0)).unwrap();
    for i in 0..100 {
        let t = i as f64 * 0.0137;
        assert_eq!(p.position(t), kmh(300.0) * t);
        assert_eq!(p.speed(t), kmh(300.0));
    }
    assert_eq!(p.route(5.0), (0.0, kmh(300.0) * 5.0));
}

#[test]
fn speed_linear_in_time_integrates_exactly() {
    // 200 → 320 km/h, cruise, brake to a stop, stand still, start again.
    let points = [
        (0.0, kmh(200.0)),
        (20.0, kmh(320.0)),
        (30.0, kmh(320.0)),
        (70.0, 0.0),
        (75.0, 0.0),
        (80.0, 5.0),
    ];
    let p = SpeedProfile::in_time(&points).unwrap();
    let reference = integrate(|t, _| piecewise_linear(&points, t), 0.0, 90.0, 900_000);
    let mut worst = 0.0f64;
    for &(t, s) in reference.iter().step_by(97) {
        worst = worst.max((p.position(t) - s).abs());
        assert!(
            (p.speed(t) - piecewise_linear(&points, t)).abs() < 1e-9,
            "t = {t}"
        );
    }
    assert!(worst < 1e-6, "max |s − s_rk4| = {worst} m");
    eprintln!("in time: max |s − s_rk4| = {worst:e} m");
    // Knots: the trapezoid areas, exactly.
    let at_20 = 20.0 * 0.5 * (kmh(200.0) + kmh(320.0));
    assert!((p.position(20.0) - at_20).abs() < 1e-9);
    assert_eq!(p.position(72.0), p.position(75.0));
    // After the last point the speed is held.
    assert!((p.position(100.0) - p.position(90.0) - 50.0).abs() < 1e-9);
}

#[test]
fn speed_linear_in_position_integrates_exactly() {
    // Accelerate over 2 km, cruise, brake over 1 km, a flat g = 0 segment, then speed up.
    let points = [
        (100.0, kmh(200.0)),
        (2100.0, kmh(320.0)),
        (3000.0, kmh(320.0)),
        (4000.0, kmh(100.0)),
        (4500.0, kmh(100.0)),
        (4600.0, kmh(140.0)),
    ];
    let p = SpeedProfile::in_position(&points).unwrap();
    assert_eq!(p.position(0.0), 100.0);
    let reference = integrate(|_, s| piecewise_linear(&points, s), 100.0, 120.0, 1_200_000);
    let mut worst = 0.0f64;
    for &(t, s) in reference.iter().step_by(101) {
        worst = worst.max((p.position(t) - s).abs());
        // The speed at time t is the profile's v at the position reached.
        let v = piecewise_linear(&points, p.position(t));
        assert!((p.speed(t) - v).abs() < 1e-9 * v.max(1.0), "t = {t}");
    }
    assert!(worst < 1e-6, "max |s − s_rk4| = {worst} m");
    eprintln!("in position: max |s − s_rk4| = {worst:e} m");
    // Position is continuous and reaches each knot.
    let (lo, hi) = p.route(120.0);
    assert_eq!(lo, 100.0);
    assert!(hi > 4600.0);
}

#[test]
fn tiny_slopes_in_position_match_constant_speed() {
    // g = 1e-14 1/s: (e^{gτ} − 1)/g through expm1 must equal τ to round-off.
    let p = SpeedProfile::in_position(&[(0.0, 50.0), (1000.0, 50.0 + 1e-11)]).unwrap();
    for t in [0.5, 3.0, 19.9] {
        assert!(
            (p.position(t) - 50.0 * t).abs() < 1e-10,
            "{}",
            p.position(t)
        );
    }
}

#[test]
fn braking_to_zero_in_position_approaches_but_never_passes_the_point() {
    let p = SpeedProfile::in_position(&[(0.0, 20.0), (100.0, 0.0), (200.0, 10.0)]).unwrap();
    // v = 20 − 0.2 s ⇒ s = 100 (1 − e^{−0.2 t}).
    for t in [1.0f64, 5.0, 20.0, 100.0] {
        let exact = 100.0 * -(-0.2 * t).exp_m1();
        assert!((p.position(t) - exact).abs() < 1e-9, "t = {t}");
        assert!((p.speed(t) - 20.0 * (-0.2 * t).exp()).abs() < 1e-9);
    }
    assert!(p.position(1e6) <= 100.0);
}

#[test]
fn starting_from_rest_in_time_is_allowed() {
    let p = SpeedProfile::in_time(&[(0.0, 0.0), (10.0, 20.0)]).unwrap();
    assert_eq!(p.position(0.0), 0.0);
    assert!((p.position(4.0) - 16.0).abs() < 1e-12); // a = 2 m/s², s = a t²/2
    assert!((p.position(12.0) - (100.0 + 40.0)).abs() < 1e-12);
    // Before t = 0 the first speed is extrapolated.
    assert_eq!(p.position(-1.0), 0.0);
}

#[test]
fn bad_profiles_are_rejected() {
    use MotionError::*;
    assert_eq!(SpeedProfile::in_time(&[]), Err(NoPoints));
    assert_eq!(
        SpeedProfile::in_time(&[(1.0, 10.0)]),
        Err(FirstTimeNotZero { t: 1.0 })
    );
    assert!(matches!(
        SpeedProfile::in_time(&[(0.0, 10.0), (0.0, 20.0)]),
        Err(NotIncreasing { index: 1, .. })
    ));
    assert!(matches!(
        SpeedProfile::in_position(&[(0.0, 10.0), (5.0, -1.0)]),
        Err(NegativeSpeed { index: 1, .. })
    ));
    assert!(matches!(
        SpeedProfile::in_position(&[(0.0, 10.0), (f64::NAN, 1.0)]),
        Err(NotFinite {
            index: 1,
            quantity: "s",
            ..
        })
    ));
    assert_eq!(
        SpeedProfile::in_position(&[(5.0, 0.0), (10.0, 3.0)]),
        Err(StartsFromRest { s: 5.0 })
    );
    assert!(SpeedProfile::constant(-1.0).is_err());
    assert!(SpeedProfile::constant(f64::INFINITY).is_err());
}
