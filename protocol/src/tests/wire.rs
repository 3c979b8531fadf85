use super::*;

fn paper() -> Scenario {
    Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap()
}

fn instantiation() -> Instantiation {
    Instantiation {
        run_id: "r1".into(),
        scenario: paper(),
        k_min: 1800.0,
        k_max: 5400.0,
        controller: ControllerGains {
            k: [1.0, 2.0, 3.0, 4.0, -5.0],
            k_actuator: None,
            resonators: Default::default(),
        },
        observer: ObserverGains::Paper([[0.1, 0.2, 0.3, 0.4], [0.5, 0.6, 0.7, 0.8]]),
        observer_integration: ObserverIntegration::Rk4 { substeps: 3 },
        checkpoint_every: 0,
        resume: None,
        loop_slot: 0,
        rendezvous: Vec::new(),
    }
}

#[test]
fn a_resumed_instantiation_round_trips_and_bad_states_are_refused() {
    let mut i = instantiation();
    i.checkpoint_every = 250;
    i.resume = Some(ResumePoint {
        step: 500,
        state: vec![500.0, 0.1 + 0.2, -0.0, f64::MIN_POSITIVE],
    });
    let message = i.to_message();
    let back = Instantiation::from_message(&decode(&encode(&message)).unwrap()).unwrap();
    assert_eq!(back, i);
    let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&back.resume.as_ref().unwrap().state),
        bits(&i.resume.as_ref().unwrap().state)
    );
    assert_eq!(back.start_step(), 500);

    let refused = |m: pb::Instantiate, needle: &str| {
        let e = Instantiation::from_message(&m).unwrap_err().to_string();
        assert!(e.contains(needle), "{e}");
    };
    let mut m = message.clone();
    m.resume_state.pop();
    refused(m, "whole number of f64");
    let mut m = message.clone();
    m.resume_step = 499;
    refused(m, "where step 499 was expected");
    let mut m = message.clone();
    m.resume_step = 0;
    refused(m, "resume_state without resume_step");
    let mut m = message.clone();
    m.resume_step = 5000;
    refused(m, "below the run's 5000 steps");
    let mut m = message;
    m.resume_state = state_bytes(&[500.0, f64::NAN]);
    refused(m, "state[1] = NaN");
}

#[test]
fn checkpoints_fall_strictly_inside_the_run() {
    let due: Vec<u64> = (0..=10).filter(|k| is_checkpoint(4, *k, 10)).collect();
    assert_eq!(due, [4, 8]);
    assert!(!(0..=10).any(|k| is_checkpoint(0, k, 10)));
    assert!(is_checkpoint(5, 5, 10) && !is_checkpoint(5, 10, 10));
}

#[test]
fn instantiation_round_trips_through_the_wire() {
    let i = instantiation();
    let bytes = encode(&i.to_message());
    let back = Instantiation::from_message(&decode::<pb::Instantiate>(&bytes).unwrap()).unwrap();
    assert_eq!(back, i);
    let exact = Instantiation {
        observer_integration: ObserverIntegration::Exact,
        ..instantiation()
    };
    let m = exact.to_message();
    assert_eq!(
        (m.observer_integration.as_str(), m.observer_substeps),
        ("exact", 0)
    );
    assert_eq!(Instantiation::from_message(&m).unwrap(), exact);
}

#[test]
fn an_instantiate_without_an_integration_is_the_rk4_of_older_recordings() {
    // What protocol version 3 sent: no observer_integration, the RK4 substeps alone.
    let mut m = instantiation().to_message();
    m.observer_integration.clear();
    m.observer_substeps = 7;
    let i = Instantiation::from_message(&m).unwrap();
    assert_eq!(
        i.observer_integration,
        ObserverIntegration::Rk4 { substeps: 7 }
    );
    m.observer_integration = "euler".into();
    let e = Instantiation::from_message(&m).unwrap_err().to_string();
    assert!(e.contains("observer_integration = `euler`"), "{e}");
}

