use super::*;
use crate::fmi::Status;

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    Scenario::load(&path).unwrap()
}

fn vr(unit: &PlantUnit, name: &str) -> u32 {
    unit.reference(name).unwrap()
}

const OUTPUTS: [&str; 7] = ["s", "k", "y", "x1", "x1dot", "x2", "x2dot"];

fn outputs(unit: &mut PlantUnit) -> [f64; 7] {
    let refs = OUTPUTS.map(|n| vr(unit, n));
    let mut o = [0.0; 7];
    unit.get_float64(&refs, &mut o).unwrap();
    o
}

fn initialized(s: &Scenario) -> PlantUnit {
    let mut unit = PlantUnit::new(s.clone()).unwrap();
    unit.enter_initialization_mode(0.0, None).unwrap();
    unit.exit_initialization_mode().unwrap();
    unit
}

fn input(k: usize) -> f64 {
    100.0 + 40.0 * (k as f64 * 0.013).sin()
}

#[test]
fn fmi_steps_are_the_native_plants_bit_for_bit_for_both_catenaries() {
    for name in [
        "paper.toml",
        "spatial-300kmh.toml",
        "spatial-speed-ramp.toml",
    ] {
        let s = scenario(name);
        let u: Vec<f64> = (0..2000).map(input).collect();
        let native = crate::tools::simulate_open_loop(&s, &u).unwrap();
        let mut unit = initialized(&s);
        let h = s.simulation.step;
        let u_ref = vr(&unit, "u");
        for (k, o) in native.iter().enumerate() {
            let got = outputs(&mut unit);
            let want = [
                o.position,
                o.stiffness,
                o.force,
                o.state[0],
                o.state[1],
                o.state[2],
                o.state[3],
            ];
            assert_eq!(
                got.map(f64::to_bits),
                want.map(f64::to_bits),
                "{name} k={k}"
            );
            if k < u.len() {
                unit.set_float64(&[u_ref], &[u[k]]).unwrap();
                unit.do_step(k as f64 * h, h).unwrap();
            }
        }
    }
}

