//! Unit tests of `src/fmi/external.rs`.

use super::*;

#[test]
fn descriptions_of_both_versions_give_the_float_variables() {
    let p = Path::new("x.fmu");
    let fmi3 = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{t}">
            <CoSimulation modelIdentifier="m"/><ModelVariables>
            <Float64 name="u" valueReference="1" causality="input"/>
            <Int32 name="n" valueReference="2"/>
            <Float64 name="y" valueReference="7" causality="output"/></ModelVariables>
            </fmiModelDescription>"#;
    let d = parse_description(p, fmi3).unwrap();
    assert_eq!(
        (d.version, d.identifier.as_str(), d.token.as_str()),
        (3, "m", "{t}")
    );
    assert_eq!(d.variables, vec![("u".into(), 1), ("y".into(), 7)]);
    let fmi2 = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
            <CoSimulation modelIdentifier="id"/><ModelVariables>
            <ScalarVariable name="u" valueReference="3"><Real start="0"/></ScalarVariable>
            <ScalarVariable name="b" valueReference="4"><Boolean/></ScalarVariable>
            </ModelVariables></fmiModelDescription>"#;
    let d = parse_description(p, fmi2).unwrap();
    assert_eq!((d.version, d.token.as_str()), (2, "{g}"));
    assert_eq!(d.variables, vec![("u".into(), 3)]);
}

#[test]
fn model_exchange_only_and_broken_descriptions_are_refused_by_name() {
    let p = Path::new("x.fmu");
    let me = r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="t">
            <ModelExchange modelIdentifier="m"/><ModelVariables/></fmiModelDescription>"#;
    let e = parse_description(p, me).err().map(|e| e.to_string());
    assert!(e.is_some_and(|e| e.contains("not a co-simulation FMU")));
    let e = parse_description(p, "<a").err().map(|e| e.to_string());
    assert!(e.is_some_and(|e| e.contains("x.fmu: not a usable FMU")));
    let old = r#"<fmiModelDescription fmiVersion="1.0"/>"#;
    assert!(parse_description(p, old).is_err());
    let e = ExternalFmu::load(Path::new("/nonexistent.fmu")).err();
    assert!(e.is_some_and(|e| e.to_string().contains("cannot read")));
}
