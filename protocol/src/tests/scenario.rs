use super::*;

pub(crate) const PAPER: &str = include_str!("../../../scenarios/paper.toml");

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, Path::new("test.toml"))
}

fn with(old: &str, new: &str) -> String {
    assert!(PAPER.contains(old), "fixture lacks {old}");
    PAPER.replacen(old, new, 1)
}

fn out_of_range_key(text: &str) -> String {
    match parse(text) {
        Err(ScenarioError::OutOfRange { key, .. }) => key,
        other => panic!("expected an out-of-range error, got {other:?}"),
    }
}

#[test]
fn paper_scenario_parses_with_table_1_values() {
    let s = parse(PAPER).unwrap();
    assert_eq!(s.pantograph.m1, 8.0);
    assert_eq!(s.pantograph.k1, 10000.0);
    assert_eq!(s.catenary.k0, Some(3600.0));
    assert_eq!(s.catenary.model, CatenaryModel::TwoStiffness);
    assert_eq!(s.observer.form, ObserverForm::Paper);
    assert_eq!(s.steps(), 5000);
    assert_eq!(s.stiffness_bounds(), Some((1800.0, 5400.0)));
    assert!((s.speed_mps().unwrap() - 83.333_333_333_333_33).abs() < 1e-12);
}

fn invalid_key(text: &str) -> String {
    match parse(text) {
        Err(ScenarioError::Invalid { key, .. }) => key,
        other => panic!("expected an invalid-key error, got {other:?}"),
    }
}

const SPATIAL: &str = include_str!("../../../scenarios/spatial-speed-ramp.toml");

#[test]
fn spatial_map_and_speed_profile_parse() {
    let s = parse(SPATIAL).unwrap();
    assert_eq!(s.catenary.model, CatenaryModel::SpatialMap);
    assert_eq!(s.catenary.map.as_deref(), Some("maps/line-20-spans.toml"));
    assert_eq!(s.catenary.map_data, None, "only load() reads the map file");
    assert_eq!(s.train.speed_profile, Some(ProfileAxis::Time));
    assert_eq!(s.speed_mps(), None);
    assert_eq!(s.stiffness_bounds(), None);
    assert_eq!(s.catenary_period(), None);
    assert_eq!(s.nominal_stiffness(2000.0, 6000.0), 4000.0);
}

#[test]
fn load_embeds_the_map_and_the_recorded_toml_is_self_contained() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/spatial-300kmh.toml");
    let s = Scenario::load(&path).unwrap();
    let data = s.catenary.map_data.clone().unwrap();
    assert!(data.contains("[[span]]"));
    // The TOML a run records and sends parses back, map included, without the file.
    let back = Scenario::from_toml_str(&s.to_toml_string(), Path::new("elsewhere.toml")).unwrap();
    assert_eq!(back, s);
}

