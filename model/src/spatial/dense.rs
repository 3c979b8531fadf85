//! A densely sampled stiffness map: CSV `s,k`, interpolated by monotone piecewise-cubic Hermite
//! interpolation (PCHIP).
//!
//! # Interpolation
//!
//! Between samples k is the cubic Hermite polynomial through (s_i, k_i), (s_i+1, k_i+1) with the
//! slopes d_i of Fritsch & Carlson (1980) in the weighted-harmonic-mean form of Fritsch & Butland
//! (1984), the one MATLAB `pchip` and SciPy `PchipInterpolator` use:
//!
//! - d_i = 0 where the secant slopes δ_i−1, δ_i differ in sign or one is 0 (a local extremum of
//!   the data stays an extremum of k);
//! - else d_i = (w1 + w2) / (w1/δ_i−1 + w2/δ_i), w1 = 2h_i + h_i−1, w2 = h_i + 2h_i−1.
//!
//! Why: k is C¹ (the RK4 integrator's error constant depends on dk/ds being continuous; linear
//! interpolation would kink at every sample), and the interpolant is monotone on every interval,
//! so it never overshoots: k stays within the range of the samples, hence > 0, and the bounds of k
//! over any route are exact (the samples inside it and the two ends).
//!
//! # Beyond the samples
//!
//! The map repeats with period P = s_last − s_first: k(s) = k(s_first + (s − s_first) mod P),
//! before the first sample as after the last. For that to be continuous the last k must equal
//! the first (to a relative 1e-9; it is then set equal), and the end slopes are computed across
//! the seam (the slope at s_first and s_last uses the last and the first interval), so k is C¹
//! across it too.
//!
//! # Checks
//!
//! Header `s,k`; every row two finite numbers, k > 0; s strictly increasing (unsorted or repeated
//! s is an error); consecutive samples at most [`MAX_SAMPLE_SPACING`] apart (a larger step is
//! taken as missing rows: a dropper peak is 1–2 m wide, coarser sampling would lose it); at least
//! two samples. Blank lines are skipped.

use std::path::Path;

use super::error::MapError;

/// Largest allowed distance between consecutive samples, m.
pub const MAX_SAMPLE_SPACING: f64 = 1.0;

/// Relative tolerance on k_last = k_first for the periodic repetition.
const PERIODIC_TOLERANCE: f64 = 1e-9;

#[derive(Debug, Clone, PartialEq)]
pub struct DenseMap {
    s: Vec<f64>,
    k: Vec<f64>,
    /// dk/ds at each sample.
    slope: Vec<f64>,
    bounds: (f64, f64),
}

impl DenseMap {
    /// Parses CSV text; `path` names the file in errors.
    pub fn from_csv_str(text: &str, path: &Path) -> Result<DenseMap, MapError> {
        let mut lines = text.lines().enumerate();
        let header = lines.next().map_or("", |(_, l)| l);
        let header = header.trim_start_matches('\u{feff}').trim();
        if header.replace(' ', "") != "s,k" {
            return Err(MapError::CsvHeader {
                path: path.to_path_buf(),
                found: header.to_string(),
            });
        }
        let mut rows = Vec::new();
        for (index, line) in lines.filter(|(_, l)| !l.trim().is_empty()) {
            let line_number = index + 1;
            let row_error = |message: String| MapError::CsvRow {
                path: path.to_path_buf(),
                line: line_number,
                message,
            };
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let [s, k] = fields[..] else {
                return Err(row_error(format!(
                    "expected two values `s,k`, found {} field(s)",
                    fields.len()
                )));
            };
            let number = |name: &str, field: &str| {
                if field.is_empty() {
                    return Err(row_error(format!("missing value for {name}")));
                }
                field
                    .parse::<f64>()
                    .map_err(|e| row_error(format!("{name} = {field:?}: {e}")))
            };
            rows.push((line_number, number("s", s)?, number("k", k)?));
        }
        DenseMap::from_rows(&rows, path)
    }

    /// A map from samples (s, k) given in code; errors name `<samples>` and the 1-based index.
    pub fn from_samples(samples: &[(f64, f64)]) -> Result<DenseMap, MapError> {
        let rows: Vec<(usize, f64, f64)> = samples
            .iter()
            .enumerate()
            .map(|(i, &(s, k))| (i + 1, s, k))
            .collect();
        DenseMap::from_rows(&rows, Path::new("<samples>"))
    }

