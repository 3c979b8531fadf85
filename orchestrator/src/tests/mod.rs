//! Closed-loop checks of the in-process engine.

use std::path::Path;

use protocol::scenario::ObserverForm;
use protocol::Scenario;

use crate::engine::{Engine, Gains, Sample};
use crate::reference::{self, Actuation};
use crate::summary::SummaryBuilder;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        Path::new("paper.toml"),
    )
    .unwrap()
}

fn run(s: &Scenario) -> (Gains, Vec<Sample>) {
    let d = design::design(s).unwrap();
    let gains = Gains::of(&d);
    let mut samples = Vec::new();
    Engine::new(s, &gains)
        .unwrap()
        .run(|x| samples.push(*x))
        .unwrap();
    (gains, samples)
}

#[test]
fn run_emits_n_plus_one_samples_on_the_integer_time_grid() {
    let s = paper();
    let (_, samples) = run(&s);
    assert_eq!(samples.len(), 5001);
    for (k, x) in samples.iter().enumerate() {
        assert_eq!(x.step, k as u64);
        assert_eq!(x.t, k as f64 * 0.001);
        assert_eq!(x.y, x.k * x.z[0]);
    }
}

#[test]
fn integral_action_holds_the_mean_force_on_target() {
    for (file, text) in [
        ("paper.toml", include_str!("../../../scenarios/paper.toml")),
        (
            "paper-200kmh.toml",
            include_str!("../../../scenarios/paper-200kmh.toml"),
        ),
    ] {
        let s = Scenario::from_toml_str(text, Path::new(file)).unwrap();
        let (_, samples) = run(&s);
        let mut b = SummaryBuilder::new(&s);
        samples.iter().for_each(|x| b.add(x));
        let r = b.finish();
        let m = r.mean_whole_periods.unwrap();
        assert!(r.whole_periods >= 2, "{file}");
        assert!(
            (m - 100.0).abs() < 0.05,
            "{file}: Fm over whole periods {m}"
        );
        assert_eq!(r.contact_loss_percent, 0.0, "{file}");
    }
}

fn rms_difference(a: &[f64], b: &[f64], from: usize) -> f64 {
    let n = a.len() - from;
    let sum: f64 = a[from..]
        .iter()
        .zip(&b[from..])
        .map(|(x, y)| (x - y).powi(2))
        .sum();
    (sum / n as f64).sqrt()
}

/// The sampled-data loop against the continuous-time loop with the same gains, on scenarios other
/// than the shipped ones: other speeds, the normalised observer, a non-zero initial state and
/// estimate, other pantograph and catenary numbers.
#[test]
fn sampled_data_loop_tracks_the_continuous_loop_within_a_tenth_of_a_newton() {
    let mut cases = Vec::new();
    for speed in [120.0, 250.0, 350.0] {
        let mut s = paper();
        s.train.speed_kmh = Some(speed);
        cases.push(s);
    }
    let mut s = paper();
    s.observer.form = ObserverForm::Normalized;
    s.train.speed_kmh = Some(280.0);
    cases.push(s);
    let mut s = paper();
    s.pantograph.initial_state = [0.01, 0.0, 0.02, 0.0];
    s.observer.initial_estimate = [0.0, 0.1, 0.0, 0.0];
    s.controller.target_force = 150.0;
    cases.push(s);
    let mut s = paper();
    s.pantograph.m1 = 6.0;
    s.pantograph.b2 = 50.0;
    s.catenary.k0 = Some(4000.0);
    s.catenary.v = Some(0.3);
    s.catenary.span = Some(55.0);
    s.observer.gamma = 30.0;
    cases.push(s);
    for s in cases {
        let (gains, samples) = run(&s);
        let y: Vec<f64> = samples.iter().map(|x| x.y).collect();
        let continuous = reference::contact_force(&s, &gains, 50, Actuation::Continuous);
        let held = reference::contact_force(&s, &gains, 50, Actuation::ZeroOrderHold);
        let label = format!("speed {:?} form {:?}", s.train.speed_kmh, s.observer.form);
        let whole = rms_difference(&y, &continuous, 0);
        let window = rms_difference(&y, &continuous, 2000);
        assert!(
            whole < 0.1 && window < 0.1,
            "{label}: RMS {whole} N (run), {window} N (window)"
        );
        // The observer's and integrator's sampling add nothing beyond the actuator's hold.
        let hold_only = rms_difference(&held, &continuous, 0);
        assert!(
            whole < 1.05 * hold_only + 1e-3,
            "{label}: {whole} vs hold alone {hold_only}"
        );
    }
}