#[test]
fn resonators_cross_the_wire_and_a_partial_one_is_refused() {
    let mut i = instantiation();
    i.controller.k_actuator = Some(0.25);
    i.controller.resonators = crate::Resonators::new(&[
        crate::Resonator {
            omega: 8.7,
            k: [1.5, -2.5],
        },
        crate::Resonator {
            omega: 43.6,
            k: [3.5, 4.5],
        },
    ])
    .unwrap();
    let m = i.to_message();
    assert_eq!(m.controller.as_ref().map(|c| c.resonators.len()), Some(2));
    let back = Instantiation::from_message(&decode::<pb::Instantiate>(&encode(&m)).unwrap());
    assert_eq!(back.unwrap(), i);
    let mut many = m.clone();
    if let Some(c) = many.controller.as_mut() {
        c.resonators.extend(c.resonators.clone());
        c.resonators.push(c.resonators[0]);
    }
    let e = Instantiation::from_message(&many).unwrap_err().to_string();
    assert!(e.contains("at most 4"), "{e}");
    // The positional lists of protocol version 4 and earlier.
    let old = positional(&i);
    assert_eq!(old.controller_gain.len(), 6 + 2 * 3);
    assert_eq!(Instantiation::from_message(&old).unwrap(), i);
    let mut cut = old.clone();
    cut.controller_gain.pop();
    let e = Instantiation::from_message(&cut).unwrap_err().to_string();
    assert!(e.contains("3 per resonator"), "{e}");
    let mut many = old;
    many.controller_gain.extend([1.0; 9]);
    let e = Instantiation::from_message(&many).unwrap_err().to_string();
    assert!(e.contains("at most 4"), "{e}");
}

/// The Instantiate of `i` as protocol version 4 wrote it: the gains as positional lists.
fn positional(i: &Instantiation) -> pb::Instantiate {
    let mut m = i.to_message();
    m.protocol_version = 4;
    m.controller = None;
    m.observer = None;
    m.controller_gain = i.controller.k.to_vec();
    m.controller_gain.extend(i.controller.k_actuator);
    for r in i.controller.resonators.as_slice() {
        m.controller_gain.extend([r.omega, r.k[0], r.k[1]]);
    }
    m.observer_form = i.observer.form().as_str().to_string();
    m.observer_gain = i.observer.flat();
    m
}

#[test]
fn gains_are_typed_on_the_wire_and_the_positional_lists_of_older_recordings_still_read() {
    for observer in [
        ObserverGains::Paper([[0.1, 0.2, 0.3, 0.4], [0.5, 0.6, 0.7, 0.8]]),
        ObserverGains::Normalized([0.1, 0.2, 0.3, 0.4]),
    ] {
        let mut i = instantiation();
        if let ObserverGains::Normalized(_) = observer {
            i.scenario.observer.form = crate::scenario::ObserverForm::Normalized;
        }
        i.observer = observer;
        let m = i.to_message();
        assert!(m.controller_gain.is_empty() && m.observer_gain.is_empty());
        assert!(m.observer_form.is_empty());
        assert_eq!(Instantiation::from_message(&m).unwrap(), i);
        assert_eq!(Instantiation::from_message(&positional(&i)).unwrap(), i);
        // One typed half without the other is neither version's message.
        let mut half = m.clone();
        half.observer = None;
        let e = Instantiation::from_message(&half).unwrap_err().to_string();
        assert!(e.contains("both or neither"), "{e}");
        let mut short = m;
        if let Some(c) = short.controller.as_mut() {
            c.k.pop();
        }
        let e = Instantiation::from_message(&short).unwrap_err().to_string();
        assert!(e.contains("controller K: 4 values, expected 5"), "{e}");
    }
}

