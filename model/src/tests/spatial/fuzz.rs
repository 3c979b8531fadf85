//! Property tests of the map parsers on untrusted text: no panic, no hang, and either a map whose
//! stiffness is finite and positive everywhere or an error naming the file and the line or key.

use super::*;

use std::ops::Range;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, RngSeed};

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
            RngSeed::Fixed(0x6d61_705f_6675_7a7a)
        },
        ..from_env
    }
}

const LINE_TOML: &str = include_str!("../../../../scenarios/maps/line-20-spans.toml");

/// A file name that cannot be mistaken for any other text of a message.
const CSV_FILE: &str = "fuzz-dir/map-under-test.csv";
const TOML_FILE: &str = "fuzz-dir/map-under-test.toml";

/// A small closed dense map: 30 m of a cosine sampled every 0.5 m.
fn small_csv() -> String {
    let mut text = String::from("s,k\n");
    for i in 0..=60 {
        let s = 0.5 * i as f64;
        let k = 3600.0 + 1800.0 * (2.0 * std::f64::consts::PI * s / 30.0).cos();
        text.push_str(&format!("{s:.1},{k:.3}\n"));
    }
    text
}

fn parse(text: &str, format: MapFormat) -> Result<SpatialMap, MapError> {
    let file = match format {
        MapFormat::Csv => CSV_FILE,
        MapFormat::Toml => TOML_FILE,
    };
    SpatialMap::from_text(text, format, Path::new(file))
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
        2 => 0.0..100.0f64,
    ]
}

/// How a value is written: TOML spells NaN `nan`; Rust's CSV reader takes `NaN` and `inf`.
fn write_float(x: f64, format: MapFormat) -> String {
    match format {
        MapFormat::Toml if x.is_nan() => "nan".into(),
        _ => format!("{x:?}"),
    }
}