#[test]
fn the_run_is_deterministic() {
    let s = paper();
    let (_, a) = run(&s);
    let (_, b) = run(&s);
    assert_eq!(a, b);
}

fn shipped(name: &str) -> (std::path::PathBuf, Scenario) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    let s = Scenario::load(&path).unwrap();
    (path, s)
}

/// `sweep`: an FE grid point keeps the stretch of line (the shipped 250 km/h scenario from the
/// 300 km/h one), a lumped one keeps its times and takes the constant speed.
#[test]
fn a_sweep_point_keeps_the_fe_lines_spans_and_the_lumped_plants_times() {
    let (p300, s300) = shipped("fe-active-300kmh.toml");
    let (_, s250) = shipped("fe-active-250kmh.toml");
    let g = s300.observer.gamma;
    assert_eq!(
        crate::sweep::grid_scenario(&s300, &p300, 250.0, g).unwrap(),
        s250
    );
    let (pr, ramp) = shipped("spatial-speed-ramp.toml");
    let point = crate::sweep::grid_scenario(&ramp, &pr, 200.0, 30.0).unwrap();
    assert_eq!(point.train.speed_kmh, Some(200.0));
    assert_eq!(point.train.speed_points, None);
    assert_eq!(point.simulation, ramp.simulation);
    assert_eq!(point.observer.gamma, 30.0);
}

/// `compare --speeds`: the 300 km/h FE scenario moved to 250 km/h over the same stretch of
/// line is the shipped 250 km/h scenario (same start, EN 50318 window and end; duration and
/// evaluate_from for the speed), and a scenario at its own speed is itself. The paper scenario
/// (speed_kmh) keeps its stretch of line too; a speed profile is refused.
#[test]
fn a_scenario_at_another_speed_covers_the_same_stretch_of_line() {
    let (p300, s300) = shipped("fe-active-300kmh.toml");
    let (_, s250) = shipped("fe-active-250kmh.toml");
    assert_eq!(crate::compare::at_speed(&s300, &p300, 300.0).unwrap(), s300);
    assert_eq!(crate::compare::at_speed(&s300, &p300, 250.0).unwrap(), s250);
    let (pp, paper) = shipped("paper.toml");
    let slow = crate::compare::at_speed(&paper, &pp, 150.0).unwrap();
    assert_eq!(slow.train.speed_kmh, Some(150.0));
    assert_eq!(slow.simulation.duration, 2.0 * paper.simulation.duration);
    assert_eq!(
        slow.simulation.evaluate_from,
        2.0 * paper.simulation.evaluate_from
    );
    let (pr, ramp) = shipped("spatial-speed-ramp.toml");
    let e = crate::compare::at_speed(&ramp, &pr, 250.0).unwrap_err();
    assert!(e.to_string().contains("constant speed"), "{e}");
    assert_eq!(e.exit_code(), 2);
    assert!(crate::compare::at_speed(&paper, &pp, 0.0).is_err());
}

#[test]
fn a_stop_ends_an_in_process_run_at_its_next_step_and_kept_rows_come_only_from_a_whole_run() {
    let s = paper();
    let prepared = crate::Prepared::solved(
        Path::new("paper.toml"),
        s.clone(),
        design::design(&s).unwrap(),
    );
    let stop = crate::plan::Stop::default();
    let kept = crate::plan::KeptRows::default();
    let plan = crate::plan::Plan {
        stop: Some(stop.clone()),
        keep_rows: Some(kept.clone()),
        ..crate::plan::Plan::default()
    };
    // Asked for when the progress first reports past step 0 (step 1024).
    let outcome = crate::in_process::run(&prepared, &plan, None, None, |k| {
        if k > 0 {
            stop.request();
        }
    });
    match outcome {
        Err(crate::OrchestratorError::Interrupted { step }) => assert_eq!(step, 1025),
        other => panic!("{:?}", other.map(|_| ())),
    }
    assert!(kept.take().is_empty());
    // Unasked, the run completes and hands over its N + 1 rows, the CSV's.
    let plan = crate::plan::Plan {
        stop: Some(crate::plan::Stop::default()),
        keep_rows: Some(kept.clone()),
        ..crate::plan::Plan::default()
    };
    crate::in_process::run(&prepared, &plan, None, None, |_| {}).unwrap();
    let rows = kept.take();
    let (_, samples) = run(&s);
    assert_eq!(rows, crate::csv::RunTable::from_samples(&samples).rows);
}
