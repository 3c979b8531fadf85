//! The reduced wire model of the catenary-aware design against what the finite-element line
//! really presents at the contact point: its driving-point dynamic stiffness D(ω), computed
//! from the linearised FE matrices (`catenary_fe::receptance`), octave by octave.
//!
//! At rest the FE line is a finite, lightly damped structure (10 spans, 600 m): D(ω) swings by
//! two to three orders of magnitude within a hertz between its standing-wave resonances (178 N/m
//! at 1 Hz, 109 kN/m at 2 Hz at mid-span). A pantograph in motion crosses those standing waves
//! rather than dwelling on one, so what a low-order model can and should match is the level of
//! |D| over a band, not its peaks: the comparison is the geometric mean of |D| over each octave,
//! FE against reduced, at a support, a quarter span and mid-span of the first evaluated span.

use nalgebra::Complex;
use plant_model::fe::catenary_fe;
use serde::Serialize;

use crate::catenary_aware::WireModel;
use crate::DesignError;

/// The octaves compared, Hz: 0.5–20 Hz (the last one cut at 20 Hz, EN 50318's band).
pub const BANDS: [(f64, f64); 6] = [
    (0.5, 1.0),
    (1.0, 2.0),
    (2.0, 4.0),
    (4.0, 8.0),
    (8.0, 16.0),
    (16.0, 20.0),
];

/// Frequencies per band, log-spaced (enough to sample every standing-wave peak and trough:
/// they are ≈ 0.1 Hz apart on a 600 m line at 122 m/s).
pub const POINTS_PER_BAND: usize = 60;

/// One band at one position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BandLevel {
    /// Position along the line, m.
    pub position: f64,
    pub from_hz: f64,
    pub to_hz: f64,
    /// Geometric mean of |D| over the band, N/m: the FE line and the reduced model.
    pub fe: f64,
    pub reduced: f64,
}

impl BandLevel {
    /// FE over reduced (1: the reduced model has the FE line's level).
    pub fn ratio(&self) -> f64 {
        self.fe / self.reduced
    }
}

/// The reduced model's dynamic stiffness at ω (rad/s) on the static stiffness k (N/m):
/// k + iω·c_w − ω²·m_w.
pub fn reduced_dynamic_stiffness(wire: &WireModel, k: f64, w: f64) -> Complex<f64> {
    Complex::new(k - w * w * wire.mass, w * wire.damping)
}

/// [`BANDS`] at the support, quarter span and mid-span of the scenario's first evaluated span,
/// the FE line linearised under the static uplift `target_force`; the reduced model on the
/// line's tangent stiffness there (D_FE at 0 Hz; within 0.1 % of the secant the design's
/// polytope is built from).
pub fn against_fe(
    scenario: &protocol::Scenario,
    wire: &WireModel,
) -> Result<Vec<BandLevel>, DesignError> {
    let mut freqs = vec![0.0];
    freqs.extend(band_frequencies(&BANDS));
    let mut levels = Vec::new();
    for (x, d) in at_three_positions(scenario, &freqs)? {
        let k = d[0].re;
        for (b, (lo, hi)) in BANDS.iter().enumerate() {
            let band = 1 + b * POINTS_PER_BAND..1 + (b + 1) * POINTS_PER_BAND;
            let fe = log_mean(d[band.clone()].iter().map(|d| d.norm()));
            let reduced = log_mean(freqs[band].iter().map(|f| {
                reduced_dynamic_stiffness(wire, k, 2.0 * std::f64::consts::PI * f).norm()
            }));
            levels.push(BandLevel {
                position: x,
                from_hz: *lo,
                to_hz: *hi,
                fe,
                reduced,
            });
        }
    }
    Ok(levels)
}

/// The geometric mean of positive values (the level of a quantity that swings by decades).
pub(crate) fn log_mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(sum, n), v| (sum + v.ln(), n + 1));
    (sum / n as f64).exp()
}

/// [`POINTS_PER_BAND`] log-spaced frequencies (Hz) in each band, band after band.
pub(crate) fn band_frequencies(bands: &[(f64, f64)]) -> Vec<f64> {
    let mut freqs = Vec::new();
    for (lo, hi) in bands {
        let r = (hi / lo).ln() / POINTS_PER_BAND as f64;
        freqs.extend((0..POINTS_PER_BAND).map(|i| lo * ((i as f64 + 0.5) * r).exp()));
    }
    freqs
}

/// A position along the line (m) and the dynamic stiffness there at each frequency (N/m).
pub(crate) type PointStiffness = (f64, Vec<Complex<f64>>);

/// The FE line's driving-point dynamic stiffness at `freqs` (Hz), linearised under the static
/// uplift, at the support, quarter span and mid-span of the scenario's first evaluated span.
pub(crate) fn at_three_positions(
    scenario: &protocol::Scenario,
    freqs: &[f64],
) -> Result<Vec<PointStiffness>, DesignError> {
    let scenario_error = |message: String| DesignError::Scenario { message };
    let params = plant_model::fe::params(scenario)?;
    let model = catenary_fe::CatenaryModel::build(&params)
        .map_err(|e| scenario_error(format!("catenary.fe: {e}")))?;
    let g = &params.geometry;
    let start = (g.evaluated_spans[0] - 1) as f64 * g.span_length;
    let force = scenario.controller.target_force;
    [0.0, 0.25, 0.5]
        .iter()
        .map(|fraction| {
            let x = start + fraction * g.span_length;
            catenary_fe::receptance::point_dynamic_stiffness(&model, x, force, freqs)
                .map(|d| (x, d))
                .map_err(|e| {
                    scenario_error(format!("catenary.fe: the dynamic stiffness at {x} m: {e}"))
                })
        })
        .collect()
}

/// The levels as the design report prints them: one line per position, FE/reduced per octave.
pub fn to_text(wire: &WireModel, levels: &[BandLevel]) -> String {
    let mut s = format!(
        "wire model against the FE line's driving-point dynamic stiffness at rest (geometric \
         mean of |D| per octave, FE / reduced; 1 = same level): {}\n",
        wire.source
    );
    s.push_str("  position  ");
    for (lo, hi) in BANDS {
        s.push_str(&format!(" {:>9}", format!("{lo}-{hi} Hz")));
    }
    for chunk in levels.chunks(BANDS.len()) {
        s.push_str(&format!("\n  {:6.1} m  ", chunk[0].position));
        for l in chunk {
            s.push_str(&format!(" {:>9.2}", l.ratio()));
        }
    }
    s.push('\n');
    s
}
