use super::*;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap()
}

fn input(force: f64, stiffness: f64, previous_actuation: f64) -> ObserverInput {
    ObserverInput {
        force,
        stiffness,
        previous_actuation,
        readings: protocol::signals::Readings::none(),
    }
}

#[test]
fn first_output_is_the_initial_estimate() {
    let mut s = paper();
    s.observer.initial_estimate = [1.0, 2.0, 3.0, 4.0];
    let mut obs = Observer::new(
        &s,
        Polytope::new(1800.0, 5400.0),
        ObserverGains::Normalized([9.0; 4]),
        ObserverIntegration::Exact,
    );
    obs.initialize().unwrap();
    obs.set_inputs(&input(50.0, 3000.0, 7.0));
    assert_eq!(obs.outputs(), [1.0, 2.0, 3.0, 4.0]);
}

#[test]
fn consistent_measurements_give_the_open_loop_model() {
    // If the measurements equal k·ẑ1 of the model trajectory the correction vanishes (to the
    // interpolation error of y) and the estimate follows the model.
    let s = paper();
    let poly = Polytope::new(1800.0, 5400.0);
    let gains = ObserverGains::Paper([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]]);
    for integration in [
        ObserverIntegration::Exact,
        ObserverIntegration::Rk4 { substeps: 1 },
    ] {
        consistent_measurements_follow_the_model(&s, poly, gains, integration);
    }
}

fn consistent_measurements_follow_the_model(
    s: &Scenario,
    poly: Polytope,
    gains: ObserverGains,
    integration: ObserverIntegration,
) {
    let mut obs = Observer::new(s, poly, gains, integration);
    obs.initialize().unwrap();
    let k = 3000.0;
    obs.set_inputs(&input(0.0, k, 0.0));
    obs.do_step(0).unwrap();
    let p = Pantograph::from_config(&s.pantograph);
    let model = rk4_step(
        |_t, z| p.derivative(z, k, 12.0),
        0.0,
        &Vector4::zeros(),
        1e-3,
    );
    obs.set_inputs(&input(k * model[0], k, 12.0));
    let est = Vector4::from(obs.outputs());
    // Only the linear interpolation of y between the samples perturbs the estimate.
    assert!(
        (est - model).abs().max() < 1e-4 * model.abs().max(),
        "{integration:?}: {est} vs {model}"
    );
}

#[test]
fn outputs_are_pure_and_do_step_commits_them() {
    let s = paper();
    let poly = Polytope::new(1800.0, 5400.0);
    let mut obs = Observer::new(
        &s,
        poly,
        ObserverGains::Paper([[0.1, 1.0, 0.1, 0.2], [0.3, 3.0, 0.3, 0.6]]),
        ObserverIntegration::Exact,
    );
    obs.initialize().unwrap();
    for k in 0..10 {
        obs.set_inputs(&input(10.0 * k as f64, 3000.0 + k as f64, 1.0));
        let (a, b) = (obs.outputs(), obs.outputs());
        assert_eq!(a, b);
        obs.do_step(k).unwrap();
        assert_eq!(obs.get_state()[1..5], a);
    }
}

#[test]
fn snapshot_round_trip() {
    let s = paper();
    let poly = Polytope::new(1800.0, 5400.0);
    let mut obs = Observer::new(
        &s,
        poly,
        ObserverGains::Normalized([0.1, 1.0, 0.1, 0.2]),
        ObserverIntegration::Exact,
    );
    obs.initialize().unwrap();
    obs.set_inputs(&input(10.0, 3000.0, 1.0));
    obs.do_step(0).unwrap();
    let snap = obs.get_state();
    obs.set_inputs(&input(20.0, 3100.0, 2.0));
    let expected = obs.outputs();
    obs.do_step(1).unwrap();
    obs.set_state(&snap).unwrap();
    obs.set_inputs(&input(20.0, 3100.0, 2.0));
    assert_eq!(obs.outputs(), expected);
}

