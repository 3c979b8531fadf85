//! Property tests of the untrusted-input parsers: scenario TOML, wire messages, Instantiate.
//! None may panic, and every error must name what is wrong (the file and key, the message type,
//! the Instantiate field).

use std::ops::Range;
use std::path::Path;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, RngSeed};

use crate::scenario::{Scenario, MAX_PLANT_SUBSTEPS};
use crate::wire::{self, pb, Instantiation};
use crate::ScenarioError;

/// Deterministic runs (fixed seed) that write no regression files into the tree;
/// PROPTEST_CASES and PROPTEST_RNG_SEED override the count and the seed for longer local fuzzing.
fn config(cases: u32) -> Config {
    let from_env = Config::default();
    let set = |name: &str| std::env::var_os(name).is_some();
    Config {
        cases: if set("PROPTEST_CASES") {
            from_env.cases
        } else {
            cases
        },
        failure_persistence: None,
        rng_seed: if set("PROPTEST_RNG_SEED") {
            from_env.rng_seed
        } else {
            RngSeed::Fixed(0x7061_635f_6675_7a7a)
        },
        ..from_env
    }
}

const SHIPPED: [(&str, &str); 5] = [
    ("paper.toml", include_str!("../../../scenarios/paper.toml")),
    (
        "paper-200kmh.toml",
        include_str!("../../../scenarios/paper-200kmh.toml"),
    ),
    (
        "spatial-300kmh.toml",
        include_str!("../../../scenarios/spatial-300kmh.toml"),
    ),
    (
        "spatial-300kmh-unilateral.toml",
        include_str!("../../../scenarios/spatial-300kmh-unilateral.toml"),
    ),
    (
        "spatial-speed-ramp.toml",
        include_str!("../../../scenarios/spatial-speed-ramp.toml"),
    ),
];

/// A file name that cannot be mistaken for any other text of a message.
const FILE: &str = "fuzz-dir/scenario-under-test.toml";

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, Path::new(FILE))
}

/// A float as TOML writes it (`{:?}` gives `NaN`, which TOML spells `nan`).
fn toml_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else {
        format!("{x:?}")
    }
}

/// Any f64, weighted towards the special and the plausible values.
fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => any::<f64>(),
        1 => prop::sample::select(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            1e-300,
            1e300,
            -1.0,
        ]),
        2 => -1e4..1e4f64,
        2 => 0.0..2.0f64,
    ]
}

/// Byte ranges of the numeric literals in value position (outside strings and comments).
fn numbers(text: &str) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start();
        let skip = trimmed.starts_with('[') || trimmed.starts_with('#');
        if let (false, Some(eq)) = (skip, line.find('=')) {
            let bytes = line.as_bytes();
            let mut i = eq + 1;
            let mut in_string = false;
            while i < bytes.len() {
                let c = bytes[i];
                if c == b'"' {
                    in_string = !in_string;
                } else if !in_string && c == b'#' {
                    break;
                } else if !in_string && (c.is_ascii_digit() || c == b'-' || c == b'+') {
                    let start = i;
                    while i < bytes.len() && b"0123456789.eE+-_".contains(&bytes[i]) {
                        i += 1;
                    }
                    out.push(offset + start..offset + i);
                    continue;
                }
                i += 1;
            }
        }
        offset += line.len();
    }
    out
}