    /// Checks rows (line, s, k) and builds the interpolant.
    fn from_rows(rows: &[(usize, f64, f64)], path: &Path) -> Result<DenseMap, MapError> {
        let value_error =
            |line: usize, column: &'static str, value: f64, allowed: &str| MapError::CsvValue {
                path: path.to_path_buf(),
                line,
                column,
                value,
                allowed: allowed.to_string(),
            };
        let mut s = Vec::with_capacity(rows.len());
        let mut k = Vec::with_capacity(rows.len());
        for &(line, si, ki) in rows {
            if !si.is_finite() {
                return Err(value_error(line, "s", si, "a finite number (m)"));
            }
            if !(ki.is_finite() && ki > 0.0) {
                return Err(value_error(line, "k", ki, "a finite number > 0 (N/m)"));
            }
            if let Some(&previous) = s.last() {
                if si <= previous {
                    return Err(MapError::CsvOrder {
                        path: path.to_path_buf(),
                        line,
                        s: si,
                        previous,
                    });
                }
                if si - previous > MAX_SAMPLE_SPACING {
                    return Err(MapError::CsvGap {
                        path: path.to_path_buf(),
                        line,
                        s: si,
                        previous,
                        max_spacing: MAX_SAMPLE_SPACING,
                    });
                }
            }
            s.push(si);
            k.push(ki);
        }
        if rows.len() < 2 {
            return Err(MapError::TooFewSamples {
                path: path.to_path_buf(),
                found: rows.len(),
                min: 2,
            });
        }
        let (k_first, k_last) = (k[0], k[k.len() - 1]);
        if (k_last - k_first).abs() > PERIODIC_TOLERANCE * k_first {
            return Err(MapError::NotPeriodic {
                path: path.to_path_buf(),
                line: rows[rows.len() - 1].0,
                k_first,
                k_last,
            });
        }
        let last = k.len() - 1;
        k[last] = k_first;
        let slope = periodic_pchip_slopes(&s, &k);
        let lo = k.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = k.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(DenseMap {
            s,
            k,
            slope,
            bounds: (lo, hi),
        })
    }

    /// The samples (s_i, k_i) as checked (k_last set equal to k_first).
    pub fn samples(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.s.iter().copied().zip(self.k.iter().copied())
    }

    /// First sampled position, m.
    pub fn start(&self) -> f64 {
        self.s[0]
    }

    /// Period of the repetition, s_last − s_first, m.
    pub fn period(&self) -> f64 {
        self.s[self.s.len() - 1] - self.s[0]
    }

    /// s brought into [s_first, s_last] by the periodic repetition.
    fn wrap(&self, s: f64) -> f64 {
        let (first, last) = (self.s[0], self.s[self.s.len() - 1]);
        if (first..=last).contains(&s) {
            return s;
        }
        (first + (s - first).rem_euclid(self.period())).clamp(first, last)
    }

    /// Index i of the interval [s_i, s_i+1] that holds u (u already wrapped).
    fn interval(&self, u: f64) -> usize {
        self.s
            .partition_point(|&x| x <= u)
            .saturating_sub(1)
            .min(self.s.len() - 2)
    }

    /// k(s), N/m.
    pub fn stiffness(&self, s: f64) -> f64 {
        let u = self.wrap(s);
        let i = self.interval(u);
        let h = self.s[i + 1] - self.s[i];
        let t = (u - self.s[i]) / h;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        h00 * self.k[i]
            + h10 * h * self.slope[i]
            + h01 * self.k[i + 1]
            + h11 * h * self.slope[i + 1]
    }

    /// dk/ds at s, N/m².
    pub fn stiffness_slope(&self, s: f64) -> f64 {
        let u = self.wrap(s);
        let i = self.interval(u);
        let h = self.s[i + 1] - self.s[i];
        let t = (u - self.s[i]) / h;
        let t2 = t * t;
        let d00 = (6.0 * t2 - 6.0 * t) / h;
        let d10 = 3.0 * t2 - 4.0 * t + 1.0;
        let d01 = (-6.0 * t2 + 6.0 * t) / h;
        let d11 = 3.0 * t2 - 2.0 * t;
        d00 * self.k[i] + d10 * self.slope[i] + d01 * self.k[i + 1] + d11 * self.slope[i + 1]
    }

    /// (min, max) of k over the whole map: the extreme samples.
    pub fn bounds(&self) -> (f64, f64) {
        self.bounds
    }

    /// (min, max) of k for s in [a, b] (either order), exact: the interpolant is monotone between
    /// samples, so the extremes are at the samples inside the route or at its ends.
    pub fn bounds_over(&self, a: f64, b: f64) -> (f64, f64) {
        match super::route_pieces(a, b, self.s[0], self.period(), |x| self.wrap(x)) {
            None => self.bounds,
            Some(pieces) => pieces
                .iter()
                .map(|&(x, y)| self.bounds_within(x, y))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (l, h)| {
                    (lo.min(l), hi.max(h))
                }),
        }
    }

    /// Bounds for first ≤ a ≤ b ≤ last.
    fn bounds_within(&self, a: f64, b: f64) -> (f64, f64) {
        let (ka, kb) = (self.stiffness(a), self.stiffness(b));
        let inside_from = self.s.partition_point(|&x| x <= a);
        let inside_to = self.s.partition_point(|&x| x < b);
        let inside = &self.k[inside_from..inside_to.max(inside_from)];
        inside
            .iter()
            .fold((ka.min(kb), ka.max(kb)), |(lo, hi), &k| {
                (lo.min(k), hi.max(k))
            })
    }
}

/// PCHIP slopes with the seam of a periodic map treated as an interior point: the slope at
/// s_first and s_last (the same point after repetition) uses the last and the first interval.
fn periodic_pchip_slopes(s: &[f64], k: &[f64]) -> Vec<f64> {
    let n = s.len();
    let h: Vec<f64> = s.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = k
        .windows(2)
        .zip(&h)
        .map(|(w, &hi)| (w[1] - w[0]) / hi)
        .collect();
    let m = h.len();
    let mut slope = vec![0.0; n];
    for i in 1..n - 1 {
        slope[i] = pchip_slope(h[i - 1], delta[i - 1], h[i], delta[i]);
    }
    let seam = pchip_slope(h[m - 1], delta[m - 1], h[0], delta[0]);
    slope[0] = seam;
    slope[n - 1] = seam;
    slope
}

/// Fritsch–Butland weighted harmonic mean of the secants on either side of a sample.
fn pchip_slope(h_before: f64, delta_before: f64, h_after: f64, delta_after: f64) -> f64 {
    if delta_before * delta_after <= 0.0 {
        return 0.0;
    }
    let w1 = 2.0 * h_after + h_before;
    let w2 = h_after + 2.0 * h_before;
    (w1 + w2) / (w1 / delta_before + w2 / delta_after)
}
