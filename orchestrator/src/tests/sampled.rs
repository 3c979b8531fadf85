//! Unit tests of `src/sampled.rs`: the closed-form maps against the engine's own step.

use super::*;
use crate::engine::{Engine, States};
use design::loop_map::LoopState;
use protocol::scenario::{CatenaryConfig, CatenaryModel, ContactModel};

fn prepared(name: &str) -> crate::Prepared {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    crate::prepare(&path).unwrap()
}

/// The design model as an engine plant: the scenario's pantograph and actuator on a constant
/// stiffness k, integrated with RK4 fine enough (64 substeps) that its truncation, ~1e-13 of
/// a step, is below the agreement asked of the closed form's exact zero-order hold.
fn design_plant(scenario: &Scenario, k: f64, h: f64) -> Scenario {
    let mut s = scenario.clone();
    s.catenary = CatenaryConfig {
        model: CatenaryModel::TwoStiffness,
        k0: Some(k),
        v: Some(0.0),
        span: Some(scenario.catenary.span.unwrap_or(65.0)),
        map: None,
        map_data: None,
        fe: None,
        fe_data: None,
        bounds_margin: None,
        contact: ContactModel::Bilateral,
    };
    s.plant = None;
    s.pantograph.initial_state = [0.0; 4];
    if let Some(sensors) = s.sensors.as_mut() {
        sensors.noise = None;
    }
    s.simulation.step = h;
    s.simulation.plant_substeps = 64;
    s
}

/// Where a loop coordinate lives in the participants' snapshots (role, index): the first
/// place is read back, every place is written (y_k−1 is held by observer and controller).
fn places(state: LoopState, gains: &Gains) -> Vec<(usize, usize)> {
    let resonators = if gains.controller.k_actuator.is_some() {
        5
    } else {
        3
    };
    match state {
        LoopState::Plant(i) => vec![(0, 1 + i)],
        LoopState::PlantActuator => vec![(0, 6)],
        LoopState::Estimate(i) => vec![(1, 1 + i)],
        LoopState::PreviousForce => vec![(1, 5), (2, 2)],
        LoopState::PreviousCommand => vec![(1, 9)],
        LoopState::ObserverActuator => vec![(1, 10)],
        LoopState::PreviousReading(i) => vec![(1, 12 + i)],
        LoopState::Integral => vec![(2, 1)],
        LoopState::ControllerActuator => vec![(2, 3)],
        LoopState::Resonator(i, j) => vec![(2, resonators + 2 * i + j)],
    }
}

/// The one-step map by central differences of `Engine::advance` in the closed form's
/// coordinates.
fn engine_map(p: &crate::Prepared, states: &[LoopState], k: f64, h: f64) -> DMatrix<f64> {
    let plant = design_plant(&p.scenario, k, h);
    let mut scenario = p.scenario.clone();
    scenario.simulation.step = h;
    if let Some(sensors) = scenario.sensors.as_mut() {
        sensors.noise = None;
    }
    let mut engine = Engine::with_plant_of(&plant, &scenario, &p.gains).unwrap();
    let base: States = engine.advance_from_start().unwrap();
    let n = states.len();
    let mut m = DMatrix::<f64>::zeros(n, n);
    for (col, &s) in states.iter().enumerate() {
        let at = places(s, &p.gains);
        let (r0, i0) = at[0];
        // Exact for an affine map up to rounding; small enough that the actuator stays linear.
        let delta = 1e-4 * base[r0][i0].abs().max(1.0);
        let shifted = |sign: f64| {
            let mut v = base.clone();
            for &(r, i) in &at {
                v[r][i] += sign * delta;
            }
            v
        };
        let (plus, minus) = (
            engine.advance(1, &shifted(1.0)).unwrap(),
            engine.advance(1, &shifted(-1.0)).unwrap(),
        );
        for (row, &t) in states.iter().enumerate() {
            let (r, i) = places(t, &p.gains)[0];
            m[(row, col)] = (plus[r][i] - minus[r][i]) / (2.0 * delta);
        }
    }
    m
}

/// ‖A − B‖ / ‖B‖ in the coordinates where B's rows and columns are balanced (states in m, m/s
/// and N differ by orders of magnitude, so a plain norm would see the large entries only).
fn balanced_difference(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let n = b.nrows();
    let mut d = vec![1.0; n];
    for _ in 0..50 {
        for j in 0..n {
            let col: f64 = (0..n).map(|i| (b[(i, j)] * d[i] / d[j]).abs()).sum();
            let row: f64 = (0..n).map(|i| (b[(j, i)] * d[j] / d[i]).abs()).sum();
            if row > 0.0 && col > 0.0 {
                d[j] *= (col / row).sqrt();
            }
        }
    }
    let scale = |m: &DMatrix<f64>| DMatrix::from_fn(n, n, |i, j| m[(i, j)] * d[i] / d[j]);
    (scale(a) - scale(b)).norm() / scale(b).norm()
}

