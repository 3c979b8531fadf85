//! Unit tests of `src/fmi/description.rs`.

use super::*;

#[test]
fn token_is_a_guid_that_follows_the_text() {
    let a = token("a = 1");
    assert_eq!(a.len(), 38);
    assert!(a.starts_with('{') && a.ends_with('}'));
    assert_eq!(a, token("a = 1"));
    assert_ne!(a, token("a = 2"));
}

#[test]
fn descriptions_list_every_variable_with_exact_start_values() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let s = Scenario::load(&path).unwrap();
    let text = s.to_toml_string();
    for version in [FmiVersion::Fmi2, FmiVersion::Fmi3] {
        let xml = model_description(version, &s, &text);
        assert!(xml.contains(&token(&text)));
        assert!(xml.contains("name=\"K0\""), "{xml}");
        assert!(xml.contains("unit=\"N/m\" start=\"3600\""), "{xml}");
        assert!(xml.contains("stepSize=\"0.001\""));
        let outputs = xml.matches("causality=\"output\"").count();
        assert_eq!(outputs, 7);
    }
    let fmi2 = model_description(FmiVersion::Fmi2, &s, &text);
    // y is the third variable (after time and u).
    assert!(fmi2.contains("<Unknown index=\"3\"/>"));
    let fmi3 = model_description(FmiVersion::Fmi3, &s, &text);
    assert!(fmi3.contains("<Output valueReference=\"2\"/>"));
}
