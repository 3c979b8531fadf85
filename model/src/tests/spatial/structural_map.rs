//! Structural TOML maps: the parametric form, its smoothness, bounds and input errors.

use super::*;

const TWO_SPANS: &str = r#"
[[span]]
length = 60.0
k_support = 5400.0
k_mid = 1900.0
dropper_peak = 300.0
dropper_width = 1.5
droppers = [4.5, 30.0, 55.5]

[[span]]
length = 50
k_support = 4800
k_mid = 2100
dropper_count = 4
dropper_peak = 200
dropper_width = 2
"#;

#[test]
fn form_hits_its_parameters_at_supports_mid_span_and_droppers() {
    let map = structural(TWO_SPANS);
    assert_eq!(map.period(), 110.0);
    assert_eq!(map.supports(), &[0.0, 60.0, 110.0]);
    assert!((map.stiffness(0.0) - 5400.0).abs() < 1e-9);
    assert!((map.stiffness(60.0) - 4800.0).abs() < 1e-9);
    // The last span ends at the first span's support: the line repeats.
    assert!((map.stiffness(110.0) - 5400.0).abs() < 1e-9);
    assert!((map.stiffness(-50.0) - map.stiffness(60.0)).abs() < 1e-9);
    // Mid-span of span 0 is k_mid plus the full dropper peak there.
    assert!((map.stiffness(30.0) - (1900.0 + 300.0)).abs() < 1e-9);
    // Just outside a bump only the softening is left; at its centre the peak is added.
    let span0 = &map.specs()[0];
    assert_eq!(span0.droppers, vec![4.5, 30.0, 55.5]);
    // dropper_count = 4 spaces them at L·i/(n + 1).
    assert_eq!(map.specs()[1].droppers, vec![10.0, 20.0, 30.0, 40.0]);
    let bump = map.stiffness(70.0) - map.stiffness(71.0 + 1e-9);
    assert!(bump > 150.0, "bump {bump}");
}

#[test]
fn form_is_c1_at_supports_bump_ends_and_the_seam() {
    let map = structural(TWO_SPANS);
    let k = |s: f64| map.stiffness(s);
    let points = [
        0.0,
        60.0,
        110.0,
        3.75,
        5.25,
        29.25,
        30.75,
        9.0 + 60.0,
        11.0 + 60.0,
    ];
    for s in points {
        let jump = slope_jump(k, s, 1e-6);
        assert!(jump < 0.05, "slope jump {jump} N/m² at s = {s}");
    }
    // For contrast, a kink of the size the check must catch would show: the bump slope
    // reaches π·A/W ≈ 628 N/m² inside it.
    let inside = (k(30.4) - k(30.3)) / 0.1;
    assert!(inside.abs() > 100.0, "{inside}");
}

#[test]
fn stiffness_stays_positive_and_above_its_lowest_parameter() {
    let map = structural(TWO_SPANS);
    let (lo, hi) = map.bounds();
    assert!(lo >= 1900.0 - 1e-9, "{lo}");
    assert!(hi >= 5400.0, "{hi}");
}

#[test]
fn bounds_match_a_fine_brute_force_sampling() {
    let map = structural(TWO_SPANS);
    let brute = |a: f64, b: f64| {
        let n = ((b - a).abs() / 1e-3).ceil() as usize;
        (0..=n).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
            let k = map.stiffness(a + (b - a) * i as f64 / n as f64);
            (lo.min(k), hi.max(k))
        })
    };
    for &(a, b) in &[
        (0.0, 110.0),
        (20.0, 40.0),
        (100.0, 125.0),
        (59.0, 61.0),
        (7.0, 8.0),
    ] {
        let (lo, hi) = map.bounds_over(a, b);
        let (brute_lo, brute_hi) = brute(a, b);
        // Never narrower than what is attained, and within 1e-6 N/m of it (1 mm brute grid).
        assert!(lo <= brute_lo + 1e-9 && hi >= brute_hi - 1e-9, "[{a}, {b}]");
        assert!(brute_lo - lo < 1e-3 && hi - brute_hi < 1e-3, "[{a}, {b}]");
    }
    assert_eq!(map.bounds_over(-1000.0, 1000.0), map.bounds());
}