fn assert_agrees(name: &str, k_points: &[f64], h: f64) {
    let p = prepared(name);
    for &k in k_points {
        let closed = one_step_map(&p.scenario, &p.gains, k, h);
        let engine = engine_map(&p, &closed.states, k, h);
        let difference = balanced_difference(&closed.matrix, &engine);
        eprintln!(
            "{name}: k = {k}, h = {h}: {} states, difference {difference:.2e}",
            closed.states.len()
        );
        assert!(
            difference <= 1e-9,
            "{name} at k = {k}, h = {h}: relative difference {difference:e}\nclosed {}\nengine {}",
            closed.matrix,
            engine
        );
    }
}

#[test]
fn the_closed_form_map_is_the_step_the_engine_takes_on_the_paper_loop() {
    assert_agrees("paper.toml", &[1800.0, 4000.0, 5400.0], 0.001);
    assert_agrees("paper.toml", &[3000.0], 0.02);
}

#[test]
fn the_closed_form_map_is_the_step_the_engine_takes_on_a_spatial_loop() {
    let p = prepared("spatial-300kmh.toml");
    let (lo, hi) = (p.gains.polytope.k_min, p.gains.polytope.k_max);
    assert_agrees("spatial-300kmh.toml", &[lo, 0.5 * (lo + hi), hi], 0.001);
}

#[test]
fn the_closed_form_map_is_the_step_the_engine_takes_on_the_instrumented_fe_loop() {
    // Actuator lag and its two replicas, the readings, K_a and a resonator.
    let p = prepared("fe-active-300kmh.toml");
    let (lo, hi) = (p.gains.polytope.k_min, p.gains.polytope.k_max);
    assert_agrees("fe-active-300kmh.toml", &[lo, hi], 0.001);
}

#[test]
fn the_paper_loop_is_certified_at_1_and_20_ms_and_not_at_40_ms() {
    let p = prepared("paper.toml");
    let rate = stiffness_rate(&p.scenario).unwrap();
    let at = |h| certify_at(&p.path, &p.scenario, &p.gains, h, rate, &SDP_BOUND).unwrap();
    let fine = at(0.001);
    assert!(fine.certified, "{fine:?}");
    assert!(at(0.02).certified);
    let coarse = at(0.04);
    assert!(
        !coarse.certified && coarse.spectral_radius > 1.0,
        "{coarse:?}"
    );
}

#[test]
fn the_instrumented_fe_loop_is_stable_frozen_and_beyond_the_sdp_when_not_certified() {
    // 18 states feed back (the old snapshot coordinates had 26–28). The Lyapunov equations do
    // not certify it (docs/MODELS.md, "The sampled loop is certified for the step it runs"); the SDP is not tried at this size.
    let p = prepared("fe-active-300kmh.toml");
    let rate = stiffness_rate(&p.scenario).unwrap();
    let c = certify_at(&p.path, &p.scenario, &p.gains, 0.001, rate, &SDP_BOUND).unwrap();
    let full = one_step_map(&p.scenario, &p.gains, p.gains.polytope.k_min, 0.001);
    assert_eq!(c.states, full.reduced().states.len());
    assert!(c.spectral_radius < 1.0 && c.attempted, "{c:?}");
    assert!(
        c.certified || (c.beyond_sdp && c.states > SDP_BOUND.max_states),
        "{c:?}"
    );
}

#[test]
fn fast_and_slow_observers_of_the_paper_loop_are_certified_at_its_step() {
    // γ = 10 and 7.5 give a large L (explicit RK4 needed thousands of substeps per step); γ = 40
    // stops the SDP numerically at its first share of the margin and is certified at the next.
    for gamma in [7.5, 10.0, 40.0] {
        let mut p = prepared("paper.toml");
        p.scenario.observer.gamma = gamma;
        let d = design::design(&p.scenario).unwrap();
        let gains = Gains::of(&d);
        let rate = stiffness_rate(&p.scenario).unwrap();
        let c = certify_at(&p.path, &p.scenario, &gains, 0.001, rate, &SDP_BOUND).unwrap();
        assert!(c.certified, "gamma = {gamma}: {c:?}");
    }
}
