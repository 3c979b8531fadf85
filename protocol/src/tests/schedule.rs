//! Unit tests of `src/schedule.rs`.

use super::*;

/// Around the loop, every role gets each of its needs: from its predecessor's own output
/// or forwarded by it, and every forwarder holds what it forwards when it publishes.
#[test]
fn the_ring_carries_every_need_and_forwarders_hold_what_they_forward() {
    for s in &STEP {
        let p = predecessor(s.role).unwrap();
        for need in s.before_outputs.iter().chain(s.before_step) {
            assert!(
                need.from == p || forwards(p).contains(need),
                "{}: {need:?} not carried",
                s.role.name()
            );
        }
        for f in forwards(s.role) {
            assert!(
                holds_when_publishing(s.role, f.from, f.lag),
                "{} forwards {f:?} it does not hold",
                s.role.name()
            );
        }
    }
    assert_eq!(
        forwards(Role::Plant),
        vec![Need {
            from: Role::Controller,
            lag: 1
        }]
    );
    assert_eq!(
        forwards(Role::Observer),
        vec![Need {
            from: Role::Plant,
            lag: 0
        }]
    );
    assert!(forwards(Role::Controller).is_empty());
    assert!(!holds_when_publishing(Role::Controller, Role::Plant, 1));
}

/// Each consumer named by a stage needs that stage's outputs, and each need's source names
/// the needing role among its consumers: the two halves of the table agree.
#[test]
fn consumers_and_needs_agree() {
    for s in &STEP {
        for c in s.consumers.iter().filter(|c| **c != Role::Orchestrator) {
            assert!(
                inputs_of(*c).contains(&s.role),
                "{c:?} does not need {:?}",
                s.role
            );
        }
        assert!(
            s.consumers.contains(&Role::Orchestrator),
            "{:?} unrecorded",
            s.role
        );
        for from in inputs_of(s.role) {
            let source = stage(from).expect("a participant");
            assert!(
                source.consumers.contains(&s.role),
                "{from:?} -> {:?}",
                s.role
            );
        }
    }
}

/// ORDER publishes every same-step need before it is needed: a role's before-output needs
/// of lag 0 come from roles earlier in ORDER, so point k never waits on itself.
#[test]
fn the_order_publishes_each_input_before_it_is_needed() {
    for (i, role) in ORDER.iter().enumerate() {
        let s = stage(*role).expect("a participant");
        for n in s.before_outputs.iter().filter(|n| n.lag == 0) {
            let j = ORDER.iter().position(|r| *r == n.from).expect("in ORDER");
            assert!(j < i, "{role:?} needs {:?} of the same step first", n.from);
        }
    }
    assert_eq!(ORDER.len(), STEP.len());
}

/// The names the hosts' timeouts give (the fault tests read them).
#[test]
fn needs_are_named_by_their_source_symbol_and_step() {
    let names: Vec<String> = STEP
        .iter()
        .flat_map(|s| s.before_outputs.iter().chain(s.before_step))
        .map(describe)
        .collect();
    assert_eq!(
        names,
        [
            "the controller's u_k",
            "the plant's y_k",
            "the controller's u_k-1",
            "the observer's zhat_k",
            "the plant's y_k"
        ]
    );
}

#[test]
fn a_need_of_a_step_before_the_run_does_not_exist() {
    let u_previous = STEP[1].before_outputs[1];
    assert!(!exists_at(&u_previous, 0, 0));
    assert!(exists_at(&u_previous, 1, 0));
    assert!(!exists_at(&u_previous, 500, 500));
    assert!(exists_at(&u_previous, 501, 500));
}