#[test]
fn a_snapshot_taken_after_the_inputs_restores_the_outputs_bit_for_bit() {
    let s = paper();
    let poly = Polytope::new(1800.0, 5400.0);
    let gains = ObserverGains::Paper([[0.1, 1.0, 0.1, 0.2], [0.3, 3.0, 0.3, 0.6]]);
    let mut obs = Observer::new(&s, poly, gains, ObserverIntegration::Rk4 { substeps: 2 });
    obs.initialize().unwrap();
    for k in 0..3 {
        obs.set_inputs(&input(
            10.0 + k as f64,
            3000.0 + 0.1 * k as f64,
            0.3 * k as f64,
        ));
        obs.do_step(k).unwrap();
    }
    obs.set_inputs(&input(13.5, 3000.7, 0.1 + 0.2));
    let snap = obs.get_state();
    let expected = obs.outputs();
    // A fresh observer restored from the snapshot: same outputs, same u_k−1, same next step.
    let mut fresh = Observer::new(&s, poly, gains, ObserverIntegration::Rk4 { substeps: 2 });
    fresh.initialize().unwrap();
    fresh.set_state(&snap).unwrap();
    assert_eq!(fresh.outputs(), expected);
    assert_eq!(
        fresh.previous_actuation().to_bits(),
        (0.1f64 + 0.2).to_bits()
    );
    fresh.do_step(3).unwrap();
    obs.do_step(3).unwrap();
    assert_eq!(fresh.get_state(), obs.get_state());
    assert!(fresh.set_state(&snap[..7]).is_err());
}

/// The paper-form gains of a fast observer: L = (ω²-ish) large enough that one RK4 step of
/// 1 ms is far outside its stability region.
fn fast_gains() -> ObserverGains {
    ObserverGains::Paper([[2.0, 900.0, 0.5, 40.0], [2.0, 900.0, 0.5, 40.0]])
}

/// ẑ after `steps` steps of a constant measurement, from a zero estimate.
fn estimate_after(integration: ObserverIntegration, steps: u64) -> Vector4<f64> {
    let s = paper();
    let mut obs = Observer::new(&s, Polytope::new(1800.0, 5400.0), fast_gains(), integration);
    obs.initialize().unwrap();
    for k in 0..steps {
        obs.set_inputs(&input(100.0, 3000.0, 50.0));
        obs.do_step(k).unwrap();
    }
    obs.set_inputs(&input(100.0, 3000.0, 50.0));
    Vector4::from(obs.outputs())
}

#[test]
fn the_exact_step_is_the_limit_of_rk4_substeps() {
    // At a constant stiffness both integrate the same linear ODE: RK4 with many substeps
    // converges to the exponential (RK4's error falls 16-fold per halving of its substep).
    let exact = estimate_after(ObserverIntegration::Exact, 5);
    let rk4 = |n| estimate_after(ObserverIntegration::Rk4 { substeps: n }, 5);
    let (coarse, fine) = ((rk4(40) - exact).norm(), (rk4(80) - exact).norm());
    assert!(
        fine < 1e-9 * exact.norm(),
        "{fine:e} against {:e}",
        exact.norm()
    );
    assert!(coarse > 8.0 * fine, "{coarse:e} then {fine:e}");
}

#[test]
fn a_fast_observer_stays_finite_at_any_step_with_the_exact_integration() {
    // One RK4 step of 1 ms is unstable for this observer (its fastest mode × h is far beyond
    // RK4's stability limit of 2.8): it blows up, the exact step does not.
    let exact = estimate_after(ObserverIntegration::Exact, 200);
    assert!(
        exact.iter().all(|x| x.is_finite() && x.abs() < 1.0),
        "{exact}"
    );
    let s = paper();
    let mut obs = Observer::new(
        &s,
        Polytope::new(1800.0, 5400.0),
        fast_gains(),
        ObserverIntegration::Rk4 { substeps: 1 },
    );
    obs.initialize().unwrap();
    let mut blown = false;
    for k in 0..200 {
        obs.set_inputs(&input(100.0, 3000.0, 50.0));
        if obs.do_step(k).is_err() || obs.outputs().iter().any(|x| x.abs() > 1e3) {
            blown = true;
            break;
        }
    }
    assert!(
        blown,
        "one RK4 substep stayed bounded: the gains are not fast enough"
    );
}
