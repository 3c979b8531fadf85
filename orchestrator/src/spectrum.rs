//! σ of a signal split into frequency bands by its discrete Fourier transform: the bands'
//! squares add up to the whole σ² (Parseval), unlike the σ of filtered copies, whose skirts
//! overlap. Used by `orchestrator compare` on the evaluation window (≈ 1 500 samples: a direct
//! transform over the bins is a few milliseconds).

use nalgebra::Complex;

/// Population σ of `y` (sampled at `fs`, Hz) in each band `[lo, hi)` of `bands` (Hz); a band
/// reaching past the Nyquist frequency takes the bins up to it.
pub fn band_std(y: &[f64], fs: f64, bands: &[(f64, f64)]) -> Vec<f64> {
    let n = y.len();
    if n < 2 {
        return vec![0.0; bands.len()];
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    // The n-th roots of unity, e^{-2πi m/n}: bin k at sample j uses root (k·j mod n).
    let roots: Vec<Complex<f64>> = (0..n)
        .map(|m| Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * m as f64 / n as f64))
        .collect();
    let mut power = vec![0.0; bands.len()];
    for k in 1..=n / 2 {
        let f = k as f64 * fs / n as f64;
        let Some(b) = bands.iter().position(|(lo, hi)| f >= *lo && f < *hi) else {
            continue;
        };
        let x: Complex<f64> = y
            .iter()
            .enumerate()
            .map(|(j, v)| roots[(k * j) % n] * (v - mean))
            .sum();
        // Bins k and n − k together, but the Nyquist bin is its own mirror.
        let weight = if 2 * k == n { 1.0 } else { 2.0 };
        power[b] += weight * x.norm_sqr() / (n * n) as f64;
    }
    power.into_iter().map(f64::sqrt).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn std_of(v: &[f64]) -> f64 {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
    }

    #[test]
    fn the_bands_add_up_to_the_whole_variance() {
        // A deterministic broadband signal (a chirp and a step), odd and even lengths.
        for n in [1441, 1730] {
            let y: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 / 1000.0;
                    (2.0 * std::f64::consts::PI * (3.0 + 40.0 * t) * t).sin() * 20.0
                        + if i > n / 3 { 7.0 } else { 0.0 }
                })
                .collect();
            let bands = [
                (0.0, 2.0),
                (2.0, 5.0),
                (5.0, 12.0),
                (12.0, 20.0),
                (20.0, 1e9),
            ];
            let split = band_std(&y, 1000.0, &bands);
            let total: f64 = split.iter().map(|s| s * s).sum();
            assert!(
                (total.sqrt() - std_of(&y)).abs() < 1e-9 * std_of(&y),
                "{n}: {split:?}"
            );
        }
    }

    #[test]
    fn a_sine_lands_in_its_band_with_its_rms() {
        // 15 Hz over a whole number of periods: one bin, amplitude/√2.
        let y: Vec<f64> = (0..1200)
            .map(|i| 100.0 + 30.0 * (2.0 * std::f64::consts::PI * 15.0 * i as f64 / 1000.0).sin())
            .collect();
        let split = band_std(&y, 1000.0, &[(0.0, 12.0), (12.0, 20.0), (20.0, 500.0)]);
        assert!(split[0] < 1e-9 && split[2] < 1e-9, "{split:?}");
        assert!((split[1] - 30.0 / 2f64.sqrt()).abs() < 1e-9, "{split:?}");
    }
}
