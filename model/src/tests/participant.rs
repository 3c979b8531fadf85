use super::*;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap()
}

#[test]
fn static_equilibrium_under_constant_force() {
    // With u constant the plant settles where the head spring balances k1 and k:
    // frame: u = (b2 ẋ2 = 0) + k·x1 (whole chain carries u), so y = k·x1 → u on average.
    let mut s = paper();
    s.train.speed_kmh = Some(0.0); // frozen stiffness k = K0(1 + v)
    let mut plant = Plant::new(&s).unwrap();
    plant.initialize().unwrap();
    plant.set_inputs(&100.0);
    for k in 0..40_000 {
        plant.do_step(k).unwrap();
    }
    let out = plant.outputs();
    assert!((out.force - 100.0).abs() < 1e-6, "{}", out.force);
    let k = 5400.0;
    assert!((out.state[0] - 100.0 / k).abs() < 1e-9);
    assert!((out.state[2] - (100.0 / k + 100.0 / 10000.0)).abs() < 1e-9);
}

#[test]
fn refuses_the_wrong_step_and_steps_before_initialisation() {
    let mut plant = Plant::new(&paper()).unwrap();
    assert!(matches!(
        plant.do_step(0),
        Err(StepError::WrongState { .. })
    ));
    plant.initialize().unwrap();
    assert_eq!(
        plant.do_step(3),
        Err(StepError::WrongStep {
            participant: "plant",
            expected: 0,
            got: 3
        })
    );
}

#[test]
fn snapshot_restores_the_trajectory_bit_for_bit() {
    let mut plant = Plant::new(&paper()).unwrap();
    plant.initialize().unwrap();
    for k in 0..100 {
        plant.set_inputs(&((k as f64).sin() * 50.0));
        plant.do_step(k).unwrap();
    }
    let snap = plant.get_state();
    let run = |plant: &mut Plant| {
        for k in 100..200 {
            plant.set_inputs(&((k as f64) * 0.1).cos());
            plant.do_step(k).unwrap();
        }
        plant.outputs()
    };
    let first = run(&mut plant);
    plant.set_state(&snap).unwrap();
    assert_eq!(run(&mut plant), first);
}
