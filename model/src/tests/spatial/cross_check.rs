//! A spatial map that is exactly one cosine per span reproduces the two-stiffness catenary.

use super::*;
use crate::catenary::TwoStiffness;
use crate::Plant;
use protocol::{CoSimulation, Scenario};
use std::f64::consts::PI;

const PAPER: TwoStiffness = TwoStiffness {
    k0: 3600.0,
    v: 0.5,
    span: 65.0,
};

fn cosine_map(spans: usize) -> SpatialMap {
    let specs = cosine_spans(spans, PAPER.span, PAPER.k0, PAPER.v);
    SpatialMap::Structural(StructuralMap::new(&specs).unwrap())
}

/// Max |k_map − k_paper| / k_paper over s in [a, b] at n points.
fn max_relative_error(map: &SpatialMap, a: f64, b: f64, n: usize) -> f64 {
    (0..=n)
        .map(|i| {
            let s = a + (b - a) * i as f64 / n as f64;
            let paper = PAPER.stiffness(s);
            (map.stiffness(s) - paper).abs() / paper
        })
        .fold(0.0, f64::max)
}

#[test]
fn structural_single_cosine_per_span_reproduces_two_stiffness_to_round_off() {
    let map = cosine_map(20);
    // Over the line, its periodic repetition (up to 12 km) and before s = 0.
    let error = max_relative_error(&map, -500.0, 12_000.0, 400_000);
    assert!(error <= 1e-12, "max relative error {error:e}");
    eprintln!("structural cosine cross-check: max relative error {error:e}");
    let (lo, hi) = map.stiffness_bounds();
    assert!(
        (lo - 1800.0).abs() <= 1e-9 && (hi - 5400.0).abs() <= 1e-9,
        "{lo} {hi}"
    );
    let (lo, hi) = map.stiffness_bounds_over(10.0, 20.0);
    let (paper_lo, paper_hi) = (PAPER.stiffness(20.0), PAPER.stiffness(10.0));
    assert!((lo - paper_lo).abs() <= 1e-9 && (hi - paper_hi).abs() <= 1e-9);
}

#[test]
fn dense_samples_of_one_cosine_per_span_reproduce_two_stiffness() {
    // Two spans sampled every 0.1 m at full precision, read through the CSV path.
    let step = 0.1;
    let n = (2.0 * PAPER.span / step).round() as usize;
    let mut text = String::from("s,k\n");
    for i in 0..=n {
        let s = i as f64 * step;
        text.push_str(&format!("{s},{}\n", PAPER.stiffness(s)));
    }
    let map = SpatialMap::Dense(dense(&text));
    let error = max_relative_error(&map, -100.0, 1000.0, 200_000);
    // PCHIP's harmonic-mean slopes are O(h²) accurate, so its error is O(h³); measured 3.5e-6
    // of k (about 0.01 N/m) at h = 0.1 m.
    assert!(error <= 5e-6, "max relative error {error:e}");
    eprintln!("dense cosine cross-check: max relative error {error:e}");
    let (lo, hi) = map.stiffness_bounds();
    assert_eq!((lo, hi), (1800.0, 5400.0));
}

#[test]
fn plant_under_a_cosine_map_reproduces_the_paper_plant() {
    let scenario = Scenario::from_toml_str(
        include_str!("../../../../scenarios/paper.toml"),
        Path::new("paper.toml"),
    )
    .unwrap();
    let mut paper = Plant::new(&scenario).unwrap();
    let mut spatial = Plant::with_catenary(&scenario, Box::new(cosine_map(20))).unwrap();
    paper.initialize().unwrap();
    spatial.initialize().unwrap();
    let (mut worst_force, mut worst_state) = (0.0f64, 0.0f64);
    for k in 0..scenario.steps() {
        // A force with content at several frequencies, so the state moves in every component.
        let t = k as f64 * scenario.simulation.step;
        let u = 100.0 + 30.0 * (2.0 * PI * 3.0 * t).sin() + 10.0 * (2.0 * PI * 17.0 * t).cos();
        paper.set_inputs(&u);
        spatial.set_inputs(&u);
        paper.do_step(k).unwrap();
        spatial.do_step(k).unwrap();
        let (a, b) = (paper.outputs(), spatial.outputs());
        worst_force = worst_force.max((a.force - b.force).abs() / a.force.abs().max(1.0));
        for (x, y) in a.state.iter().zip(b.state.iter()) {
            worst_state = worst_state.max((x - y).abs() / x.abs().max(1e-3));
        }
        assert_eq!(a.position, b.position);
    }
    assert!(worst_force <= 1e-9, "force {worst_force:e}");
    assert!(worst_state <= 1e-9, "state {worst_state:e}");
    eprintln!("plant cross-check: force {worst_force:e}, state {worst_state:e}");
}
