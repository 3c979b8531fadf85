//! Unit tests of `src/fmi/variables.rs`.

use super::*;

fn scenario(name: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    Scenario::load(&path).unwrap()
}

#[test]
fn references_are_the_table_index_and_names_are_unique() {
    for (i, v) in TABLE.iter().enumerate() {
        assert_eq!(v.reference as usize, i, "{}", v.name);
        assert_eq!(TABLE.iter().filter(|w| w.name == v.name).count(), 1);
        if let Some(unit) = v.unit {
            assert!(UNITS.iter().any(|(u, _, _)| *u == unit), "{unit}");
        }
    }
}

#[test]
fn each_catenary_model_carries_its_own_parameters() {
    let paper = Model::of(&scenario("paper.toml"));
    let map = Model::of(&scenario("spatial-300kmh.toml"));
    let ramp = Model::of(&scenario("spatial-speed-ramp.toml"));
    for name in ["K0", "v", "span", "speed_kmh", "m1", "x2dot_0"] {
        assert!(paper.by_name(name).is_some(), "{name}");
    }
    assert!(map.by_name("K0").is_none() && map.by_name("span").is_none());
    assert!(map.by_name("speed_kmh").is_some());
    assert!(ramp.by_name("speed_kmh").is_none());
    assert!(lookup(&map, 14).is_none() && lookup(&map, 2).is_some());
    assert!(lookup(&paper, TABLE.len() as u32).is_none());
}

#[test]
fn parameters_round_trip_through_the_scenario() {
    for name in ["paper.toml", "spatial-300kmh.toml"] {
        let s = scenario(name);
        let mut p = parameters_of(&s);
        assert_eq!(with_parameters(&s, &p), s, "{name}");
        p[0] = 9.5;
        p[P_INITIAL + 2] = 0.01;
        let changed = with_parameters(&s, &p);
        assert_eq!(changed.pantograph.m1, 9.5);
        assert_eq!(changed.pantograph.initial_state[2], 0.01);
        assert_eq!(parameters_of(&changed), p);
    }
}