fn toml_line_key(e: &MapError) -> (Option<usize>, Option<String>) {
    match e {
        MapError::TomlParse { line, key, .. } => (*line, key.clone()),
        MapError::TomlValue { line, key, .. } => (*line, Some(key.clone())),
        other => panic!("not a TOML error: {other:?}"),
    }
}

#[test]
fn bad_toml_names_the_line_and_the_key() {
    let cases: [(&str, &str, Option<usize>, &str, &str); 9] = [
        (
            "k_mid = 1900.0",
            "k_midd = 1900.0",
            Some(5),
            "span[0].k_midd",
            "unknown field",
        ),
        (
            "k_mid = 2100",
            "k_mid = -2100",
            Some(13),
            "span[1].k_mid",
            "allowed is a finite number > 0",
        ),
        (
            "k_mid = 2100",
            "k_mid = nan",
            Some(13),
            "span[1].k_mid",
            "= NaN",
        ),
        (
            "length = 50\n",
            "length = 0\n",
            Some(11),
            "span[1].length",
            "allowed is a finite number > 0",
        ),
        (
            "[4.5, 30.0, 55.5]",
            "[0.5, 30.0, 55.5]",
            Some(8),
            "span[0].droppers[0]",
            "in [0.75, 59.25]",
        ),
        (
            "[4.5, 30.0, 55.5]",
            "[4.5, 3.0, 55.5]",
            Some(8),
            "span[0].droppers[1]",
            "greater than droppers[0]",
        ),
        (
            "dropper_count = 4",
            "dropper_count = 60",
            Some(14),
            "span[1].dropper_count",
            "0..=49",
        ),
        (
            "dropper_width = 1.5",
            "dropper_width = 70",
            Some(7),
            "span[0].dropper_width",
            "[0.06, 60]",
        ),
        (
            "k_support = 4800",
            "k_support = \"soft\"",
            Some(12),
            "span[1].k_support",
            "invalid type",
        ),
    ];
    for (old, new, line, key, needle) in cases {
        assert!(TWO_SPANS.contains(old), "fixture lacks {old}");
        let e = toml_error(&TWO_SPANS.replacen(old, new, 1));
        let message = e.to_string();
        assert_eq!(
            toml_line_key(&e),
            (line, Some(key.to_string())),
            "{new}: {message}"
        );
        assert!(message.contains(needle), "{new}: {message}");
        assert!(message.starts_with("map.toml:"), "{message}");
        assert!(!message.contains('\n'), "{message}");
    }
}

#[test]
fn dropper_keys_are_checked_together() {
    let both = TWO_SPANS.replacen(
        "dropper_count = 4",
        "dropper_count = 4\ndroppers = [5.0]",
        1,
    );
    let e = toml_error(&both);
    assert_eq!(
        toml_line_key(&e).1.as_deref(),
        Some("span[1].dropper_count")
    );
    assert!(e
        .to_string()
        .contains("either `droppers` or `dropper_count`"));

    let no_width = TWO_SPANS.replacen("dropper_width = 1.5\n", "", 1);
    let e = toml_error(&no_width);
    assert_eq!(
        toml_line_key(&e).1.as_deref(),
        Some("span[0].dropper_width")
    );
    assert!(
        e.to_string().contains("missing field `dropper_width`"),
        "{e}"
    );

    // Without droppers the dropper keys may be left out.
    let plain = structural("[[span]]\nlength = 65\nk_support = 5400\nk_mid = 1800\n");
    assert!((plain.stiffness(32.5) - 1800.0).abs() < 1e-9);
}

#[test]
fn a_map_needs_spans() {
    match toml_error("") {
        MapError::TomlParse { message, .. } => assert!(message.contains("missing field `span`")),
        other => panic!("{other:?}"),
    }
    match toml_error("span = []") {
        MapError::TomlValue { key, .. } => assert_eq!(key, "span"),
        other => panic!("{other:?}"),
    }
    let e = toml_error("name = \"x\"\n[[span]]\nlength = 65\nk_support = 5400\nk_mid = 1800\n");
    assert!(e.to_string().contains("unknown field `name`"), "{e}");
}