#[test]
fn calls_outside_their_states_are_errors_that_change_nothing() {
    let s = scenario("paper.toml");
    let mut unit = PlantUnit::new(s.clone()).unwrap();
    let (u, y, m1) = (vr(&unit, "u"), vr(&unit, "y"), vr(&unit, "m1"));
    let mut v = [0.0];
    let e = unit.get_float64(&[y], &mut v).unwrap_err();
    assert!(matches!(
        e,
        PlantError::WrongState {
            call: "get_float64",
            state: "Instantiated"
        }
    ));
    assert_eq!(e.status(), Status::Error);
    assert!(matches!(
        unit.do_step(0.0, 0.001),
        Err(PlantError::WrongState { .. })
    ));
    assert!(matches!(
        unit.exit_initialization_mode(),
        Err(PlantError::WrongState { .. })
    ));
    assert!(matches!(
        unit.terminate(),
        Err(PlantError::WrongState { .. })
    ));
    // Outputs are never settable; parameters only before step mode.
    let e = unit.set_float64(&[y], &[1.0]).unwrap_err();
    assert!(
        matches!(
            e,
            PlantError::NotSettable {
                name: "y",
                causality: "output",
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(
        unit.set_float64(&[m1], &[f64::NAN]),
        Err(PlantError::NotFinite { name: "m1", .. })
    ));
    unit.set_float64(&[m1, u], &[8.0, 5.0]).unwrap();
    unit.enter_initialization_mode(0.0, None).unwrap();
    assert!(matches!(
        unit.enter_initialization_mode(0.0, None),
        Err(PlantError::WrongState { .. })
    ));
    unit.exit_initialization_mode().unwrap();
    let e = unit.set_float64(&[u, m1], &[7.0, 9.0]).unwrap_err();
    assert!(
        matches!(e, PlantError::NotSettable { name: "m1", .. }),
        "{e}"
    );
    let mut got = [0.0; 2];
    unit.get_float64(&[u, m1], &mut got).unwrap();
    assert_eq!(got, [5.0, 8.0], "a refused set must set nothing");
    assert!(matches!(
        unit.get_float64(&[99], &mut v),
        Err(PlantError::UnknownReference { reference: 99, .. })
    ));
    assert!(matches!(
        unit.set_float64(&[u, u], &[1.0]),
        Err(PlantError::Lengths {
            references: 2,
            values: 1,
            ..
        })
    ));
    unit.terminate().unwrap();
    assert!(matches!(
        unit.do_step(0.0, 0.001),
        Err(PlantError::WrongState { .. })
    ));
    unit.get_float64(&[y], &mut v).unwrap();
}

#[test]
fn do_step_checks_the_communication_point_and_the_step_size() {
    let s = scenario("paper.toml");
    let h = s.simulation.step;
    let mut unit = initialized(&s);
    let u = vr(&unit, "u");
    unit.set_float64(&[u], &[120.0]).unwrap();
    for k in 0..3 {
        unit.do_step(k as f64 * h, h).unwrap();
    }
    let before = unit.get_state();
    let e = unit.do_step(2.0 * h, h).unwrap_err();
    assert!(
        matches!(e, PlantError::CommunicationPoint { step: 3, .. }),
        "{e}"
    );
    assert_eq!(e.status(), Status::Error);
    let e = unit.do_step(3.0 * h, 2.0 * h).unwrap_err();
    assert_eq!(e.status(), Status::Discard);
    assert_eq!(unit.get_state(), before, "a refused step changes nothing");
    // What importers compute: (k+1)·h − k·h and a point within 1e-9·h of t0 + k·h.
    unit.do_step(3.0 * h * (1.0 + 1e-13), 4.0 * h - 3.0 * h)
        .unwrap();
    assert!(unit.do_step(4.0 * h + 1e-8 * h, h).is_err());
}

#[test]
fn states_round_trip_bit_for_bit_through_bytes() {
    let s = scenario("spatial-300kmh.toml");
    let h = s.simulation.step;
    let mut unit = initialized(&s);
    let u = vr(&unit, "u");
    for k in 0..500 {
        unit.set_float64(&[u], &[input(k)]).unwrap();
        unit.do_step(k as f64 * h, h).unwrap();
    }
    let bytes = unit.get_state().serialize();
    let run = |unit: &mut PlantUnit| {
        let mut trace = Vec::new();
        for k in 500..800 {
            unit.set_float64(&[u], &[input(k) * 0.5]).unwrap();
            unit.do_step(k as f64 * h, h).unwrap();
            trace.push(outputs(unit).map(f64::to_bits));
        }
        trace
    };
    let first = run(&mut unit);
    // Into a fresh instance, still in Instantiated: it continues in step mode from step 500.
    let mut other = PlantUnit::new(s.clone()).unwrap();
    other
        .set_state(&UnitState::deserialize(&bytes).unwrap())
        .unwrap();
    assert_eq!(other.phase(), Phase::StepMode);
    assert_eq!(run(&mut other), first);
    assert_eq!(UnitState::deserialize(&bytes).unwrap().serialize(), bytes);
    assert!(UnitState::deserialize(&bytes[1..]).is_err());
    let mut wrong = bytes.clone();
    wrong[0] ^= 1;
    assert!(matches!(
        UnitState::deserialize(&wrong),
        Err(PlantError::BadState { .. })
    ));
}

#[test]
fn parameters_set_through_fmi_are_the_plant_of_that_scenario() {
    let s = scenario("paper.toml");
    let mut changed = s.clone();
    changed.pantograph.m1 = 9.0;
    changed.catenary.v = Some(0.3);
    changed.train.speed_kmh = Some(250.0);
    changed.pantograph.initial_state = [0.01, 0.0, 0.02, 0.0];
    let u: Vec<f64> = (0..300).map(input).collect();
    let native = crate::tools::simulate_open_loop(&changed, &u).unwrap();
    let mut unit = PlantUnit::new(s.clone()).unwrap();
    let names = ["m1", "v", "speed_kmh", "x1_0", "x2_0"];
    let refs: Vec<u32> = names.iter().map(|n| vr(&unit, n)).collect();
    unit.set_float64(&refs[..2], &[9.0, 0.3]).unwrap();
    unit.enter_initialization_mode(0.0, None).unwrap();
    unit.set_float64(&refs[2..], &[250.0, 0.01, 0.02]).unwrap();
    // In initialization mode a get already sees the new parameters.
    assert_eq!(outputs(&mut unit)[3], 0.01);
    unit.exit_initialization_mode().unwrap();
    let h = s.simulation.step;
    let u_ref = vr(&unit, "u");
    for (k, &uk) in u.iter().enumerate() {
        unit.set_float64(&[u_ref], &[uk]).unwrap();
        unit.do_step(k as f64 * h, h).unwrap();
    }
    let o = native.last().unwrap();
    assert_eq!(outputs(&mut unit)[2].to_bits(), o.force.to_bits());
    // An invalid value is refused at initialization, naming the parameter.
    let mut unit = PlantUnit::new(s).unwrap();
    unit.set_float64(&[refs[0]], &[-1.0]).unwrap();
    let e = unit.enter_initialization_mode(0.0, None).unwrap_err();
    assert!(e.to_string().contains("pantograph.m1"), "{e}");
    assert_eq!(unit.phase(), Phase::Instantiated);
}

#[test]
fn reset_and_start_time() {
    let s = scenario("paper.toml");
    let h = s.simulation.step;
    let mut unit = PlantUnit::new(s.clone()).unwrap();
    unit.enter_initialization_mode(2.0, Some(3.0)).unwrap();
    unit.exit_initialization_mode().unwrap();
    let t = vr(&unit, "time");
    let mut v = [0.0];
    unit.get_float64(&[t], &mut v).unwrap();
    assert_eq!(v[0], 2.0);
    // s = V·t at the start time.
    assert_eq!(outputs(&mut unit)[0], 300.0 / 3.6 * 2.0);
    assert!(unit.do_step(0.0, h).is_err());
    unit.do_step(2.0, h).unwrap();
    unit.get_float64(&[t], &mut v).unwrap();
    assert_eq!(v[0], 2.0 + h);
    unit.reset().unwrap();
    assert_eq!(unit.phase(), Phase::Instantiated);
    let fresh = PlantUnit::new(s).unwrap();
    assert_eq!(unit.get_state(), fresh.get_state());
}

#[test]
fn a_resource_with_another_token_is_refused() {
    let s = scenario("paper.toml");
    let text = s.to_toml_string();
    let token = crate::fmi::description::token(&text);
    assert!(PlantUnit::from_resource(&text, &token).is_ok());
    let e = PlantUnit::from_resource(&text, "{0}").err().unwrap();
    assert!(matches!(e, PlantError::Token { .. }), "{e}");
}