/// Byte ranges of the numeric literals of a map: CSV fields, TOML values outside comments.
fn numbers(text: &str, format: MapFormat) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for (n, line) in text.split_inclusive('\n').enumerate() {
        let bytes = line.as_bytes();
        let start = match format {
            MapFormat::Csv if n > 0 => Some(0),
            MapFormat::Toml if !line.trim_start().starts_with(['#', '[']) => {
                line.find('=').map(|e| e + 1)
            }
            _ => None,
        };
        if let Some(mut i) = start {
            while i < bytes.len() && bytes[i] != b'#' {
                if bytes[i].is_ascii_digit() || bytes[i] == b'-' || bytes[i] == b'+' {
                    let begin = i;
                    while i < bytes.len() && b"0123456789.eE+-_".contains(&bytes[i]) {
                        i += 1;
                    }
                    out.push(offset + begin..offset + i);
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
    /// A line inserted before a line: an unknown (or a known, repeated) `key = value` in TOML,
    /// a row of arbitrary fields in CSV.
    Insert(Index, String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let key = prop_oneof![
        "[a-z_][a-z0-9_]{0,11}",
        // Any character a TOML basic string allows.
        "[^\"\\\\\u{0}-\u{1f}\u{7f}]{1,8}".prop_map(|k| format!("\"{k}\"")),
        prop::sample::select(vec![
            "length",
            "k_mid",
            "dropper_count",
            "dropper_width",
            "droppers",
            "span",
        ])
        .prop_map(String::from),
    ];
    let value = prop_oneof![
        any_value().prop_map(|x| write_float(x, MapFormat::Toml)),
        any::<i64>().prop_map(|i| i.to_string()),
        (0i64..2000).prop_map(|i| i.to_string()),
        Just("[1.0, 2.0]".to_string()),
        Just("\"text\"".to_string()),
    ];
    let toml_line = (key, value).prop_map(|(k, v)| format!("{k} = {v}"));
    let csv_line = prop_oneof![
        (any_value(), any_value()).prop_map(|(s, k)| format!("{s:?},{k:?}")),
        (0.0..30.0f64, 1000.0..6000.0f64).prop_map(|(s, k)| format!("{s},{k}")),
        "[0-9.,eE+-]{0,12}",
        "\\PC{0,12}",
    ];
    prop_oneof![
        3 => (any::<Index>(), any_value()).prop_map(|(i, v)| Mutation::Replace(i, v)),
        1 => any::<Index>().prop_map(Mutation::Delete),
        1 => any::<Index>().prop_map(Mutation::Duplicate),
        1 => (any::<Index>(), toml_line).prop_map(|(i, l)| Mutation::Insert(i, l)),
        1 => (any::<Index>(), csv_line).prop_map(|(i, l)| Mutation::Insert(i, l)),
        1 => any::<Index>().prop_map(|i| Mutation::Insert(i, "[[span]]".into())),
    ]
}

fn apply(text: &str, m: &Mutation, format: MapFormat) -> String {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match m {
        Mutation::Replace(i, v) => {
            let spots = numbers(text, format);
            let r = spots[i.index(spots.len())].clone();
            format!(
                "{}{}{}",
                &text[..r.start],
                write_float(*v, format),
                &text[r.end..]
            )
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
            let mut out = lines.clone();
            out.insert(n, lines[n]);
            out.concat()
        }
        Mutation::Insert(i, line) => {
            let line = format!("{line}\n");
            let mut out = lines.clone();
            out.insert(i.index(lines.len() + 1), &line);
            out.concat()
        }
    }
}

/// The contract of a map error: the file, and the line or the key, are in its one-line message.
fn assert_names_file_and_place(err: &MapError, text: &str) {
    let shown = err.to_string();
    let fail = |why: &str| panic!("{why}: `{shown}` ({err:?})\n--- input:\n{text}");
    if !(shown.contains(CSV_FILE) || shown.contains(TOML_FILE)) {
        fail("no file name");
    }
    if shown.contains('\n') {
        fail("multi-line message");
    }
    let line = match err {
        MapError::CsvHeader { .. } => Some(1),
        MapError::CsvRow { line, .. }
        | MapError::CsvValue { line, .. }
        | MapError::CsvOrder { line, .. }
        | MapError::CsvGap { line, .. }
        | MapError::NotPeriodic { line, .. } => Some(*line),
        MapError::TomlParse { line, key, .. } => {
            match key {
                Some(k) if shown.contains(&format!("key `{k}`")) => {}
                _ => fail("no key"),
            }
            *line
        }
        MapError::TomlValue { line, key, .. } => {
            if !shown.contains(&format!("key `{key}`")) {
                fail("no key");
            }
            *line
        }
        _ => return fail("unexpected kind of error"),
    };
    match line {
        Some(l) if shown.contains(&format!(":{l}:")) => {}
        _ => fail("no line"),
    }
}

/// A parsed map: finite, positive stiffness everywhere, inside its own bounds.
fn assert_sound(map: &SpatialMap, positions: &[f64], text: &str) {
    let (lo, hi) = map.stiffness_bounds();
    assert!(
        lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi,
        "bounds ({lo}, {hi})\n{text}"
    );
    let period = map.period();
    assert!(
        period.is_finite() && period > 0.0,
        "period {period}\n{text}"
    );
    let tolerance = 1e-9 * hi;
    for &u in positions {
        // Half the positions relative to the map's own extent, half absolute.
        // Positions only: a NaN or infinite s is the caller's error, not the map's.
        for s in [map.start() + u * period, u]
            .into_iter()
            .filter(|s| s.is_finite())
        {
            let k = map.stiffness(s);
            assert!(k.is_finite() && k > 0.0, "k({s}) = {k}\n--- input:\n{text}");
            assert!(
                k >= lo - tolerance && k <= hi + tolerance,
                "k({s}) = {k} outside ({lo}, {hi})"
            );
        }
    }
}

fn positions() -> impl Strategy<Value = Vec<f64>> {
    let position = prop_oneof![
        -3.0..3.0f64,
        -1e6..1e6f64,
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        Just(0.0),
        Just(1.0),
    ];
    prop::collection::vec(position, 1..16)
}

fn csv_base() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => Just(small_csv()),
        1 => Just(include_str!("../../../../scenarios/maps/line-20-spans.csv").to_string()),
    ]
}

/// CSV- and TOML-looking lines, to get past the tokenizer.
fn mapish() -> impl Strategy<Value = String> {
    let fragment = prop_oneof![
        prop::sample::select(vec![
            "s,k",
            "[[span]]",
            "[span]",
            "length = 60.0",
            "k_support = 5400.0",
            "k_mid = 1900",
            "dropper_peak = 300.0",
            "dropper_width = 1.5",
            "droppers = [4.5, 30.0]",
            "dropper_count = 4",
            "0,3000",
            "0.5,3000",
            "1.0,3000",
            "x = { a = 1 }",
            "",
            "\u{feff}s,k",
            "# comment",
        ])
        .prop_map(String::from),
        "[a-z_]{1,10} = [-+0-9.eEnaif_]{1,10}",
        "[-0-9.eE]{1,6},[-0-9.eE]{1,6}",
        "\\PC{0,12}",
    ];
    prop::collection::vec(fragment, 0..30).prop_map(|lines| lines.join("\n"))
}

fn format() -> impl Strategy<Value = MapFormat> {
    prop_oneof![Just(MapFormat::Csv), Just(MapFormat::Toml)]
}

proptest! {
    #![proptest_config(config(512))]

    #[test]
    fn map_parsers_never_panic_on_arbitrary_text(
        text in prop_oneof![any::<String>(), mapish()],
        format in format(),
        at in positions(),
    ) {
        match parse(&text, format) {
            Ok(map) => assert_sound(&map, &at, &text),
            Err(e) => {
                let shown = e.to_string();
                prop_assert!(shown.contains(CSV_FILE) || shown.contains(TOML_FILE), "{shown}");
            }
        }
    }

    #[test]
    fn mutated_structural_maps_are_sound_or_name_file_and_place(
        mutations in prop::collection::vec(mutation(), 1..3),
        at in positions(),
    ) {
        let text = mutations.iter().fold(LINE_TOML.to_string(), |t, m| apply(&t, m, MapFormat::Toml));
        match parse(&text, MapFormat::Toml) {
            Ok(map) => assert_sound(&map, &at, &text),
            Err(e) => assert_names_file_and_place(&e, &text),
        }
    }
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn mutated_dense_maps_are_sound_or_name_file_and_place(
        base in csv_base(),
        mutations in prop::collection::vec(mutation(), 1..3),
        at in positions(),
    ) {
        let text = mutations.iter().fold(base, |t, m| apply(&t, m, MapFormat::Csv));
        match parse(&text, MapFormat::Csv) {
            Ok(map) => assert_sound(&map, &at, &text),
            Err(e) => assert_names_file_and_place(&e, &text),
        }
    }
}

/// Regression cases kept from the properties above.
mod regressions {
    use super::*;

    /// LINE_TOML with its first `dropper_width` replaced.
    fn with_first_width(width: &str) -> String {
        LINE_TOML.replacen(
            "dropper_width = 1.28",
            &format!("dropper_width = {width}"),
            1,
        )
    }

    /// A dropper bump far narrower than its span made the bounds grid length/width points
    /// long: 1e-300 overflowed the Vec capacity (panic), 1e-6 asked for gigabytes.
    #[test]
    fn a_vanishing_dropper_width_is_refused_by_key() {
        for width in ["1e-300", "1e-6"] {
            let err = parse(&with_first_width(width), MapFormat::Toml).unwrap_err();
            assert_names_file_and_place(&err, width);
            assert!(err.to_string().contains("span[0].dropper_width"), "{err}");
        }
    }

    /// Two spans of 1e308 m summed to an infinite period, and k(s) was NaN before s = 0.
    #[test]
    fn a_line_longer_than_f64_is_refused_by_key() {
        let span = "[[span]]\nlength = 1e308\nk_support = 5000.0\nk_mid = 2000.0\n";
        let text = format!("{span}{span}");
        let err = parse(&text, MapFormat::Toml).unwrap_err();
        assert_names_file_and_place(&err, &text);
        assert!(err.to_string().contains("key `span[1].length`"), "{err}");
        // One such span is fine: the line is long, not infinite.
        assert_sound(
            &parse(span, MapFormat::Toml).unwrap(),
            &[-1.0, 0.5, 1e300],
            span,
        );
    }

    /// Found by review alongside the width: a long explicit `droppers` list (dropper_count was
    /// already capped) made the bounds search quadratic in its length.
    #[test]
    fn a_dropper_list_longer_than_the_cap_is_refused_by_key() {
        let positions: Vec<String> = (1..=1001).map(|i| format!("{}", i as f64 * 0.05)).collect();
        let text = format!(
            "[[span]]\nlength = 60.0\nk_support = 5000.0\nk_mid = 2000.0\ndropper_peak = 100.0\n\
             dropper_width = 0.06\ndroppers = [{}]\n",
            positions.join(", ")
        );
        let err = parse(&text, MapFormat::Toml).unwrap_err();
        assert_names_file_and_place(&err, &text);
        assert!(err.to_string().contains("key `span[0].droppers`"), "{err}");
    }

    /// Found by `mutated_structural_maps_are_sound_or_name_file_and_place` (a k_support of
    /// 2.33e243): `a + (b − a)·t` cancelled to 0 at the next support, so the bounds had k = 0.
    #[test]
    fn a_huge_support_stiffness_keeps_k_positive_at_the_next_support() {
        let text = LINE_TOML.replacen("k_support = 5064.0", "k_support = 1e243", 1);
        let map = parse(&text, MapFormat::Toml).unwrap();
        assert_sound(&map, &[0.0, 0.5], &text);
        // Just before span 1's support (s = 59.02 m) k was exactly 0.
        assert!(map.stiffness(59.02 - 1e-9) > 0.0);
    }
}
