//! Unit tests of `src/gains.rs`.

use super::*;

#[test]
fn parses_every_observer_form_and_refuses_a_mismatch() {
    let paper = r#"{"controller": {"K": [1, 2, 3, 4, 5]},
            "observer": {"form": "paper", "L": [[1, 2, 3, 4], [5, 6, 7, 8]]}}"#;
    let g = DesignGains::from_json(paper).unwrap();
    assert_eq!(g.controller.k, [1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(g.controller.k_actuator, None);
    assert_eq!(g.observer.l.form(), ObserverForm::Paper);
    let normalized = r#"{"controller": {"K": [1, 2, 3, 4, 5]},
            "observer": {"form": "normalized", "L": [1, 2, 3, 4]}}"#;
    assert!(DesignGains::from_json(normalized).is_ok());
    let mismatch = normalized.replace("normalized", "paper");
    assert!(DesignGains::from_json(&mismatch)
        .unwrap_err()
        .contains("observer.form"));
    assert!(DesignGains::from_json(r#"{"controller": {"K": [1, 2]}}"#).is_err());
    let instrumented = r#"{"controller": {"K": [1, 2, 3, 4, 5], "K_actuator": 0.5},
            "observer": {"form": "instrumented", "L": [[1, 2, 3, 4], [0, 0, 0, 0], [5, 6, 7, 8],
            [0, 0, 0, 0], [0, 0, 0, 0]]}}"#;
    let g = DesignGains::from_json(instrumented).unwrap();
    assert_eq!(g.controller.k_actuator, Some(0.5));
    let flat = g.observer.l.flat();
    assert_eq!(
        ObserverGains::from_flat(ObserverForm::Instrumented, &flat),
        Some(g.observer.l)
    );
    assert_eq!(
        ObserverGains::from_flat(ObserverForm::Instrumented, &flat[..8]),
        None
    );
}