#[test]
fn doubles_cross_the_wire_bit_for_bit() {
    let values = [0.1 + 0.2, f64::MIN_POSITIVE, -0.0, 1e300, 5399.94160028975];
    let m = pb::PlantOutput {
        step: 7,
        t: 0.007,
        position: values[0],
        stiffness: values[4],
        force: values[3],
        state: values.to_vec(),
        measurement: values.to_vec(),
        actuator_force: Some(values[1]),
    };
    let back: pb::PlantOutput = decode(&encode(&m)).unwrap();
    assert_eq!(
        back.state.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        values.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn bad_instantiations_are_refused_with_a_reason() {
    // The positional lists of protocol version 4 and earlier.
    let mut m = positional(&instantiation());
    m.controller_gain.pop();
    let e = Instantiation::from_message(&m).unwrap_err().to_string();
    assert!(e.contains("controller gains"), "{e}");
    let mut m = positional(&instantiation());
    m.observer_form = "normalized".into();
    let e = Instantiation::from_message(&m).unwrap_err().to_string();
    assert!(e.contains("observer form"), "{e}");
    // The typed gains.
    let mut m = instantiation().to_message();
    m.observer = Some(pb::ObserverGains {
        form: Some(pb::observer_gains::Form::Normalized(pb::ObserverGain {
            l: vec![0.1; 4],
        })),
    });
    let e = Instantiation::from_message(&m).unwrap_err().to_string();
    assert!(e.contains("observer gains of form `normalized`"), "{e}");
    let mut m = instantiation().to_message();
    if let Some(pb::observer_gains::Form::Paper(p)) =
        m.observer.as_mut().and_then(|o| o.form.as_mut())
    {
        p.l2 = None;
    }
    let e = Instantiation::from_message(&m).unwrap_err().to_string();
    assert!(e.contains("observer gain L2: 0 values, expected 4"), "{e}");
    let mut m = instantiation().to_message();
    if let Some(c) = m.controller.as_mut() {
        c.k[2] = f64::NAN;
    }
    let e = Instantiation::from_message(&m).unwrap_err().to_string();
    assert!(e.contains("controller_gain[2] = NaN"), "{e}");
    let mut m = instantiation().to_message();
    m.scenario_toml = "nonsense".into();
    assert!(Instantiation::from_message(&m).is_err());
    assert!(decode::<pb::Instantiate>(&[0xff, 0xff, 0xff]).is_err());
}

#[test]
fn keys_are_scoped_by_run_and_name_the_role() {
    assert_eq!(keys::output("r1", Role::Plant), "pac/r1/plant/out");
    assert_eq!(
        keys::alive("r1", Role::Controller, "a1b2"),
        "pac/r1/alive/controller/a1b2"
    );
    assert_eq!(
        keys::session_in_alive("pac/r1/alive/controller/a1b2"),
        Some("a1b2")
    );
    assert_eq!(keys::session_in_alive("pac/r1/controller/ready"), None);
    assert_eq!(
        keys::role_in("pac/r1/alive/observer/a1b2"),
        Some(Role::Observer)
    );
    assert_eq!(
        keys::role_in("pac/r1/controller/ready"),
        Some(Role::Controller)
    );
}

#[test]
fn envelopes_tell_the_runs_messages_from_stale_and_foreign_ones() {
    let ours = envelope("r1", "");
    assert_eq!(open_envelope(Some(&ours), &ours, "r1"), Ok(String::new()));
    let addressed = envelope("r1", "a1b2");
    assert_eq!(
        open_envelope(Some(&addressed), &ours, "r1"),
        Ok("a1b2".to_string())
    );
    assert_eq!(open_envelope(None, &ours, "r1"), Err(Rejection::NoEnvelope));
    assert_eq!(
        open_envelope(Some(&[0xff, 0xff, 0xff]), &ours, "r1"),
        Err(Rejection::NoEnvelope)
    );
    let other_run = envelope("r2", "");
    assert_eq!(
        open_envelope(Some(&other_run), &ours, "r1"),
        Err(Rejection::OtherRun)
    );
    let old = encode(&pb::Envelope {
        protocol_version: PROTOCOL_VERSION - 1,
        run_id: "r1".into(),
        to: String::new(),
        tags: Vec::new(),
    });
    assert_eq!(
        open_envelope(Some(&old), &ours, "r1"),
        Err(Rejection::OtherVersion)
    );
}

#[test]
fn the_descriptor_set_describes_the_messages() {
    let fds: prost_types_stub::FileDescriptorSet = decode(DESCRIPTOR_SET).unwrap();
    assert!(fds
        .file
        .iter()
        .any(|f| f.package.as_deref() == Some("pac.v1")));
}

/// Minimal decoding of descriptor.proto's FileDescriptorSet (just the fields the test reads).
mod prost_types_stub {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct FileDescriptorSet {
        #[prost(message, repeated, tag = "1")]
        pub file: Vec<FileDescriptorProto>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct FileDescriptorProto {
        #[prost(string, optional, tag = "1")]
        pub name: Option<String>,
        #[prost(string, optional, tag = "2")]
        pub package: Option<String>,
    }
}
