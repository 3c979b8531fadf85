//! Unit tests of `src/sensors.rs`.

use super::*;

fn scenario(noise: &str, seed: u64) -> Scenario {
    let text = include_str!("../../../scenarios/paper.toml").to_string()
            + &format!(
                "\n[sensors]\nmeasure = [\"force\", \"head_displacement\", \"head_acceleration\"]\nnoise = {noise}\nseed = {seed}\n"
            );
    Scenario::from_toml_str(&text, std::path::Path::new("paper.toml")).unwrap()
}

#[test]
fn noise_is_seeded_reproducible_and_of_the_declared_size() {
    let state = [0.02, 0.1, 0.035, 0.0];
    let a = Sensors::of(&scenario("[2.0, 1e-4, 0.0]", 7));
    let b = Sensors::of(&scenario("[2.0, 1e-4, 0.0]", 7));
    let c = Sensors::of(&scenario("[2.0, 1e-4, 0.0]", 8));
    let n = 20_000u64;
    let (mut sum, mut sq) = (0.0, 0.0);
    let mut differs = 0;
    for k in 0..n {
        let (ra, rb, rc) = (
            a.read(k, &state, 100.0),
            b.read(k, &state, 100.0),
            c.read(k, &state, 100.0),
        );
        assert_eq!(ra, rb, "same seed, same step: same readings");
        differs += usize::from(ra.as_slice()[0] != rc.as_slice()[0]);
        let e = ra.as_slice()[0] - 100.0;
        sum += e;
        sq += e * e;
        // The noise-free channel is exact.
        assert_eq!(ra.as_slice()[2], a.head_acceleration(&state, 100.0));
    }
    assert_eq!(
        differs as u64, n,
        "another seed gives other noise at every step"
    );
    let (mean, sd) = (
        sum / n as f64,
        (sq / n as f64 - (sum / n as f64).powi(2)).sqrt(),
    );
    // 20 000 samples: the mean within 4 standard errors, sigma within 3 %.
    assert!(mean.abs() < 4.0 * 2.0 / (n as f64).sqrt(), "mean {mean}");
    assert!((sd - 2.0).abs() < 0.06, "sd {sd}");
}

#[test]
fn head_acceleration_is_the_lumped_models_second_row() {
    let s = scenario("[0.0, 0.0, 0.0]", 0);
    let p = crate::Pantograph::from_config(&s.pantograph);
    let z = nalgebra::Vector4::new(0.02, -0.1, 0.035, 0.3);
    let k = 3000.0;
    let dz = p.derivative(&z, k, 50.0);
    let sensors = Sensors::of(&s);
    let a = sensors.head_acceleration(&[z[0], z[1], z[2], z[3]], k * z[0]);
    assert!(
        (a - dz[1]).abs() < 1e-9 * dz[1].abs().max(1.0),
        "{a} vs {}",
        dz[1]
    );
}
