//! Property tests of the wire decoder and of Instantiate: no panic, and every error names the
//! message type or the Instantiate field.

use super::*;

/// Decodes `bytes` as every message type; an error must name the type it was decoding.
fn decode_all(bytes: &[u8]) {
    fn one<M: prost::Message + Default>(bytes: &[u8], name: &str) {
        if let Err(e) = wire::decode::<M>(bytes) {
            let shown = e.to_string();
            assert!(shown.contains(name), "`{shown}` does not name {name}");
        }
    }
    one::<pb::PlantOutput>(bytes, "PlantOutput");
    one::<pb::ObserverOutput>(bytes, "ObserverOutput");
    one::<pb::ControllerOutput>(bytes, "ControllerOutput");
    one::<pb::Instantiate>(bytes, "Instantiate");
    one::<pb::Ready>(bytes, "Ready");
    one::<pb::Control>(bytes, "Control");
    one::<pb::Failure>(bytes, "Failure");
    one::<pb::Reference>(bytes, "Reference");
}

fn doubles(max: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(any_value(), 0..max)
}

/// Valid encodings of every message type, with arbitrary field values.
fn encoded() -> impl Strategy<Value = Vec<u8>> {
    let text = || "\\PC{0,20}";
    prop_oneof![
        (
            any::<u64>(),
            any_value(),
            any_value(),
            any_value(),
            any_value(),
            doubles(6)
        )
            .prop_map(|(step, t, position, stiffness, force, state)| wire::encode(
                &pb::PlantOutput {
                    step,
                    t,
                    position,
                    stiffness,
                    force,
                    state,
                    ..Default::default()
                }
            )),
        (any::<u64>(), any_value(), doubles(6)).prop_map(|(step, t, estimate)| {
            wire::encode(&pb::ObserverOutput { step, t, estimate })
        }),
        (any::<u64>(), any_value(), any_value(), any_value()).prop_map(
            |(step, t, actuation, integral)| wire::encode(&pb::ControllerOutput {
                step,
                t,
                actuation,
                integral
            })
        ),
        (any::<pb::Instantiate>()).prop_map(|m| wire::encode(&m)),
        (any::<i32>(), any::<u32>(), text(), text()).prop_map(
            |(role, protocol_version, host, error)| {
                wire::encode(&pb::Ready {
                    role,
                    protocol_version,
                    host,
                    error,
                })
            }
        ),
        (any::<i32>(), text())
            .prop_map(|(command, reason)| { wire::encode(&pb::Control { command, reason }) }),
        (any::<i32>(), any::<u64>(), text()).prop_map(|(role, step, message)| {
            wire::encode(&pb::Failure {
                role,
                step,
                message,
            })
        }),
    ]
}

impl Arbitrary for pb::Instantiate {
    type Parameters = ();
    type Strategy = BoxedStrategy<pb::Instantiate>;

    fn arbitrary_with(_: ()) -> Self::Strategy {
        let scenario = prop_oneof![
            2 => (any::<Index>(), prop::collection::vec(mutation(), 0..2)).prop_map(|(f, ms)| {
                let (_, base) = SHIPPED[f.index(SHIPPED.len())];
                ms.iter().fold(base.to_string(), |t, m| apply(&t, m))
            }),
            1 => Just(normalized_paper()),
            1 => any::<String>(),
        ];
        let form = prop_oneof![
            Just("paper".to_string()),
            Just("normalized".to_string()),
            "\\PC{0,10}",
        ];
        (
            any::<u32>(),
            "\\PC{0,10}",
            scenario,
            prop_oneof![(any_value(), any_value()), (1e3..3e3f64, 3e3..6e3f64)],
            prop_oneof![
                prop::collection::vec(-10.0..10.0f64, 5),
                prop::collection::vec(any_value(), 5),
                doubles(8),
            ],
            form,
            prop_oneof![
                prop::collection::vec(-10.0..10.0f64, 8),
                prop::collection::vec(-10.0..10.0f64, 4),
                prop::collection::vec(any_value(), 8),
                prop::collection::vec(any_value(), 4),
                doubles(10),
            ],
            any::<u32>(),
        )
            .prop_map(
                |(
                    protocol_version,
                    run_id,
                    scenario_toml,
                    (k_min, k_max),
                    controller_gain,
                    observer_form,
                    observer_gain,
                    observer_substeps,
                )| pb::Instantiate {
                    protocol_version,
                    run_id,
                    scenario_toml,
                    k_min,
                    k_max,
                    controller_gain,
                    observer_form,
                    observer_gain,
                    observer_substeps,
                    ..Default::default()
                },
            )
            .boxed()
    }
}

