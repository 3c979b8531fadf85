//! Dense CSV maps: the PCHIP interpolant, its periodic repetition, bounds and input errors.

use super::*;

/// A closed map with sharp features: a plateau, a spike, steep ramps, uneven spacing.
fn rough() -> DenseMap {
    dense(
        "s,k\n0,3000\n0.5,3000\n1.0,5200\n1.3,1900\n2.2,2000\n2.9,4800\n3.0,4800\n3.8,2500\n\
         4.5,3000\n",
    )
}

#[test]
fn interpolant_passes_through_every_sample() {
    let map = rough();
    for (s, k) in map.samples() {
        assert!((map.stiffness(s) - k).abs() <= 1e-12 * k, "at s = {s}");
    }
}

#[test]
fn interpolant_does_not_overshoot_and_is_c1() {
    let map = rough();
    let samples: Vec<(f64, f64)> = map.samples().collect();
    for w in samples.windows(2) {
        let ((s0, k0), (s1, k1)) = (w[0], w[1]);
        let (lo, hi) = (k0.min(k1), k0.max(k1));
        for i in 0..=1000 {
            let k = map.stiffness(s0 + (s1 - s0) * i as f64 / 1000.0);
            assert!(k >= lo - 1e-9 && k <= hi + 1e-9, "{k} outside [{lo}, {hi}]");
        }
        // The slope at the knot s1 is the same from both sides (C¹): difference quotients
        // agree to O(eps·k'').
        let jump = slope_jump(|s| map.stiffness(s), s1, 1e-7);
        assert!(jump < 0.2, "slope jump {jump} at s = {s1}");
    }
    // A plateau stays flat: the interpolant is monotone between samples.
    assert_eq!(map.stiffness(0.25), 3000.0);
    assert_eq!(map.stiffness(2.95), 4800.0);
}

#[test]
fn map_repeats_with_its_period_and_stays_c1_across_the_seam() {
    let map = rough();
    assert_eq!(map.period(), 4.5);
    for s in [0.1, 0.77, 1.25, 2.5, 3.33, 4.4] {
        for n in [-3.0, -1.0, 1.0, 2.0, 100.0] {
            let repeated = map.stiffness(s + n * 4.5);
            assert!(
                (repeated - map.stiffness(s)).abs() <= 1e-6,
                "s = {s}, n = {n}"
            );
        }
    }
    let jump = slope_jump(|s| map.stiffness(s), 4.5, 1e-7);
    assert!(jump < 0.2, "slope jump {jump} at the seam");
    // The slope function agrees with difference quotients.
    for s in [0.7, 1.1, 2.5, 4.2] {
        let numeric = (map.stiffness(s + 1e-6) - map.stiffness(s - 1e-6)) / 2e-6;
        assert!((map.stiffness_slope(s) - numeric).abs() < 1e-3 * numeric.abs().max(1.0));
    }
}

#[test]
fn a_map_may_start_anywhere() {
    let map = dense("s,k\n100,4000\n100.5,2000\n101,4000\n");
    assert_eq!(map.start(), 100.0);
    assert_eq!(map.period(), 1.0);
    assert_eq!(map.stiffness(100.5), 2000.0);
    assert_eq!(map.stiffness(0.5), 2000.0);
    assert_eq!(map.stiffness(-0.5), 2000.0);
}

#[test]
fn bounds_are_the_extreme_samples_and_exact_over_a_route() {
    let map = rough();
    assert_eq!(map.bounds(), (1900.0, 5200.0));
    // Brute force over routes, some wrapping around the seam or reversed.
    for &(a, b) in &[
        (0.2, 0.9),
        (1.1, 2.5),
        (3.9, 5.0),
        (2.0, 2.1),
        (8.0, 7.1),
        (0.0, 20.0),
    ] {
        let (lo, hi) = map.bounds_over(a, b);
        let (mut brute_lo, mut brute_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..=20_000 {
            let k = map.stiffness(a + (b - a) * i as f64 / 20_000.0);
            brute_lo = brute_lo.min(k);
            brute_hi = brute_hi.max(k);
        }
        assert!(
            lo <= brute_lo + 1e-9 && hi >= brute_hi - 1e-9,
            "route [{a}, {b}]"
        );
        assert!(
            brute_lo - lo < 1e-3 && hi - brute_hi < 1e-3,
            "route [{a}, {b}]"
        );
    }
}

#[test]
fn two_closed_samples_are_a_constant_map() {
    let map = dense("s,k\n0,3000\n1,3000\n");
    assert_eq!(map.stiffness(0.3), 3000.0);
    assert_eq!(map.stiffness(-7.3), 3000.0);
}

#[test]
fn bad_csv_names_the_line_and_the_rule() {
    let line_of = |e: &MapError| match e {
        MapError::CsvRow { line, .. }
        | MapError::CsvValue { line, .. }
        | MapError::CsvOrder { line, .. }
        | MapError::CsvGap { line, .. }
        | MapError::NotPeriodic { line, .. } => Some(*line),
        MapError::CsvHeader { .. } => Some(1),
        _ => None,
    };
    let cases: [(&str, usize, &str); 13] = [
        ("t,k\n0,1\n", 1, "header must be `s,k`"),
        ("", 1, "header must be `s,k`"),
        (
            "s,k\n0,3000\n0.5,2000\n0.4,2500\n1,3000\n",
            4,
            "must be greater than",
        ),
        (
            "s,k\n0,3000\n0.5,2000\n0.5,2500\n1,3000\n",
            4,
            "must be greater than",
        ),
        (
            "s,k\n0,3000\n0.5,0\n1,3000\n",
            3,
            "k = 0: allowed is a finite number > 0",
        ),
        ("s,k\n0,3000\n0.5,-20\n1,3000\n", 3, "k = -20"),
        ("s,k\n0,3000\n0.5,NaN\n1,3000\n", 3, "k = NaN"),
        ("s,k\n0,3000\ninf,2000\n", 3, "s = inf"),
        ("s,k\n0,3000\n0.5,2000\n2.5,2500\n3,3000\n", 4, "gap"),
        ("s,k\n0,3000\n0.5,\n1,3000\n", 3, "missing value for k"),
        ("s,k\n0,3000\n0.5,2000,7\n", 3, "expected two values"),
        ("s,k\n0,3000\n0.5,abc\n", 3, "k = \"abc\""),
        (
            "s,k\n0,3000\n0.5,2000\n1,3100\n",
            4,
            "must equal the first k",
        ),
    ];
    for (text, line, needle) in cases {
        let e = csv_error(text);
        let message = e.to_string();
        assert_eq!(line_of(&e), Some(line), "{text:?}: {message}");
        assert!(message.contains(needle), "{text:?}: {message}");
        assert!(
            message.starts_with(&format!("map.csv:{line}:")),
            "{message}"
        );
        assert!(!message.contains('\n'), "{message}");
    }
    match csv_error("s,k\n0,3000\n") {
        MapError::TooFewSamples {
            found: 1, min: 2, ..
        } => {}
        other => panic!("{other:?}"),
    }
    match csv_error("s,k\n0,3000\n0.5,2000\n2.5,2500\n") {
        MapError::CsvGap {
            line: 4,
            max_spacing,
            ..
        } => assert_eq!(max_spacing, dense::MAX_SAMPLE_SPACING),
        other => panic!("{other:?}"),
    }
}

#[test]
fn blank_lines_and_spaces_are_accepted() {
    let map = dense("s, k\r\n0, 3000\r\n\r\n0.5 ,2000\n1,3000\n\n");
    assert_eq!(map.stiffness(0.5), 2000.0);
}
