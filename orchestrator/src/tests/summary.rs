//! Unit tests of `src/summary.rs`.

use super::*;

fn sample(t: f64, y: f64) -> Sample {
    Sample {
        step: 0,
        t,
        s: 0.0,
        k: 0.0,
        y,
        u: 0.0,
        z: [0.0; 4],
        zhat: [0.0; 4],
        w: 0.0,
        readings: Default::default(),
        actuator_force: None,
    }
}

#[test]
fn statistics_of_a_known_series() {
    let s = protocol::Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap();
    let mut b = SummaryBuilder::new(&s);
    b.add(&sample(1.0, 1e6)); // before the window: ignored
    for (i, y) in [90.0, 110.0, 100.0, -10.0].iter().enumerate() {
        b.add(&sample(2.0 + i as f64 * 0.001, *y));
    }
    let r = b.finish();
    assert_eq!(r.samples, 4);
    assert!((r.mean - 72.5).abs() < 1e-12);
    let var = ((17.5f64).powi(2) + 37.5f64.powi(2) + 27.5f64.powi(2) + 82.5f64.powi(2)) / 4.0;
    assert!((r.std - var.sqrt()).abs() < 1e-12);
    assert_eq!((r.max, r.min), (110.0, -10.0));
    assert_eq!(r.contact_loss_percent, 25.0);
    // 3 s window at 0.78 s per span: 3 whole periods.
    assert_eq!(r.whole_periods, 3);
    assert_eq!(
        r.outside_design_bounds, 0,
        "no bounds given, nothing counted"
    );
}

#[test]
fn samples_outside_the_design_bounds_are_counted_over_the_whole_run() {
    let s = protocol::Scenario::from_toml_str(
        include_str!("../../../scenarios/paper.toml"),
        std::path::Path::new("paper.toml"),
    )
    .unwrap();
    let mut b = SummaryBuilder::new(&s).with_design_bounds(1800.0, 5400.0);
    for (t, k) in [(0.5, 1700.0), (1.0, 3000.0), (2.5, 5400.0), (3.0, 5400.5)] {
        b.add(&Sample {
            k,
            ..sample(t, 100.0)
        });
    }
    let r = b.finish();
    assert_eq!(r.outside_design_bounds, 2);
    assert_eq!(r.first_outside_t, Some(0.5));
    assert!(r
        .to_text()
        .contains("left the design's bounds at 2 samples"));
}