/// A valid Instantiate of either form with 0 to 3 of its fields damaged.
fn instantiate_message() -> impl Strategy<Value = pb::Instantiate> {
    let valid = any::<bool>().prop_map(|normalized| pb::Instantiate {
        protocol_version: wire::PROTOCOL_VERSION,
        run_id: "r".into(),
        scenario_toml: if normalized {
            normalized_paper()
        } else {
            SHIPPED[0].1.into()
        },
        k_min: 1800.0,
        k_max: 5400.0,
        controller_gain: vec![1.0, 2.0, 3.0, 4.0, -5.0],
        observer_form: if normalized { "normalized" } else { "paper" }.into(),
        observer_gain: vec![0.5; if normalized { 4 } else { 8 }],
        observer_substeps: 1,
        ..Default::default()
    });
    let damage = prop::collection::vec(
        (
            0..8usize,
            any::<pb::Instantiate>(),
            any::<Index>(),
            any_value(),
        ),
        0..4,
    );
    (valid, damage).prop_map(|(mut m, damage)| {
        for (field, other, at, x) in damage {
            match field {
                0 => m.scenario_toml = other.scenario_toml,
                1 => m.controller_gain = other.controller_gain,
                2 => m.observer_form = other.observer_form,
                3 => m.observer_gain = other.observer_gain,
                4 => m.k_min = x,
                5 => m.k_max = x,
                6 if !m.controller_gain.is_empty() => {
                    let i = at.index(m.controller_gain.len());
                    m.controller_gain[i] = x;
                }
                7 if !m.observer_gain.is_empty() => {
                    let i = at.index(m.observer_gain.len());
                    m.observer_gain[i] = x;
                }
                _ => {}
            }
        }
        m
    })
}

fn normalized_paper() -> String {
    SHIPPED[0]
        .1
        .replace("form = \"paper\"", "form = \"normalized\"")
}

/// What `from_message` must name for a message: the first field that is wrong, in its order.
fn expected_complaint(m: &pb::Instantiate) -> Option<String> {
    if let Err(e) = Scenario::from_toml_str(&m.scenario_toml, Path::new("<wire>")) {
        return Some(format!("scenario: {e}"));
    }
    // 5 gains, or 6 with the catenary-aware design's K_actuator.
    if !matches!(m.controller_gain.len(), 5 | 6) {
        return Some(format!("{} controller gains", m.controller_gain.len()));
    }
    let expected_len = match m.observer_form.as_str() {
        "paper" => 8,
        "normalized" => 4,
        "instrumented" => 20,
        _ => usize::MAX,
    };
    if m.observer_gain.len() != expected_len {
        return Some(format!("observer form `{}`", m.observer_form));
    }
    let scenario = Scenario::from_toml_str(&m.scenario_toml, Path::new("<wire>")).unwrap();
    if scenario.observer.form.as_str() != m.observer_form {
        return Some(format!("observer gains of form `{}`", m.observer_form));
    }
    let fields = [
        ("controller_gain", &m.controller_gain),
        ("observer_gain", &m.observer_gain),
    ];
    for (field, values) in fields {
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Some(format!("{field}[{i}]"));
        }
    }
    if !(m.k_min.is_finite() && m.k_min > 0.0) {
        return Some("k_min".into());
    }
    if !(m.k_max.is_finite() && m.k_max >= m.k_min) {
        return Some("k_max".into());
    }
    if m.observer_substeps > wire::MAX_OBSERVER_SUBSTEPS {
        return Some("observer_substeps".into());
    }
    None
}

