//! Unit tests of `src/loop_map.rs` (its agreement with the engine's step is tested in the
//! orchestrator, which has the engine).

use super::*;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap()
}

fn map_of(s: &Scenario, k: f64, h: f64) -> LoopMap {
    let d = crate::design(s).unwrap();
    let parts = LoopParts {
        scenario: s,
        polytope: d.polytope,
        controller: &d.controller.gains,
        observer: &d.observer.gains,
        integration: ObserverIntegration::Exact,
    };
    one_step_map(&parts, k, h)
}

#[test]
fn the_paper_loop_has_eleven_states_and_is_stable_at_1_ms() {
    let m = map_of(&paper(), 3600.0, 0.001);
    assert_eq!(m.states.len(), 11, "{:?}", m.states);
    assert_eq!(m.reduced().states.len(), 11);
    let rho = crate::sampled::spectral_radius(&m.matrix);
    // The slowest closed-loop mode decays at about α = 10/s: ρ ≈ e^(−10 h).
    assert!(rho < 1.0 && rho > (-20.0e-3_f64).exp(), "{rho}");
}

#[test]
fn a_lag_free_actuator_state_is_dropped_as_it_feeds_nothing_back() {
    let mut s = paper();
    s.actuator = Some(protocol::scenario::ActuatorConfig {
        force_min: -1e4,
        force_max: 1e4,
        time_constant: 0.0,
        rate_limit: None,
    });
    let m = map_of(&s, 3600.0, 0.001);
    assert!(m.states.contains(&LoopState::PlantActuator));
    let r = m.reduced();
    assert!(
        !r.states.contains(&LoopState::PlantActuator),
        "{:?}",
        r.states
    );
    // Dropping it leaves the spectrum alone (it only adds an eigenvalue 0), to the accuracy of
    // the eigenvalues of a non-normal matrix.
    let (a, b) = (
        crate::sampled::spectral_radius(&m.matrix),
        crate::sampled::spectral_radius(&r.matrix),
    );
    assert!((a - b).abs() < 1e-7 * a, "{a} vs {b}");
}
