use super::*;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap()
}

#[test]
fn control_law_and_trapezoidal_integrator() {
    let gains = ControllerGains {
        k: [1.0, 2.0, 3.0, 4.0, -0.5],
        k_actuator: None,
        resonators: Default::default(),
    };
    let mut c = Controller::new(&paper(), gains);
    c.initialize().unwrap();
    c.set_inputs(&ControllerInput {
        estimate: [1.0, 1.0, 1.0, 1.0],
        force: 60.0,
    });
    assert_eq!(c.outputs().actuation, -10.0);
    assert_eq!(c.outputs().integral, 0.0);
    c.do_step(0).unwrap();
    c.set_inputs(&ControllerInput {
        estimate: [1.0, 1.0, 1.0, 1.0],
        force: 80.0,
    });
    // w1 = 0 + 0.001·(100 − (60 + 80)/2)
    assert!((c.outputs().integral - 0.03).abs() < 1e-15);
    assert!((c.outputs().actuation - (-10.0 + 0.5 * 0.03)).abs() < 1e-12);
    let w1 = c.outputs().integral;
    c.do_step(1).unwrap();
    assert_eq!(c.get_state(), vec![2.0, w1, 80.0]);
}

#[test]
fn zero_command_is_positive_zero() {
    let mut c = Controller::new(
        &paper(),
        ControllerGains {
            k: [1.0; 5],
            k_actuator: None,
            resonators: Default::default(),
        },
    );
    c.initialize().unwrap();
    c.set_inputs(&ControllerInput {
        estimate: [0.0; 4],
        force: 0.0,
    });
    assert!(c.outputs().actuation.is_sign_positive());
}

/// A resonator driven by a constant error e is exactly r(t) = e·(1 − cos ωt)/ω², ṙ = e·sin(ωt)/ω
/// at every sample (the discretisation is exact for a held error), and u carries −K_r·[r, ṙ].
#[test]
fn a_resonator_is_stepped_exactly_and_enters_the_command() {
    let omega = 2.0 * std::f64::consts::PI * 1.4;
    let k_r = [200.0, -30.0];
    let gains = ControllerGains {
        k: [0.0; 5],
        k_actuator: Some(0.0),
        resonators: protocol::Resonators::new(&[protocol::Resonator { omega, k: k_r }]).unwrap(),
    };
    let s = paper();
    let mut c = Controller::new(&s, gains);
    c.initialize().unwrap();
    let (target, force) = (s.controller.target_force, s.controller.target_force - 7.0);
    let e = target - force;
    let h = s.simulation.step;
    for step in 0..2000u64 {
        // The first sample's force differs so that the mean error of step 1 is not e; from
        // step 2 on the error held is e.
        let y = if step == 0 { target } else { force };
        c.set_inputs(&ControllerInput {
            estimate: [0.0; 4],
            force: y,
        });
        let u = c.outputs().actuation;
        c.do_step(step).unwrap();
        let state = c.get_state();
        let (r, v) = (state[5], state[6]);
        if step >= 1 {
            // Step 1 took the mean error e/2 over [t0, t1]; then e: superpose both.
            let t = step as f64 * h;
            let (first, rest) = (0.5 * e, e);
            let exact_r = |a: f64, dt: f64| a * (1.0 - (omega * dt).cos()) / (omega * omega);
            let exact_v = |a: f64, dt: f64| a * (omega * dt).sin() / omega;
            let want_r = exact_r(first, t) + exact_r(rest - first, t - h);
            let want_v = exact_v(first, t) + exact_v(rest - first, t - h);
            assert!(
                (r - want_r).abs() < 1e-12 * (1.0 + want_r.abs()),
                "step {step}: {r} vs {want_r}"
            );
            assert!(
                (v - want_v).abs() < 1e-10 * (1.0 + want_v.abs()),
                "step {step}: {v} vs {want_v}"
            );
            assert!((u - -(k_r[0] * r + k_r[1] * v)).abs() < 1e-9, "step {step}");
        }
    }
    // A snapshot carries the resonator and restores it.
    let state = c.get_state();
    let mut d = Controller::new(&s, gains);
    d.set_state(&state).unwrap();
    assert_eq!(d.get_state(), state);
    assert!(d.set_state(&state[..5]).is_err());
}