proptest! {
    #![proptest_config(config(1024))]

    #[test]
    fn decoder_never_panics_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        decode_all(&bytes);
    }

    #[test]
    fn decoder_never_panics_on_damaged_encodings(
        bytes in encoded(),
        cut in any::<Index>(),
        flips in prop::collection::vec((any::<Index>(), 0u8..8), 0..4),
    ) {
        decode_all(&bytes);
        let mut damaged = bytes[..cut.index(bytes.len() + 1)].to_vec();
        decode_all(&damaged);
        if !damaged.is_empty() {
            for (at, bit) in &flips {
                let i = at.index(damaged.len());
                damaged[i] ^= 1 << bit;
            }
        }
        decode_all(&damaged);
    }
}

proptest! {
    #![proptest_config(config(1024))]

    #[test]
    fn instantiate_encodings_round_trip(m in any::<pb::Instantiate>()) {
        let bytes = wire::encode(&m);
        let back: pb::Instantiate = wire::decode(&bytes).unwrap();
        prop_assert_eq!(wire::encode(&back), bytes);
    }

    #[test]
    fn from_message_names_the_wrong_field(m in prop_oneof![instantiate_message(), any::<pb::Instantiate>()]) {
        match (Instantiation::from_message(&m), expected_complaint(&m)) {
            (Ok(i), None) => {
                // What was accepted goes back out as the same message, but for the version and
                // the scenario text, which is re-serialised.
                // The positional lists it was given are read into the gains the typed message
                // carries, and that message reads back as the same instantiation.
                let back = i.to_message();
                prop_assert_eq!(&Instantiation::from_message(&back).unwrap(), &i);
                let mut controller = i.controller.k.to_vec();
                controller.extend(i.controller.k_actuator);
                for r in i.controller.resonators.as_slice() {
                    controller.extend([r.omega, r.k[0], r.k[1]]);
                }
                prop_assert_eq!(controller, m.controller_gain);
                prop_assert_eq!(i.observer.flat(), m.observer_gain);
            }
            (Err(e), Some(complaint)) => {
                let shown = e.to_string();
                prop_assert!(shown.starts_with("Instantiate: "), "{}", shown);
                prop_assert!(shown.contains(&complaint), "`{}` does not say `{}`", shown, complaint);
            }
            (got, want) => prop_assert!(false, "got {:?}, expected complaint {:?}", got, want),
        }
    }
}

/// Regression cases kept from the properties above.
mod regressions {
    use super::*;

    fn paper_message() -> pb::Instantiate {
        pb::Instantiate {
            protocol_version: wire::PROTOCOL_VERSION,
            run_id: "r".into(),
            scenario_toml: SHIPPED[0].1.into(),
            k_min: 1800.0,
            k_max: 5400.0,
            controller_gain: vec![1.0; 5],
            observer_form: "paper".into(),
            observer_gain: vec![0.5; 8],
            observer_substeps: 1,
            ..Default::default()
        }
    }

    /// Found by `mutated_scenarios_parse_or_name_file_and_key`: a quoted key holding a backtick
    /// was reported without a key (the name was cut at its first backtick).
    #[test]
    fn an_unknown_key_with_backticks_is_named() {
        let paper = SHIPPED[0].1;
        let err = parse(&format!("\"`\" = 0.0\n{paper}")).unwrap_err();
        assert!(
            matches!(&err, ScenarioError::Parse { key: Some(k), line: Some(1), .. } if k == "`"),
            "{err:?}"
        );
        let text = paper.replacen("[train]\n", "[train]\n\"a`b`\" = 1\n", 1);
        let err = parse(&text).unwrap_err();
        assert!(err.to_string().contains("key `train.a`b``"), "{err}");
    }

    /// Found by `from_message_names_the_wrong_field`: a non-finite gain or a bad bound was
    /// reported as "gains and bounds must be finite", naming no field.
    #[test]
    fn a_non_finite_gain_is_named_with_its_index() {
        let mut m = paper_message();
        m.observer_gain[6] = f64::NAN;
        let e = Instantiation::from_message(&m).unwrap_err().to_string();
        assert!(e.contains("observer_gain[6]"), "{e}");
        let mut m = paper_message();
        m.k_max = 1000.0;
        let e = Instantiation::from_message(&m).unwrap_err().to_string();
        assert!(e.contains("k_max"), "{e}");
    }
}