#[test]
fn a_missing_map_file_names_the_key_and_the_file() {
    let dir = std::env::temp_dir().join(format!("pac-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(
        &path,
        SPATIAL.replace("maps/line-20-spans.toml", "maps/none.toml"),
    )
    .unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(e.contains("catenary.map") && e.contains("none.toml"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn each_model_requires_its_own_keys() {
    let spatial_without_map = SPATIAL.replace("map = \"maps/line-20-spans.toml\"", "");
    assert_eq!(invalid_key(&spatial_without_map), "catenary.map");
    let spatial_with_span = SPATIAL.replace("bounds_margin = 0.05", "span = 65.0");
    assert_eq!(invalid_key(&spatial_with_span), "catenary.span");
    assert_eq!(invalid_key(&with("v = 0.5", "")), "catenary.v");
    assert_eq!(
        invalid_key(&with("span = 65.0", "span = 65.0\nmap = \"m.toml\"")),
        "catenary.map"
    );
    let margin = SPATIAL.replace("bounds_margin = 0.05", "bounds_margin = 1.5");
    assert_eq!(out_of_range_key(&margin), "catenary.bounds_margin");
}

#[test]
fn speed_is_either_constant_or_a_profile_of_increasing_points() {
    let both = with(
        "speed_kmh = 300.0",
        "speed_kmh = 300.0\nspeed_profile = \"time\"\nspeed_points = [[0.0, 1.0]]",
    );
    assert_eq!(invalid_key(&both), "train");
    assert_eq!(
        invalid_key(&with("speed_kmh = 300.0", "")),
        "train.speed_kmh"
    );
    let unsorted = SPATIAL.replace(
        "[[0.0, 200.0], [10.0, 320.0]]",
        "[[0.0, 200.0], [0.0, 320.0]]",
    );
    assert_eq!(out_of_range_key(&unsorted), "train.speed_points[1]");
    let at_rest = SPATIAL
        .replace("speed_profile = \"time\"", "speed_profile = \"position\"")
        .replace(
            "[[0.0, 200.0], [10.0, 320.0]]",
            "[[0.0, 0.0], [100.0, 320.0]]",
        );
    assert_eq!(out_of_range_key(&at_rest), "train.speed_points[0]");
    let contact = SPATIAL.replace("contact = \"bilateral\"", "contact = \"sticky\"");
    assert!(matches!(parse(&contact), Err(ScenarioError::Parse { .. })));
}

#[test]
fn round_trips_through_toml() {
    let s = parse(PAPER).unwrap();
    let again = parse(&s.to_toml_string()).unwrap();
    assert_eq!(s, again);
}

#[test]
fn range_errors_name_the_key() {
    assert_eq!(
        out_of_range_key(&with("m1 = 8.0", "m1 = 0.0")),
        "pantograph.m1"
    );
    assert_eq!(
        out_of_range_key(&with("m2 = 12.0", "m2 = -1.0")),
        "pantograph.m2"
    );
    assert_eq!(
        out_of_range_key(&with("k1 = 10000.0", "k1 = 0.0")),
        "pantograph.k1"
    );
    assert_eq!(
        out_of_range_key(&with("K0 = 3600.0", "K0 = -5.0")),
        "catenary.K0"
    );
    assert_eq!(out_of_range_key(&with("v = 0.5", "v = 1.0")), "catenary.v");
    assert_eq!(out_of_range_key(&with("v = 0.5", "v = -0.1")), "catenary.v");
    assert_eq!(
        out_of_range_key(&with("alpha = 10.0", "alpha = 50.0")),
        "controller.alpha"
    );
    assert_eq!(
        out_of_range_key(&with("gamma = 20.0", "gamma = -1.0")),
        "observer.gamma"
    );
    assert_eq!(
        out_of_range_key(&with("step = 0.001", "step = 0.0")),
        "simulation.step"
    );
    assert_eq!(
        out_of_range_key(&with("step = 0.001", "step = 0.003")),
        "simulation.duration"
    );
    assert_eq!(
        out_of_range_key(&with("evaluate_from = 2.0", "evaluate_from = 5.0")),
        "simulation.evaluate_from"
    );
    assert_eq!(
        out_of_range_key(&with("K0 = 3600.0", "K0 = nan")),
        "catenary.K0"
    );
}

#[test]
fn unknown_key_is_named_with_its_table_and_line() {
    let text = with("b2 = 30.0", "b2 = 30.0\nb3 = 1.0");
    match parse(&text) {
        Err(ScenarioError::Parse { key, line, .. }) => {
            assert_eq!(key.as_deref(), Some("pantograph.b3"));
            let expected = text.lines().position(|l| l.starts_with("b3")).unwrap() + 1;
            assert_eq!(line, Some(expected));
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn wrong_type_is_named() {
    match parse(&with("speed_kmh = 300.0", "speed_kmh = \"fast\"")) {
        Err(ScenarioError::Parse { key, message, .. }) => {
            assert_eq!(key.as_deref(), Some("train.speed_kmh"));
            assert!(message.contains("invalid type"), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn missing_key_is_named() {
    let text: String = PAPER
        .lines()
        .filter(|l| !l.starts_with("b1 ="))
        .map(|l| format!("{l}\n"))
        .collect();
    match parse(&text) {
        Err(ScenarioError::Parse { key, .. }) => {
            assert_eq!(key.as_deref(), Some("pantograph.b1"));
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn unknown_form_is_rejected() {
    let err = parse(&with("form = \"paper\"", "form = \"kalman\"")).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("observer.form"), "{text}");
}

#[test]
fn missing_file_names_the_path() {
    let err = Scenario::load(Path::new("/nonexistent/dir/x.toml")).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/dir/x.toml"));
}

#[test]
fn an_fmu_plant_is_optional_and_must_name_an_fmu() {
    assert_eq!(parse(PAPER).unwrap().plant, None);
    let text = format!("{PAPER}\n[plant]\nfmu = \"build/plant.fmu\"\n");
    let s = parse(&text).unwrap();
    assert_eq!(
        s.plant.as_ref().map(|p| p.fmu.as_str()),
        Some("build/plant.fmu")
    );
    assert_eq!(parse(&s.to_toml_string()).unwrap(), s);
    // Without the key the scenario serialises as before (recordings keep their bytes).
    assert!(!parse(PAPER).unwrap().to_toml_string().contains("[plant]"));
    let bad = format!("{PAPER}\n[plant]\nfmu = \"plant.so\"\n");
    assert_eq!(invalid_key(&bad), "plant.fmu");
    let unknown = format!("{PAPER}\n[plant]\nfmu = \"p.fmu\"\nspeed = 1\n");
    assert!(parse(&unknown).is_err());
}

const FE: &str = include_str!("../../../scenarios/fe-en50318-300kmh.toml");

fn fe_with(old: &str, new: &str) -> String {
    assert!(FE.contains(old), "fixture lacks {old}");
    FE.replacen(old, new, 1)
}

#[test]
fn finite_element_scenario_parses_and_load_embeds_the_catenary() {
    let s = parse(FE).unwrap();
    assert_eq!(s.catenary.model, CatenaryModel::FiniteElement);
    assert_eq!(s.catenary.fe.as_deref(), Some("en50318/catenary.toml"));
    assert_eq!(s.catenary.fe_data, None, "only load() reads the FE file");
    assert_eq!(s.stiffness_bounds(), None);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/fe-en50318-300kmh.toml");
    let loaded = Scenario::load(&path).unwrap();
    let data = loaded.catenary.fe_data.clone().unwrap();
    assert!(data.contains("[contact_wire]"));
    let back = Scenario::from_toml_str(&loaded.to_toml_string(), Path::new("r.toml")).unwrap();
    assert_eq!(back, loaded, "the recorded scenario carries the FE file");
}

#[test]
fn finite_element_keys_are_named_in_errors() {
    assert_eq!(
        invalid_key(&fe_with("fe = \"en50318/catenary.toml\"", "")),
        "catenary.fe"
    );
    let fe_in_paper = with("span = 65.0", "span = 65.0\nfe = \"en50318/catenary.toml\"");
    assert_eq!(invalid_key(&fe_in_paper), "catenary.fe");
    let fe_in_map = SPATIAL.replace("bounds_margin = 0.05", "fe = \"x.toml\"");
    assert_eq!(invalid_key(&fe_in_map), "catenary.fe");
    let map_in_fe = fe_with("bounds_margin = 0.05", "map = \"maps/x.csv\"");
    assert_eq!(invalid_key(&map_in_fe), "catenary.map");
    assert_eq!(
        invalid_key(&fe_with("bounds_margin = 0.05", "span = 60.0")),
        "catenary.span"
    );
    assert_eq!(
        invalid_key(&fe_with("bounds_margin = 0.05", "v = 0.3")),
        "catenary.v"
    );
    let unilateral = fe_with("bounds_margin = 0.05", "contact = \"unilateral\"");
    assert_eq!(invalid_key(&unilateral), "catenary.contact");
    let margin = fe_with("bounds_margin = 0.05", "bounds_margin = 1.5");
    assert_eq!(out_of_range_key(&margin), "catenary.bounds_margin");
    let moved = fe_with("initial_state = [0.0, 0.0", "initial_state = [0.0, 0.1");
    assert_eq!(out_of_range_key(&moved), "pantograph.initial_state[1]");
    let no_uplift = fe_with("target_force = 120.0", "target_force = 0.0");
    assert_eq!(out_of_range_key(&no_uplift), "controller.target_force");
    match parse(&fe_with("fe = \"en50318/catenary.toml\"", "fe = 3")) {
        Err(ScenarioError::Parse { key, .. }) => assert_eq!(key.as_deref(), Some("catenary.fe")),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn a_missing_fe_file_names_the_key_and_the_file() {
    let dir = std::env::temp_dir().join(format!("pac-fe-missing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(&path, fe_with("en50318/catenary.toml", "nowhere.toml")).unwrap();
    let e = Scenario::load(&path).unwrap_err();
    let _ = std::fs::remove_dir_all(&dir);
    match &e {
        ScenarioError::Invalid { key, message, .. } => {
            assert_eq!(key, "catenary.fe");
            assert!(message.contains("nowhere.toml"), "{message}");
        }
        other => panic!("expected an invalid-key error, got {other:?}"),
    }
}

const FE_ACTIVE: &str = include_str!("../../../scenarios/fe-active-300kmh.toml");

/// `controller.span_harmonics` and `controller.effort_weight`: catenary-aware only, harmonics
/// 1–40 at most 4 and distinct, a constant speed, equal spans; the weight in (0, 10].
#[test]
fn span_harmonics_and_effort_weight_are_checked_and_named() {
    // The shipped scenario's own `span_harmonics = [1]` replaced by `new`.
    let active = |new: &str| {
        let old = "span_harmonics = [1]";
        assert!(FE_ACTIVE.contains(old));
        FE_ACTIVE.replacen(old, new, 1)
    };
    let s = parse(&active("span_harmonics = [1, 5]\neffort_weight = 0.5")).unwrap();
    assert_eq!(s.controller.span_harmonics, Some(vec![1, 5]));
    assert_eq!(s.controller.effort_weight, Some(0.5));
    assert_eq!(s.constant_speed_mps(), Some(300.0 / 3.6));
    let h = "controller.span_harmonics";
    assert_eq!(out_of_range_key(&active("span_harmonics = [0]")), h);
    assert_eq!(out_of_range_key(&active("span_harmonics = [41]")), h);
    assert_eq!(invalid_key(&active("span_harmonics = [1, 2, 3, 4, 5]")), h);
    assert_eq!(invalid_key(&active("span_harmonics = [2, 2]")), h);
    let ramp = active("span_harmonics = [1]").replacen(
        "speed_points = [[60.0, 300.0]]",
        "speed_points = [[60.0, 250.0], [300.0, 300.0]]",
        1,
    );
    assert_eq!(invalid_key(&ramp), h);
    let paper = with("target_force", "span_harmonics = [1]\ntarget_force");
    assert_eq!(
        invalid_key(&paper),
        h,
        "the paper's method has no resonators"
    );
    let w = "controller.effort_weight";
    assert_eq!(out_of_range_key(&active("effort_weight = 0.0")), w);
    assert_eq!(out_of_range_key(&active("effort_weight = 11.0")), w);
    assert_eq!(
        invalid_key(&with("target_force", "effort_weight = 1.0\ntarget_force")),
        w
    );
}

#[test]
fn dotted_overrides_edit_the_text_and_are_validated_as_a_file() {
    let text = include_str!("../../../scenarios/paper.toml");
    let file = Path::new("paper.toml");
    let set = |key: &str, value: Option<toml::Value>| vec![(key.to_string(), value)];
    let edited = crate::with_overrides(text, file, &set("observer.gamma", Some(10.into())))
        .expect("an override of a known key");
    let s = Scenario::from_toml_str(&edited, file).expect("valid");
    assert_eq!(s.observer.gamma, 10.0);
    let same = Scenario::from_toml_str(&text.replacen("gamma = 20.0", "gamma = 10.0", 1), file)
        .expect("valid");
    assert_eq!(s, same);
    // Out of range: the validator's own refusal, naming the key.
    let edited =
        crate::with_overrides(text, file, &set("observer.gamma", Some((-2.0).into()))).unwrap();
    let e = Scenario::from_toml_str(&edited, file).unwrap_err();
    assert!(e.to_string().contains("observer.gamma"), "{e}");
    // Through a value: refused by name, before any parsing of the result.
    let e =
        crate::with_overrides(text, file, &set("observer.gamma.x", Some(1.into()))).unwrap_err();
    assert!(e.to_string().contains("`observer.gamma` is a value"), "{e}");
    let e = crate::with_overrides(text, file, &set("observer..gamma", Some(1.into()))).unwrap_err();
    assert!(e.to_string().contains("dotted"), "{e}");
    // None removes a key: a required one is then missing.
    let edited = crate::with_overrides(text, file, &set("observer.gamma", None)).unwrap();
    let e = Scenario::from_toml_str(&edited, file).unwrap_err();
    assert!(e.to_string().contains("gamma"), "{e}");
}
