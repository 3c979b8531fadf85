//! `plant map generate`: reproducibility, read-back, the shipped maps.

use super::*;
use generate::{dense_csv, generate_map, structural_toml, GenerateOptions, LengthRange};

fn options(spans: usize, seed: u64) -> GenerateOptions {
    GenerateOptions {
        spans,
        span_length: LengthRange {
            min: 55.0,
            max: 65.0,
        },
        droppers: 9,
        seed,
        csv_step: 0.1,
    }
}

/// The options the shipped `scenarios/maps/line-20-spans.*` were written with.
fn shipped() -> GenerateOptions {
    options(20, 1)
}

fn toml_of(o: &GenerateOptions) -> String {
    structural_toml(&generate_map(o).unwrap(), &o.command_line())
}

fn csv_of(o: &GenerateOptions) -> String {
    dense_csv(
        &SpatialMap::Structural(generate_map(o).unwrap()),
        o.csv_step,
    )
}

#[test]
fn same_seed_same_bytes_other_seed_other_map() {
    assert_eq!(toml_of(&options(5, 42)), toml_of(&options(5, 42)));
    assert_eq!(csv_of(&options(5, 42)), csv_of(&options(5, 42)));
    assert_ne!(toml_of(&options(5, 42)), toml_of(&options(5, 43)));
    // The first spans do not depend on how many follow.
    let (short, long) = (toml_of(&options(2, 42)), toml_of(&options(5, 42)));
    let body = |t: &str| {
        t.split_once("[[span]]")
            .map(|(_, b)| b.to_string())
            .unwrap()
    };
    assert!(body(&long).starts_with(&body(&short)));
}

#[test]
fn generated_spans_respect_the_options() {
    let map = generate_map(&options(50, 7)).unwrap();
    for spec in map.specs() {
        assert!((55.0..=65.0).contains(&spec.length), "{}", spec.length);
        assert_eq!(spec.droppers.len(), 9);
        assert!(spec.k_support > spec.k_mid);
    }
    let (lo, hi) = map.bounds();
    assert!(lo >= 1700.0 && hi <= 5800.0 + 400.0, "{lo} {hi}");
}

#[test]
fn generated_toml_reads_back_as_the_generated_map() {
    let o = options(8, 3);
    let map = generate_map(&o).unwrap();
    let read = structural(&structural_toml(&map, &o.command_line()));
    assert_eq!(read.specs(), map.specs());
    assert_eq!(read, map);
}

#[test]
fn generated_csv_follows_the_structural_map() {
    let o = shipped();
    let exact = SpatialMap::Structural(generate_map(&o).unwrap());
    let sampled = SpatialMap::Dense(dense(&csv_of(&o)));
    assert!((sampled.period() - exact.period()).abs() < 1e-9);
    let n = 200_000;
    let mut worst = 0.0f64;
    for i in 0..=n {
        let s = exact.period() * i as f64 / n as f64;
        worst = worst.max((sampled.stiffness(s) - exact.stiffness(s)).abs());
    }
    // Samples every 0.1 m across bumps 1-2 m wide (curvature up to ~8000 N/m³ at their peaks):
    // the interpolation error is a few N/m there, under 0.5 % of k.
    assert!(worst < 10.0, "max |k_csv − k_toml| = {worst} N/m");
    eprintln!("dense CSV vs structural map: max |Δk| = {worst:.4} N/m");
    let (lo, hi) = (exact.stiffness_bounds(), sampled.stiffness_bounds());
    assert!(
        (lo.0 - hi.0).abs() < 10.0 && (lo.1 - hi.1).abs() < 10.0,
        "{lo:?} {hi:?}"
    );
}

#[test]
fn shipped_maps_are_the_generator_output() {
    let o = shipped();
    assert_eq!(
        include_str!("../../../../scenarios/maps/line-20-spans.toml"),
        toml_of(&o),
        "regenerate with `{} scenarios/maps/line-20-spans.toml`",
        o.command_line()
    );
    assert!(
        include_str!("../../../../scenarios/maps/line-20-spans.csv") == csv_of(&o),
        "regenerate with `{} scenarios/maps/line-20-spans.csv`",
        o.command_line()
    );
}

#[test]
fn shipped_maps_load_from_their_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/maps");
    let toml = SpatialMap::from_file(&root.join("line-20-spans.toml")).unwrap();
    let csv = SpatialMap::from_file(&root.join("line-20-spans.csv")).unwrap();
    assert!(matches!(toml, SpatialMap::Structural(_)));
    assert!(matches!(csv, SpatialMap::Dense(_)));
    assert!((toml.period() - csv.period()).abs() < 1e-9);
}

#[test]
fn from_file_needs_a_known_extension_and_a_readable_file() {
    let e = SpatialMap::from_file(Path::new("map.json")).unwrap_err();
    assert!(matches!(e, MapError::UnknownFormat { .. }), "{e}");
    let e = SpatialMap::from_file(Path::new("/nonexistent/map.csv")).unwrap_err();
    assert!(matches!(e, MapError::Read { .. }), "{e}");
    assert!(e
        .to_string()
        .starts_with("/nonexistent/map.csv: cannot read map: "));
}

#[test]
fn options_that_cannot_make_a_map_are_rejected() {
    let mut o = options(3, 1);
    o.spans = 0;
    assert!(generate_map(&o)
        .unwrap_err()
        .to_string()
        .starts_with("--spans 0:"));
    let mut o = options(3, 1);
    o.span_length = LengthRange {
        min: 65.0,
        max: 55.0,
    };
    assert!(generate_map(&o)
        .unwrap_err()
        .to_string()
        .starts_with("--span-length 65..55:"));
    let mut o = options(3, 1);
    o.droppers = 40;
    assert!(generate_map(&o)
        .unwrap_err()
        .to_string()
        .starts_with("--droppers 40:"));
    let mut o = options(3, 1);
    o.csv_step = 2.0;
    assert!(generate_map(&o)
        .unwrap_err()
        .to_string()
        .starts_with("--step 2:"));
    for n in [0, 1, 2] {
        let mut o = options(3, 1);
        o.droppers = n;
        assert_eq!(generate_map(&o).unwrap().specs()[0].droppers.len(), n);
    }
}

#[test]
fn length_range_parses_a_range_or_one_length() {
    assert_eq!(
        "55..65".parse::<LengthRange>(),
        Ok(LengthRange {
            min: 55.0,
            max: 65.0
        })
    );
    assert_eq!(
        "60".parse::<LengthRange>(),
        Ok(LengthRange {
            min: 60.0,
            max: 60.0
        })
    );
    assert!("55..".parse::<LengthRange>().is_err());
    assert!("long".parse::<LengthRange>().is_err());
    assert_eq!(
        LengthRange {
            min: 55.0,
            max: 65.0
        }
        .to_string(),
        "55..65"
    );
}