#[derive(Debug, Clone)]
enum Mutation {
    Replace(Index, f64),
    Delete(Index),
    Duplicate(Index),
    /// A `key = value` line inserted before a line; `key` may be quoted unicode.
    Insert(Index, String, String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let key = prop_oneof![
        "[a-z_][a-z0-9_]{0,11}",
        // Any character a TOML basic string allows.
        "[^\"\\\\\u{0}-\u{1f}\u{7f}]{1,8}".prop_map(|k| format!("\"{k}\"")),
        prop::sample::select(vec!["m1", "K0", "map", "step", "plant_substeps", "contact"])
            .prop_map(String::from),
    ];
    let value = prop_oneof![
        any_value().prop_map(toml_float),
        any::<i64>().prop_map(|i| i.to_string()),
        Just("\"text\"".to_string()),
        Just("[1.0, 2.0]".to_string()),
    ];
    prop_oneof![
        3 => (any::<Index>(), any_value()).prop_map(|(i, v)| Mutation::Replace(i, v)),
        1 => any::<Index>().prop_map(Mutation::Delete),
        1 => any::<Index>().prop_map(Mutation::Duplicate),
        2 => (any::<Index>(), key, value).prop_map(|(i, k, v)| Mutation::Insert(i, k, v)),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match m {
        Mutation::Replace(i, v) => {
            let spots = numbers(text);
            let r = spots[i.index(spots.len())].clone();
            format!("{}{}{}", &text[..r.start], toml_float(*v), &text[r.end..])
        }
        Mutation::Delete(i) => {
            let n = i.index(lines.len());
            lines
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != n)
                .map(|(_, l)| *l)
                .collect()
        }
        Mutation::Duplicate(i) => {
            let n = i.index(lines.len());
            let mut out: Vec<&str> = lines.clone();
            out.insert(n, lines[n]);
            out.concat()
        }
        Mutation::Insert(i, key, value) => {
            let n = i.index(lines.len() + 1);
            let line = format!("{key} = {value}\n");
            let mut out: Vec<&str> = lines.clone();
            out.insert(n, &line);
            out.concat()
        }
    }
}

/// The contract of every scenario error: it names the file, and (except an unreadable file) the
/// key, and its one-line message shows both.
fn assert_names_file_and_key(err: &ScenarioError, text: &str) {
    let shown = err.to_string();
    assert!(
        shown.contains(FILE),
        "no file name in `{shown}`\n--- input:\n{text}"
    );
    let key = match err {
        ScenarioError::Read { .. } => return,
        ScenarioError::Parse { key, .. } => key.clone(),
        ScenarioError::OutOfRange { key, .. } | ScenarioError::Invalid { key, .. } => {
            Some(key.clone())
        }
    };
    match key {
        Some(k) if !k.is_empty() => {
            assert!(
                shown.contains(&format!("`{k}`")),
                "key `{k}` not shown in `{shown}`"
            )
        }
        _ => panic!("no key in `{shown}` ({err:?})\n--- input:\n{text}"),
    }
    assert!(!shown.contains('\n'), "multi-line message `{shown}`");
}

/// A scenario that parses must re-serialise to itself: it crosses the wire as TOML.
fn assert_round_trips(s: &Scenario) {
    let again = parse(&s.to_toml_string()).unwrap();
    assert_eq!(&again, s);
}

/// TOML-looking lines from fragments of the schema, to get past the tokenizer.
fn tomlish() -> impl Strategy<Value = String> {
    let fragment = prop_oneof![
        prop::sample::select(vec![
            "[pantograph]",
            "[catenary]",
            "[train]",
            "[controller]",
            "[observer]",
            "[simulation]",
            "[[span]]",
            "[a.b]",
            "[",
            "]",
            "model = \"spatial-map\"",
            "model = \"two-stiffness\"",
            "form = \"paper\"",
            "initial_state = [0.0, 0.0, 0.0, 0.0]",
            "speed_points = [[0.0, 1.0]]",
            "speed_profile = \"time\"",
            "map = \"x.csv\"",
            "x = { a = 1 }",
            "\"k\u{e9}y\" = 1",
            "k = \"\u{1f600}\"",
            "# comment",
            "",
        ])
        .prop_map(String::from),
        "[a-zA-Z_0-9]{1,10} = [-+0-9.eEnaif_]{1,10}",
        "\\PC{0,12}",
    ];
    prop::collection::vec(fragment, 0..40).prop_map(|lines| lines.join("\n"))
}

/// A char boundary of `text` from an index.
fn boundary(text: &str, i: &Index) -> usize {
    let bounds: Vec<usize> = text
        .char_indices()
        .map(|(b, _)| b)
        .chain([text.len()])
        .collect();
    bounds[i.index(bounds.len())]
}

proptest! {
    #![proptest_config(config(1024))]

    #[test]
    fn scenario_parser_never_panics_on_arbitrary_text(text in prop_oneof![any::<String>(), tomlish()]) {
        if let Err(e) = parse(&text) {
            prop_assert!(e.to_string().contains(FILE), "{e}");
            // Even where no key can be told, a syntax error names its line.
            prop_assert!(matches!(e, ScenarioError::Parse { line: Some(_), .. } | ScenarioError::Invalid { .. } | ScenarioError::OutOfRange { .. }), "{e:?}");
        }
    }

    /// Arbitrary text spliced into a shipped scenario at any char position.
    #[test]
    fn scenario_parser_never_panics_on_spliced_text(
        file in any::<Index>(),
        at in any::<Index>(),
        cut in 0usize..40,
        insert in "\\PC{0,12}",
    ) {
        let (_, base) = SHIPPED[file.index(SHIPPED.len())];
        let start = boundary(base, &at);
        let end = base[start..].char_indices().nth(cut).map_or(base.len(), |(b, _)| start + b);
        let text = format!("{}{insert}{}", &base[..start], &base[end..]);
        match parse(&text) {
            Ok(s) => assert_round_trips(&s),
            Err(e) => {
                prop_assert!(e.to_string().contains(FILE), "{e}");
                prop_assert!(!matches!(e, ScenarioError::Parse { line: None, .. }), "{e:?}");
            }
        }
    }

    #[test]
    fn mutated_scenarios_parse_or_name_file_and_key(
        file in any::<Index>(),
        mutations in prop::collection::vec(mutation(), 1..3),
    ) {
        let (_, base) = SHIPPED[file.index(SHIPPED.len())];
        let text = mutations.iter().fold(base.to_string(), |t, m| apply(&t, m));
        match parse(&text) {
            Ok(s) => {
                s.validate(Path::new(FILE)).unwrap();
                assert_round_trips(&s);
            }
            Err(e) => assert_names_file_and_key(&e, &text),
        }
    }
}

/// The allowed range of a key.
#[derive(Debug, Clone, Copy)]
enum Allowed {
    Positive,
    NonNegative,
    Finite,
    /// [0, 1)
    Fraction,
}

fn out_of_range(allowed: Allowed) -> BoxedStrategy<f64> {
    let non_finite = prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    let negative = prop_oneof![-1e300..-1e-300f64, Just(-f64::MIN_POSITIVE), Just(f64::MIN)];
    match allowed {
        Allowed::Positive => prop_oneof![non_finite, negative, Just(0.0), Just(-0.0)].boxed(),
        Allowed::NonNegative => prop_oneof![non_finite, negative].boxed(),
        Allowed::Finite => non_finite.boxed(),
        Allowed::Fraction => prop_oneof![non_finite, negative, 1.0..1e300f64].boxed(),
    }
}

/// Keys with a range, as (table, leaf, array element, range).
const RANGED: &[(&str, &str, Option<usize>, Allowed)] = &[
    ("pantograph", "m1", None, Allowed::Positive),
    ("pantograph", "b1", None, Allowed::NonNegative),
    ("pantograph", "k1", None, Allowed::Positive),
    ("pantograph", "m2", None, Allowed::Positive),
    ("pantograph", "b2", None, Allowed::NonNegative),
    ("pantograph", "initial_state", Some(0), Allowed::Finite),
    ("pantograph", "initial_state", Some(3), Allowed::Finite),
    ("catenary", "K0", None, Allowed::Positive),
    ("catenary", "v", None, Allowed::Fraction),
    ("catenary", "span", None, Allowed::Positive),
    ("catenary", "bounds_margin", None, Allowed::Fraction),
    ("train", "speed_kmh", None, Allowed::NonNegative),
    ("controller", "alpha", None, Allowed::NonNegative),
    ("controller", "beta", None, Allowed::Positive),
    ("controller", "target_force", None, Allowed::Finite),
    ("observer", "gamma", None, Allowed::NonNegative),
    ("observer", "initial_estimate", Some(1), Allowed::Finite),
    ("observer", "initial_estimate", Some(2), Allowed::Finite),
    ("simulation", "step", None, Allowed::Positive),
    ("simulation", "duration", None, Allowed::Positive),
    ("simulation", "evaluate_from", None, Allowed::NonNegative),
];

/// Sets `[table] leaf` (or its array element) to `value`; None if the file has no such key.
fn set(text: &str, table: &str, leaf: &str, element: Option<usize>, value: &str) -> Option<String> {
    let header = format!("[{table}]");
    let mut in_table = false;
    let mut out = String::new();
    let mut done = false;
    for line in text.split_inclusive('\n') {
        if line.trim_start().starts_with('[') {
            in_table = line.trim_start().starts_with(&header);
        }
        let is_key = line.split('=').next().map(str::trim) == Some(leaf) && line.contains('=');
        if in_table && is_key && !done {
            let new = match element {
                None => value.to_string(),
                Some(i) => {
                    let mut items = ["0.0"; 4];
                    items[i] = value;
                    format!("[{}]", items.join(", "))
                }
            };
            out.push_str(&format!("{leaf} = {new}\n"));
            done = true;
        } else {
            out.push_str(line);
        }
    }
    done.then_some(out)
}

/// A shipped file, a ranged key it has, and a value outside that key's range.
fn ranged_case() -> impl Strategy<Value = (usize, usize, f64)> {
    let pairs: Vec<(usize, usize)> = (0..SHIPPED.len())
        .flat_map(|f| (0..RANGED.len()).map(move |k| (f, k)))
        .filter(|&(f, k)| {
            let (table, leaf, element, _) = RANGED[k];
            set(SHIPPED[f].1, table, leaf, element, "1.0").is_some()
        })
        .collect();
    prop::sample::select(pairs)
        .prop_flat_map(|(f, k)| (Just(f), Just(k), out_of_range(RANGED[k].3)))
}

fn same_value(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

proptest! {
    #![proptest_config(config(1024))]

    #[test]
    fn out_of_range_values_are_reported_with_their_key((file, entry, value) in ranged_case()) {
        let base = SHIPPED[file].1;
        let (table, leaf, element, _) = RANGED[entry];
        let text = set(base, table, leaf, element, &toml_float(value)).unwrap();
        let expected = match element {
            None => format!("{table}.{leaf}"),
            Some(i) => format!("{table}.{leaf}[{i}]"),
        };
        match parse(&text) {
            Err(ScenarioError::OutOfRange { key, value: got, .. }) => {
                prop_assert_eq!(&key, &expected);
                prop_assert!(same_value(got, value), "reported {} for {}", got, value);
            }
            other => prop_assert!(false, "{expected} = {value}: expected out of range, got {other:?}"),
        }
    }

    /// `plant_substeps` is an integer key absent from the shipped files: out of its range it is
    /// an OutOfRange, out of u32 a Parse error, both naming it.
    #[test]
    fn plant_substeps_out_of_range_is_named(file in any::<Index>(), n in prop_oneof![
        Just(0i64),
        (MAX_PLANT_SUBSTEPS as i64 + 1)..=(u32::MAX as i64),
        (u32::MAX as i64 + 1)..=i64::MAX,
        i64::MIN..0,
    ]) {
        let (_, base) = SHIPPED[file.index(SHIPPED.len())];
        let text = base.replacen("[simulation]\n", &format!("[simulation]\nplant_substeps = {n}\n"), 1);
        let err = parse(&text).unwrap_err();
        assert_names_file_and_key(&err, &text);
        let key = match &err {
            ScenarioError::OutOfRange { key, .. } => key.clone(),
            ScenarioError::Parse { key, .. } => key.clone().unwrap_or_default(),
            other => panic!("{other:?}"),
        };
        prop_assert_eq!(key, "simulation.plant_substeps");
    }
}

#[path = "fuzz_wire.rs"]
mod wire_messages;
